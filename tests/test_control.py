"""contractile.control's parts and failure behaviour: the Controller's use and misuse, the model
against the plant, saturation, the solver fallback and the lost plant, the static map, the optional
no-wrinkling constraint, the open-loop fastest transition, the examples and the CLI.

The plant is the FMU of the demo scene (radial fibers, nominal field mode: a real pull-in), built
once per session (tests/conftest.py); the controller is the membrane rung (8 elements) at 20 ms.
The closed-loop conditions are in test_control_conditions.py.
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

from contractile.control import ControlWarning, Controller, PlantLost, Tuning, demo
from contractile.control.model import sampled
from contractile.control.plant import FMUPlant

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def plant_fmu(control_plant_fmu):
    return control_plant_fmu


def quiet_track(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = demo.track(*args, **kwargs)
    return result, [str(w.message) for w in caught if issubclass(w.category, ControlWarning)]


@pytest.mark.regression
@pytest.mark.slow
def test_the_same_controller_on_its_own_model_and_on_the_fmu(scene, plant_fmu):
    """The membrane controller on the membrane itself and on the shell FMU, one reference. On its own model
    it tracks to < 0.1 um RMS after 1 s, so the gap between the two runs is the mismatch the feedback
    corrects, pinned at its measured size (docs/control.md): the peaks 8.5 um RMS after 1 s, worst
    0.090 mm on the first sample of the 1.5 s step (the estimate has not yet seen the new fields); the
    fields 0.25 (matrix) and 0.74 MV/m (fiber) RMS, the FMU's run using less fiber field on average: the
    shell's sheet flattens more under it than the membrane's."""
    on_fmu, _ = quiet_track(scene, plant_fmu, "membrane", 8)
    on_model, _ = quiet_track(scene, None, "membrane", 8, passive_mm=on_fmu.reference_mm[0])
    assert on_model.rms_error_mm(1.0) < 1e-4
    late = on_fmu.t_s >= 1.0
    peak_gap = np.abs(on_fmu.peak_mm - on_model.peak_mm)[late]
    field_gap = (on_fmu.fields_MV - on_model.fields_MV)[late]
    assert np.sqrt(np.mean(peak_gap**2)) == pytest.approx(0.0085, abs=0.001)
    assert peak_gap.max() == pytest.approx(0.090, abs=0.01)
    assert np.sqrt(np.mean(field_gap**2, axis=0)) == pytest.approx([0.25, 0.74], abs=0.03)
    assert field_gap[:, 1].mean() < -0.4


@pytest.mark.slow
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
        self.qp, self.failing, self.calls, self.failed_last = qp, failing_calls, 0, False

    def __call__(self, **kwargs):
        out = self.qp(**kwargs)
        self.failed_last = self.calls in self.failing
        self.calls += 1
        return {k: np.full(np.array(v).shape, np.nan) for k, v in out.items()} if self.failed_last else out

    def stats(self):
        return {"success": False} if self.failed_last else self.qp.stats()


def drive(controller, plant, samples, expected=None):
    """The user's loop on the FMU plant for `samples`; `expected[k]`: the shifted plan's first fields
    before each step, as the fallback would apply them."""
    reference = demo.reference(1e3 * plant.read().peak_m)
    applied, errors = [], []
    for k in range(samples):
        if expected is not None:
            expected[k] = controller.nmpc.fields(controller.nmpc.prepared.guess)
        ahead = [reference((k + 1 + j) * demo.SAMPLE_S) for j in range(controller.horizon)]
        peak_mm = 1e3 * plant.read().peak_m
        errors.append(peak_mm - reference(k * demo.SAMPLE_S))
        applied.append(controller.step(peak_mm, ahead))
        plant.advance(applied[-1])
        controller.prepare()
    return np.array(applied), np.array(errors)


@pytest.mark.slow
def test_a_failed_solve_applies_the_last_plan_shifted_and_says_so(scene, plant_fmu):
    """Three QPs fail mid-run (samples 60-62): those samples apply the previous plan's next fields, a
    ControlWarning names each, and the run goes on tracking: within 2 % of the span (0.97 mm) over
    samples 70-100."""
    controller = Controller(scene, "membrane", 8, demo.SAMPLE_S)
    controller.nmpc.qp = FailingQP(controller.nmpc.qp, {60, 61, 62})
    expected = {}
    plant = FMUPlant(plant_fmu, scene.load.pressure_Pa, demo.SAMPLE_S)
    try:
        with pytest.warns(ControlWarning, match="the QP failed; applying the last feasible plan") as said:
            applied, errors = drive(controller, plant, 100, expected)
    finally:
        plant.close()
    assert len(said) == 3 and len(controller.messages) == 3
    for k in (60, 61, 62):
        assert np.array_equal(applied[k], expected[k])
    assert controller.fallbacks_in_row == 0
    assert np.sqrt(np.mean(errors[70:] ** 2)) < 0.02 * 0.97


@pytest.mark.slow
def test_consecutive_failed_solves_lose_the_plant(scene, plant_fmu):
    """Tuning.max_fallbacks = 4 and every QP failing from sample 10 on: samples 10-12 fall back with a
    warning, sample 13 raises PlantLost naming the count."""
    controller = Controller(scene, "membrane", 8, demo.SAMPLE_S, Tuning(max_fallbacks=4))
    controller.nmpc.qp = FailingQP(controller.nmpc.qp, set(range(10, 1000)))
    plant = FMUPlant(plant_fmu, scene.load.pressure_Pa, demo.SAMPLE_S)
    try:
        with pytest.raises(PlantLost, match="4 QPs in a row failed"), pytest.warns(ControlWarning):
            drive(controller, plant, 50)
    finally:
        plant.close()
    assert controller.samples == 13 and len(controller.messages) == 4


def test_the_controller_refuses_misuse_with_a_clear_error(scene):
    """A step without prepare() in between, a reference of the wrong length or not finite, a NaN
    measurement, a delay the controller does not know, a negative damping, a model of one's own for
    a peak controller: each a clear error."""
    controller = Controller(scene, "cap", 1, demo.SAMPLE_S)
    ahead = np.full(controller.horizon, 2.3)
    with pytest.raises(ValueError, match="must hold 10 finite peaks"):
        controller.step(2.3, ahead[:5])
    with pytest.raises(ValueError, match="must hold 10 finite peaks"):
        controller.step(2.3, np.r_[ahead[:9], np.nan])
    with pytest.raises(ValueError, match="measured peak must be finite"):
        controller.step(float("nan"), ahead)
    controller.step(2.3, ahead)
    with pytest.raises(RuntimeError, match="call prepare"):
        controller.step(2.3, ahead)
    controller.prepare()
    with pytest.raises(RuntimeError, match="once after each step"):
        controller.prepare()
    with pytest.raises(ValueError, match="a measured volume needs Tuning.volume_noise_mm3"):
        controller.step(2.3, ahead, volume_mm3=300.0)
    with pytest.raises(ValueError, match="delay_samples must be 0 or 1"):
        Tuning(delay_samples=2)
    with pytest.raises(ValueError, match="damping must be >= 0"):
        Tuning(damping=-1.0)
    with pytest.raises(ValueError, match="a model of one's own is the shape controller's"):
        Controller(scene, "cap", 1, demo.SAMPLE_S, model=controller.model)


@pytest.mark.slow
def test_the_python_plant_example_runs_and_tracks():
    """examples/control_python_plant.py, as a user runs it: a plant of their own (a lumped Python
    function, not our model, with an unannounced pressure rise) tracked within 20 um RMS after 1 s."""
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "control_python_plant.py")], capture_output=True,
                          text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rms_um = float(proc.stdout.split("RMS error after 1 s:")[1].split("um")[0])
    assert rms_um < 20.0


@pytest.mark.slow
def test_the_fmu_example_drives_the_fmu_through_fmpy(plant_fmu):
    """examples/control_fmu_fmpy.py on the session's FMU: the user's own fmpy loop, within 20 um RMS."""
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "control_fmu_fmpy.py"), str(plant_fmu)],
                          capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rms_um = float(proc.stdout.split("RMS error after 1 s:")[1].split("um")[0])
    assert rms_um < 20.0


@pytest.mark.consistency
@pytest.mark.slow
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


@pytest.mark.slow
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
    assert np.abs(played["peak_mm"][-1] - target) > 0.05 * 0.5


@pytest.mark.slow
def test_control_demo_command_writes_the_plot_and_refuses_a_bad_rung(tmp_path):
    """`contractile control demo`, as a user runs it (it builds its own plant FMU): the figures and the plot."""
    proc = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--plot", str(tmp_path / "d.png"),
                           "--duration", "2"], capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "RMS error over the run" in proc.stdout and (tmp_path / "d.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "contractile.app.cli", "control", "demo", "--rung", "beam"],
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert bad.returncode == 2 and "--rung must be one of" in bad.stderr


@pytest.mark.regression
@pytest.mark.slow
def test_the_optional_no_wrinkling_constraint_lifts_the_fmus_smallest_stress(scene, plant_fmu):
    """Tuning(no_wrinkling=True) keeps the controller model's smallest principal stress >= 0 (soft, first
    order, at the estimate; the FMU's stress is not read): on the FMU the smallest stress of the demo's
    task rises from -0.76 to -0.31 kPa (measured), and the tracking pays (RMS 4.2 % of the span, against
    0.86 %): the raised steps lie outside the taut set (matrix field above 4.2 MV/m wrinkles the sheet,
    docs/control.md)."""
    free, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning())
    taut, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning(no_wrinkling=True))
    assert free.summary()["min_stress_kPa"] == pytest.approx(-0.76, abs=0.05)
    assert taut.summary()["min_stress_kPa"] == pytest.approx(-0.31, abs=0.05)
    assert taut.summary()["rms_error_of_span"] == pytest.approx(0.042, abs=0.004)
    assert taut.summary()["fallbacks"] == 0


@pytest.mark.consistency
@pytest.mark.slow
def test_daqp_called_directly_gives_the_fields_of_casadis_qpoases(scene, plant_fmu):
    """The QP by DAQP's own interface (the default) and by qpOASES through casadi.conic (another solver,
    another interface), on the same 1 s of the demo's task: the same fields to 1e-4 MV/m (4.8e-5 measured:
    the two solvers' tolerances, carried through the loop)."""
    direct, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning(), duration_s=1.0)
    other, _ = quiet_track(scene, plant_fmu, "membrane", 8, Tuning(qp_solver="qpoases"), duration_s=1.0)
    assert np.abs(direct.fields_MV - other.fields_MV).max() < 1e-4
