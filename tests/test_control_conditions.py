"""The controller in closed loop with the shell FMU as the plant, under the conditions docs/control.md
shows (contractile.control.demo.conditions): the demo's task, an unknown pressure step, measurement
noise, one sample of computation delay, the margin floor approached, and the real-time iteration
against the fully converged NMPC. The controller is the membrane rung (8 elements) at 20 ms; it reads
only the FMU's peak. These runs score our controller against its own targets: behaviour checks.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from contractile.control import PlantLost, demo
from contractile.control.controller import ControlWarning

pytestmark = pytest.mark.slow  # closed loops on the shell FMU, each a few hundred samples


@pytest.fixture(scope="module")
def scene():
    return demo.demo_scene()


@pytest.fixture(scope="module")
def runs(scene, control_plant_fmu):
    """Each condition's run, made once: runs(name) -> (LoopResult, the ControlWarnings it raised)."""
    done = {}

    def get(name, rung="membrane", nodes=8, **tuning_changes):
        key = (name, rung, tuple(sorted(tuning_changes.items())))
        if key not in done:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                result = demo.run_condition(scene, control_plant_fmu, name, rung, nodes, **tuning_changes)
            done[key] = result, [str(w.message) for w in caught if issubclass(w.category, ControlWarning)]
        return done[key]
    return get


@pytest.mark.parametrize("rung, nodes", [("membrane", 8), ("cap", 1)])
def test_the_controller_tracks_steps_and_a_sine_on_the_fmu_with_both_fields(runs, rung, nodes):
    """The demo's 4.5 s task: the RMS error over the whole run and after the first second both < 2 % of
    the reference span; the FMU's pull-in margin (logged, never read) above 5; no fallback, no warning;
    both fields at work. The cap's floor is in its own terms (demo.default_tuning)."""
    floor = demo.default_tuning(rung).margin_min
    result, said = runs("nominal", rung, nodes) if rung == "membrane" else runs("nominal", rung, nodes, margin_min=floor)
    s = result.summary()
    assert s["rms_error_of_span"] < 0.02 and s["rms_error_after_1s_of_span"] < 0.02, s
    assert s["min_margin"] > 5.0
    assert s["fallbacks"] == 0 and said == []
    assert result.fields_MV[:, 0].max() > 2.0 and result.fields_MV[:, 1].max() > 2.0
    assert s["reference_span_mm"] > 0.9  # the steps and the sine are there


def test_an_unknown_pressure_step_of_20_percent_is_rejected(runs):
    """+20 % of the pressure at 2 s, unknown to the controller: the peak leaves the reference by more than
    5 % of the span at the step, and 0.5 s later the error is back under 2 % of the span (the issue's
    goal); the EKF's pressure estimate has risen by 20 Pa to within 5 Pa (it also carries the membrane's
    mismatch to the shell, the same before and after)."""
    result, said = runs("pressure_step")
    f = demo.disturbance_figures(result)
    assert result.pressure_Pa.max() == pytest.approx(120.0)
    assert f["worst_after_step_of_span"] > 0.05
    assert f["worst_after_settle_of_span"] < 0.02, f
    assert f["estimated_pressure_end_Pa"] - f["estimated_pressure_before_Pa"] == pytest.approx(20.0, abs=5.0)
    assert said == []


def test_the_volume_measured_as_well(runs):
    """The pressure step with the volume measured too (0.1 mm³, its model offset a random walk of its
    own): the step is still rejected within 0.5 s to 2 % of the span, and the pressure estimate rises by
    20 Pa to within 5 Pa (the volume's offset takes the membrane's volume error)."""
    result, said = runs("volume")
    f = demo.disturbance_figures(result)
    assert f["worst_after_settle_of_span"] < 0.02, f
    assert f["estimated_pressure_end_Pa"] - f["estimated_pressure_before_Pa"] == pytest.approx(20.0, abs=5.0)
    assert said == []


def test_10_um_of_measurement_noise(runs):
    """Gaussian noise of 10 um RMS on the measured peak (the EKF told so): the true peak still tracks
    within 2 % of the span over the whole run, and the noise adds less to the error than itself."""
    noisy, said = runs("noise")
    clean, _ = runs("nominal")
    s = noisy.summary()
    assert s["rms_error_of_span"] < 0.02, s
    added = np.sqrt(noisy.rms_error_mm() ** 2 - clean.rms_error_mm() ** 2)
    assert added < demo.NOISE_MM
    assert said == []


def test_one_sample_of_computation_delay(runs, scene, control_plant_fmu):
    """The fields reach the plant one sample late. The controller that plans for it (Tuning.delay_samples
    = 1: the next sample's fields are already on their way) tracks within 2 % of the span; the one that
    does not loses the plant and says so (PlantLost), instead of driving it on a wrong estimate."""
    planned, said = runs("delay")
    assert planned.summary()["rms_error_of_span"] < 0.02 and said == []
    with pytest.raises(PlantLost, match="lost the plant"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        demo.run_condition(scene, control_plant_fmu, "delay_unplanned")


def test_the_margin_floor_approached_holds_the_fmu_above_it_without_reading_its_margin(runs):
    """A reference beyond reach, the matrix field allowed to 11 MV/m (the shell pulls in near 11.2): with
    the controller model's margin kept above 10 the FMU's margin, which the controller never reads, stays
    above 10; without the floor it falls below 9.5 at the field limit. Held at the floor at the end, the
    membrane's margin is below the shell's (docs/control.md: the floor is in the controller model's terms)."""
    kept, _ = runs("margin_floor")
    free, _ = runs("margin_free")
    assert kept.margin.min() > 10.0
    assert free.margin.min() < 9.5
    assert kept.fields_MV[-1, 0] < free.fields_MV[-1, 0] - 0.2  # held off the field limit at the end
    assert kept.summary()["fallbacks"] == 0
    assert kept.model_margin[-1] < kept.margin[-1] - 1.0  # held at the floor, the membrane's margin is the lower


def test_the_real_time_iteration_against_the_fully_converged_nmpc(runs):
    """The same run with the SQP iterated to convergence at every sample: the tracking RMS of the two
    within 1 % of each other and the peaks within 1 um RMS; one Gauss-Newton step per sample loses
    next to nothing on this task."""
    rti, _ = runs("nominal")
    converged, said = runs("converged")
    gap = rti.rms_error_mm() - converged.rms_error_mm()
    assert abs(gap) < 0.01 * converged.rms_error_mm()
    assert np.sqrt(np.mean((rti.peak_mm - converged.peak_mm) ** 2)) < 1e-3
    assert said == []
