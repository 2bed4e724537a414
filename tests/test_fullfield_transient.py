"""The full-field time protocol on the coarse disc."""

import numpy as np
import pytest

from contractile.app import cli
from contractile.results import read_result
from contractile.scene import load_scene
from contractile.fullfield import instant
from contractile.fullfield.build import make_model
from contractile.fullfield.post import peak_deflection
from contractile.fullfield.solver import NewtonFailure
from contractile.fullfield.steady import solve_steady
from contractile.fullfield.transient import LARGEST_STEP, solve_transient
from contractile.quantities import normalized_response, response_at, response_distance, step_response_quadratic


@pytest.fixture(scope="module")
def matrix_step():
    return solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse")


def test_step_response_relaxes_to_the_steady_state(matrix_step):
    steady = solve_steady(load_scene("circle-matrix10"), "coarse").peak_deflection_m
    assert matrix_step.metrics["final_relaxed_peak_deflection_m"] == pytest.approx(steady, rel=1e-8)
    # 12 η̄ after the step the response has relaxed to within e^-12 of the change
    change = steady - matrix_step.peak_m[0]
    assert abs(matrix_step.peak_m[-1] - steady) < 1e-4 * abs(change)


def test_matrix_step_is_partly_instantaneous_then_viscous(matrix_step):
    m = matrix_step.metrics
    assert 0.5 < m["instant_fraction"] < 1.0
    assert m["t90_s"] > 0 and m["t90_s"] >= m["t63_s"]
    w = np.array(matrix_step.peak_m[2:])
    assert np.all(np.diff(w) > -1e-12)  # a monotone approach: no overshoot


@pytest.mark.validation
def test_quadratic_crossings_on_the_protocols_schedule_recover_a_standard_linear_solid():
    """The full field's crossings (the quadratic through the samples) on its own step schedule
    (η̄/50 growing by 10 % to η̄/5) recover a standard linear solid's creep: its instantaneous
    fraction E1/(E1 + E2) and its time constant η (E1 + E2)/(E1 E2), to 0.1 %.

    Source: the standard linear (Zener) solid's creep compliance
    J(t) = 1/E1 − E2/(E1 (E1 + E2)) exp(−t E1 E2/(η (E1 + E2))), R. Lakes, Viscoelastic Materials
    (Cambridge University Press, 2009), ch. 2
    """
    e1, e2, eta, t_on = 30e3, 10e3, 1.5e3, 0.5
    tau = eta * (e1 + e2) / (e1 * e2)
    steps, dt = [0.0], tau / 50
    while steps[-1] < 6 * tau:
        steps.append(steps[-1] + dt)
        dt = min(1.1 * dt, tau / 5)
    t = np.asarray(steps)
    strain = 1 / e1 - e2 / (e1 * (e1 + e2)) * np.exp(-t / tau)
    out = step_response_quadratic(t_on + t, strain, t_on, 0.0, 1 / e1)
    assert out["instant_fraction"] == pytest.approx(e1 / (e1 + e2), rel=1e-12)
    assert out["viscous_tau_s"] == pytest.approx(tau, rel=1e-3)
    assert out["t90_s"] == pytest.approx(tau * np.log(10 * (1 - e1 / (e1 + e2))), rel=1e-3)


def test_matrix_step_reports_its_viscous_time_constant(matrix_step):
    m = matrix_step.metrics
    assert m["viscous_tau_s"] > m["t90_s"] > 0  # 87 % instantaneous: t90 falls early in the viscous change


@pytest.fixture(scope="module")
def fixed_schedule():
    """The protocol on its fixed schedule throughout (no tail tolerance), its solver levers on."""
    return solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse", tolerance=0.0)


@pytest.mark.consistency
def test_the_3d_protocols_levers_change_its_cost_not_its_answer(fixed_schedule):
    """The factorization kept across stages, the converged iterate's residual alone, the symmetric
    part's LDLᵀ as preconditioner and the instant's stalled steps cut early (solve_transient's
    defaults in 3D; coarse has no coarser level to sequence the instant from) against the protocol
    with every lever off, both on the fixed schedule: the same steps, the same curve to the Newton
    tolerance, fewer factorizations."""
    plain = solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse", keep_factorization=False,
                            residual_first=False, symmetric_part=False, tolerance=0.0, instant_stall=None)
    assert plain.time_steps == fixed_schedule.time_steps and plain.t_s == fixed_schedule.t_s
    assert np.abs(np.array(plain.peak_m) - fixed_schedule.peak_m).max() < 1e-8 * max(np.abs(plain.peak_m))
    for key in ("t90_s", "instant_fraction", "viscous_tau_s"):
        assert fixed_schedule.metrics[key] == pytest.approx(plain.metrics[key], rel=1e-7)
    assert fixed_schedule.factorizations < plain.factorizations / 4


@pytest.mark.consistency
def test_the_sequenced_instant_is_the_continuations_equilibrium(monkeypatch):
    """The instant from the coarser level's instant (fullfield/instant.py) against the field
    continuation on medium itself: the same equilibrium to the Newton tolerance, with the continuation
    walked on the coarsest level only; where the Newton solve from the coarser instant fails, the
    level's own continuation."""
    scene = load_scene("circle-matrix10", ["protocol.steady=false"])
    model = make_model(scene, "medium", relaxed=False)
    start = solve_steady(scene, "medium", include_fields=False, model=model)
    walked = []
    follow = instant.follow
    monkeypatch.setattr(instant, "follow", lambda m, *args, **kwargs: walked.append(m.sheet.level) or follow(m, *args, **kwargs))

    def peak(u):
        return peak_deflection(model, model.full(u).reshape(-1, 3))

    continued = peak(instant.instantaneous(start, sequenced=False))
    assert walked == ["medium"]
    sequenced = peak(instant.instantaneous(start))
    assert walked == ["medium", "coarse"]
    assert sequenced == pytest.approx(continued, rel=1e-9)
    assert abs(sequenced - peak(start.u.reshape(-1)[model.free])) > 0.1 * continued  # the fields moved it

    def fails(*args, **kwargs):
        raise NewtonFailure("diverged")

    monkeypatch.setattr(instant, "newton", fails)
    assert peak(instant.instantaneous(start)) == pytest.approx(continued, rel=1e-9)
    assert walked[-2:] == ["coarse", "medium"]


def _response_distance(a, b) -> float:
    """The largest distance between two protocols' normalized responses, at b's samples."""
    def curve(run):
        f = normalized_response(run.peak_m[2:], run.peak_m[0], run.metrics["final_relaxed_peak_deflection_m"])
        return run.t_s[2:], f

    (ta, fa), (tb, fb) = curve(a), curve(b)
    return response_distance(fb, response_at(tb, ta, fa))


@pytest.mark.consistency
def test_the_tail_tolerance_keeps_the_measures_and_the_schedules_accuracy(matrix_step, fixed_schedule):
    """The 3D default lengthens the steps past the schedule's cap by SDIRK2's embedded estimate: the
    steps up to the cap are the schedule's, so t90, τ and the instant fraction are the fixed
    schedule's to the Newton tolerance; it takes far fewer steps, and its normalized response is
    nearer the fixed schedule's than the fixed schedule's is to itself with every step halved."""
    cap = LARGEST_STEP * load_scene("circle-matrix10").material.eta_bar_s
    capped = int(np.argmax(np.diff(fixed_schedule.t_s) >= cap * (1 - 1e-9))) + 2  # up to the first step at the cap
    assert matrix_step.t_s[:capped] == fixed_schedule.t_s[:capped]
    for key in ("t90_s", "instant_fraction", "viscous_tau_s"):
        assert matrix_step.metrics[key] == pytest.approx(fixed_schedule.metrics[key], rel=1e-9)
    assert matrix_step.time_steps < 0.6 * fixed_schedule.time_steps
    halved = solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse", refinement=1,
                             tolerance=0.0)
    assert _response_distance(matrix_step, fixed_schedule) < _response_distance(fixed_schedule, halved)


@pytest.mark.slow
def test_time_protocol_converges_in_the_step_size(matrix_step):
    """Second order: with every step halved t90 moves by less than 0.1 % (backward Euler's
    first-order update moved it by 1 % on this schedule)."""
    fine = solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse", refinement=1)
    assert fine.metrics["t90_s"] == pytest.approx(matrix_step.metrics["t90_s"], rel=1e-3)
    assert fine.metrics["instant_fraction"] == pytest.approx(matrix_step.metrics["instant_fraction"], rel=1e-9)


def test_transient_run_writes_a_time_series(tmp_path):
    assert cli.main(["run", "circle-fiber12", "--model", "fullfield", "--set", "protocol.steady=false",
                     "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert result["time"]["t_s"][0] == 0.0 and result["time"]["t_s"][-1] == pytest.approx(3.5)
    assert result["peak_deflection_m"] < result["time"]["peak_deflection_m"][0]  # fiber activation flattens
    assert (tmp_path / "fields.xdmf").stat().st_size > 0


def _spiral_step(eta_bar_s):
    scene = load_scene("circle-spiral45-fiber12", ["protocol.steady=false", f"material.eta_bar_s={eta_bar_s}"])
    return solve_transient(scene, "axi-coarse")


@pytest.fixture(scope="module")
def spiral_default():
    return _spiral_step(0.25)


@pytest.mark.validation
def test_a_short_relaxation_time_costs_no_more_steps_and_scales_the_response(spiral_default):
    """Quasi-static, the protocol's only time scale is η̄: t63/t90 are proportional to it and the
    instant fraction does not depend on it (dimensional analysis). At η̄ = 1e-4 s the protocol
    is 3e4 η̄ long; once the branch has relaxed the steps grow freely, so it takes about as many
    steps as at the default η̄ (12 η̄), not 1e4 times as many.

    Source: dimensional analysis: quasi-static, η̄ is the protocol's only time scale, so t63/t90 ∝ η̄
    """
    short = _spiral_step(1e-4)
    assert short.metrics["t90_s"] / 1e-4 == pytest.approx(spiral_default.metrics["t90_s"] / 0.25, rel=1e-6)
    assert short.metrics["instant_fraction"] == pytest.approx(spiral_default.metrics["instant_fraction"], rel=1e-9)
    assert short.metrics["final_relaxed_peak_deflection_m"] == pytest.approx(
        spiral_default.metrics["final_relaxed_peak_deflection_m"], rel=1e-9)
    assert len(short.t_s) < 2 * len(spiral_default.t_s)


def test_a_long_relaxation_time_barely_relaxes_and_still_gives_its_relaxed_reference(spiral_default):
    """At η̄ = 1e4 s the 3 s protocol is 3e-4 η̄: the sheet stays at its instantaneous state, t90 is
    never reached, and the relaxed reference (Newton from that far state fails; the steady solve
    gives it) is the default run's."""
    long = _spiral_step(1e4)
    m = long.metrics
    assert m["t90_s"] is None and m["t63_s"] == 0.0
    assert m["instant_fraction"] == pytest.approx(spiral_default.metrics["instant_fraction"], rel=1e-9)
    assert m["final_relaxed_peak_deflection_m"] == pytest.approx(
        spiral_default.metrics["final_relaxed_peak_deflection_m"], rel=1e-8)
    fraction_at_end = (long.peak_m[-1] - long.peak_m[0]) / (m["final_relaxed_peak_deflection_m"] - long.peak_m[0])
    assert fraction_at_end == pytest.approx(m["instant_fraction"], abs=1e-3)
