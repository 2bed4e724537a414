"""contractile.control in closed loop with the shell FMU as the plant (the demo's task), and
its parts: the static map, the open-loop fastest transition, saturation and the solver fallback.

The plant is the FMU of the demo scene (radial fibers, nominal field mode: a real pull-in), built
once; the controller is the membrane rung (8 elements) or the cap, sampled at 20 ms.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from contractile.control import demo
from contractile.control.loop import ControlWarning
from contractile.control.model import sampled
from contractile.control.nmpc import RTIController, Tuning
from contractile.control.plant import FMUPlant


@pytest.fixture(scope="module")
def scene():
    return demo.demo_scene()


@pytest.fixture(scope="module")
def plant_fmu(scene, tmp_path_factory):
    return demo.build_plant_fmu(scene, tmp_path_factory.mktemp("control"))


def quiet_track(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = demo.track(*args, **kwargs)
    return result, [str(w.message) for w in caught if issubclass(w.category, ControlWarning)]


@pytest.mark.parametrize("rung, nodes", [("membrane", 8), ("cap", 1)])
def test_nmpc_tracks_steps_and_a_sine_on_the_fmu_with_both_fields(scene, plant_fmu, rung, nodes):
    """The demo's 4.5 s task: RMS error after 1 s < 2 % of the reference span, the FMU's pull-in
    margin above the threshold, no fallback and no warning."""
    tuning = Tuning()
    result, said = quiet_track(scene, plant_fmu, rung, nodes, tuning)
    s = result.summary()
    assert s["rms_error_of_span"] < 0.02, s
    assert s["min_margin"] > tuning.margin_min
    assert s["fallbacks"] == 0 and said == []
    assert result.fields_MV[:, 0].max() > 2.0 and result.fields_MV[:, 1].max() > 2.0  # both fields at work
    assert s["reference_span_mm"] > 0.9  # the steps and the sine are there


@pytest.mark.regression
def test_the_same_controller_on_its_own_model_and_on_the_fmu(scene, plant_fmu):
    """The membrane NMPC on the membrane itself and on the shell FMU, one reference. On its own model it
    tracks to < 0.1 um RMS, so the gap between the two runs is the mismatch the feedback corrects,
    pinned at its measured size (docs/control.md): the peaks 9.2 um RMS after 1 s, worst 0.090 mm on
    the first sample of a step (the disturbance estimate has not yet seen the new fields; 1.2 um RMS
    without those three samples); the fields 0.25 (matrix) and 0.74 MV/m (fiber) RMS, the FMU's run
    using less fiber field on average: the shell's sheet flattens more under it than the membrane's."""
    on_fmu, _ = quiet_track(scene, plant_fmu, "membrane", 8)
    on_model, _ = quiet_track(scene, None, "membrane", 8, passive_mm=on_fmu.reference_mm[0])
    assert on_model.rms_error_mm() < 1e-4
    late = on_fmu.t_s >= 1.0
    peak_gap = np.abs(on_fmu.peak_mm - on_model.peak_mm)[late]
    field_gap = (on_fmu.fields_MV - on_model.fields_MV)[late]
    assert np.sqrt(np.mean(peak_gap**2)) == pytest.approx(0.0092, abs=0.001)
    assert peak_gap.max() == pytest.approx(0.090, abs=0.01)
    assert np.sqrt(np.mean(field_gap**2, axis=0)) == pytest.approx([0.25, 0.74], abs=0.03)
    assert field_gap[:, 1].mean() < -0.4


def test_an_unreachable_reference_saturates_stably_with_a_warning(scene, plant_fmu):
    """+3 mm above the passive peak, beyond the reachable set (the controller model's static map within
    its limits): a warning before the run and one for the saturation; the matrix field at its limit, the
    peak settled, no solver failure."""
    from contractile.control.static_map import static_map

    tuning = Tuning()
    reach = static_map(scene, "membrane", 8, tuning.matrix_max_MV, tuning.fiber_max_MV, points=11).reachable(tuning.margin_min)
    result, said = quiet_track(scene, plant_fmu, "membrane", 8, tuning, duration_s=2.0, steps=((0.5, 3.0),),
                               reachable_mm=reach)
    assert result.reference_mm.max() > reach[1]
    assert any("leaves the reachable set" in m for m in said) and any(m.startswith("saturated") for m in said)
    assert result.summary()["fallbacks"] == 0
    tail = result.t_s >= 1.5
    assert np.allclose(result.fields_MV[tail, 0], tuning.matrix_max_MV)
    assert np.ptp(result.peak_mm[tail]) < 0.01  # settled: only the viscous branch still creeping
    assert result.margin.min() > tuning.margin_min


class FailingQP:
    """The controller's QP solver, made to fail (NaN, success False) on chosen calls."""

    def __init__(self, qp, failing_calls):
        self.qp, self.failing, self.calls, self.failed_last = qp, set(failing_calls), 0, False

    def __call__(self, **kwargs):
        out = self.qp(**kwargs)
        self.failed_last = self.calls in self.failing
        self.calls += 1
        return {k: np.full(np.array(v).shape, np.nan) for k, v in out.items()} if self.failed_last else out

    def stats(self):
        return {"success": False} if self.failed_last else self.qp.stats()


def test_a_failed_solve_applies_the_last_plan_shifted_and_says_so(scene, plant_fmu):
    """Three QPs fail mid-run (samples 60-62): those samples apply the previous plan's next fields,
    a message names each, and the loop goes on tracking within 2 % of the span."""
    from contractile.control.loop import run_loop

    model = sampled(scene, "membrane", 8, demo.SAMPLE_S)
    controller = RTIController(model, Tuning())
    controller.qp = FailingQP(controller.qp, {60, 61, 62})
    expected, solve = {}, controller.solve

    def recording(*args):
        k = controller.qp.calls
        expected[k] = controller.first_fields(controller.shifted(controller.plan))
        return solve(*args)
    controller.solve = recording
    plant = FMUPlant(plant_fmu, scene.load.pressure_Pa, demo.SAMPLE_S)
    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            result = run_loop(controller, plant, demo.reference(1e3 * plant.read().peak_m), demo.DURATION_S,
                              scene.load.pressure_Pa)
    finally:
        plant.close()
    assert list(np.flatnonzero(~result.accepted)) == [60, 61, 62]
    assert sum("the QP failed; applying the last feasible plan" in m for m in result.messages) == 3
    for k in (60, 61, 62):
        assert np.array_equal(result.fields_MV[k], expected[k])
    assert result.summary()["rms_error_of_span"] < 0.02


@pytest.mark.consistency
def test_static_map_fields_give_the_target_and_the_map_shows_pull_in(scene):
    """The membrane's map at 100 Pa against contractile.reduced.steady (another path: pressure, then
    both fields together): the same peak on a grid point, and the fields it gives for a target hold that
    peak at rest to the grid's interpolation error. At 12 MV/m of matrix field the sheet has pulled
    in (NaN), and the plot is written."""
    from contractile.control.static_map import static_map
    from contractile.reduced.steady import solve_steady

    m = static_map(scene, "membrane", 8, points=13)
    low, high = m.reachable(5.0)
    assert low < m.peak_mm[0, 0] < high
    assert np.isnan(m.peak_mm[0, -1]) and np.isfinite(m.peak_mm[0, 0])  # 12 MV/m pulls in, 0 does not
    target = 2.8
    rows = m.fields_for(target, 5.0)
    assert len(rows) == len(m.fiber_MV)  # every fiber field on the grid has a matrix field for 2.8 mm
    for matrix, fiber in rows[[0, len(rows) // 2, -1]]:
        zone = replace(scene.zones[0], matrix_field_MV_per_m=float(matrix), fiber_field_MV_per_m=float(fiber))
        peak_mm = 1e3 * solve_steady(replace(scene, zones=(zone,)), 8, rung="membrane").profile()["z"][0]
        assert peak_mm == pytest.approx(target, rel=2e-3)  # interpolation on a 1 MV/m grid
    j, i = 5, 6  # a grid point: the map is the steady solution there
    zone = replace(scene.zones[0], matrix_field_MV_per_m=float(m.matrix_MV[j]), fiber_field_MV_per_m=float(m.fiber_MV[i]))
    peak_mm = 1e3 * solve_steady(replace(scene, zones=(zone,)), 8, rung="membrane").profile()["z"][0]
    assert peak_mm == pytest.approx(m.peak_mm[i, j], rel=1e-6)
    with tempfile.TemporaryDirectory() as tmp:
        assert Path(m.plot(Path(tmp, "map.png"), target, 5.0)).stat().st_size > 10_000


def test_the_margin_constraint_holds_the_fmu_off_pull_in(scene, plant_fmu):
    """Matrix field allowed to 11 MV/m (the shell's pull-in at 100 Pa is about 11.2) and a reference
    beyond reach: with the margin kept above 10 the FMU's margin stays there (10.002 measured: the
    constraint is the membrane's Rayleigh quotient, offset-corrected, so it holds to its linearisation,
    allowed 0.02 here); without it the margin falls below 9.3 at the field limit."""
    kept, unkept = (quiet_track(scene, plant_fmu, "membrane", 8, Tuning(matrix_max_MV=11.0, margin_min=margin),
                                duration_s=2.5, steps=((0.5, 3.0),))[0] for margin in (10.0, -np.inf))
    assert kept.margin.min() > 10.0 - 0.02
    assert unkept.margin.min() < 9.3
    assert kept.fields_MV[:, 0].max() <= 11.0 and unkept.fields_MV[-1, 0] == pytest.approx(11.0)
    assert kept.summary()["fallbacks"] == 0


def test_the_fastest_transition_beats_the_plain_step_and_the_loop_is_needed_on_the_fmu(scene, plant_fmu):
    """The cap's fastest move from rest to +0.5 mm: it arrives within 1 % of the move in a few samples
    of 10 ms, where the plain step to the holding field waits for the viscous branch (> 0.3 s). Played
    open loop on the shell FMU it misses the target by more than 5 % of the move: the cap's error,
    which only the closed loop corrects."""
    from contractile.control.transition import fastest, replay

    model = sampled(scene, "cap", 1, 0.01)
    plant = FMUPlant(plant_fmu, scene.load.pressure_Pa, 0.01)
    try:
        start_margin = plant.read().pullin_margin
        target = 1e3 * plant.read().peak_m + 0.5
        x0, zeta0 = model.relaxed_passive()
        offset = start_margin - model.margin(x0, zeta0, np.zeros(2), scene.load.pressure_Pa)[0]
        move = fastest(model, target, margin_offset=offset)
        played = replay(move, plant)
    finally:
        plant.close()
    assert move.arrival_s <= 0.05 and move.step_arrival_s > 0.3
    assert np.all(np.abs(move.peak_mm[int(round(move.arrival_s / move.h)) - 1:] - target) <= move.tolerance_mm + 1e-9)
    assert np.all(move.fields_MV >= 0) and np.all(move.fields_MV <= Tuning().field_max + 1e-9)
    assert np.abs(played["peak_mm"][-1] - target) > 0.05 * 0.5


@pytest.mark.slow
def test_control_demo_command_writes_the_plot_and_refuses_a_bad_rung(tmp_path):
    """`contractile control demo`, as a user runs it (it builds its own plant FMU): the figures and the plot."""
    proc = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--plot", str(tmp_path / "d.png"),
                           "--duration", "2"], capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "RMS error after 1 s" in proc.stdout and (tmp_path / "d.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--rung", "beam"],
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert bad.returncode == 2 and "--rung must be one of" in bad.stderr


@pytest.mark.regression
def test_the_optional_no_wrinkling_constraint_lifts_the_fmus_smallest_stress(scene, plant_fmu):
    """Tuning(no_wrinkling=True) keeps the smallest principal stress >= 0 (soft; the membrane's stress
    corrected by the FMU's measured one, filtered): on the FMU the smallest stress of the demo's task
    rises from -0.77 to -0.08 kPa (measured), and the tracking pays (RMS 8.0 % of the span, against
    0.95 %): the raised steps lie outside the taut set (matrix field above 4.2 MV/m wrinkles the sheet,
    docs/control.md)."""
    free, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning())
    taut, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning(no_wrinkling=True))
    assert free.summary()["min_stress_kPa"] == pytest.approx(-0.77, abs=0.05)
    assert taut.summary()["min_stress_kPa"] == pytest.approx(-0.08, abs=0.05)
    assert taut.summary()["rms_error_of_span"] == pytest.approx(0.080, abs=0.005)
    assert taut.summary()["fallbacks"] == 0
