"""The default time protocol of docs/theory.md §6 on the full field.

1. The relaxed passive state under the bias pressure (λv² = I4 everywhere),
   the steady solve's (mesh-sequenced in 3D).
2. At `activation_on_s` the fields step on: the instantaneous response is the
   equilibrium with the viscous variables held (h = 0), reached by a field
   continuation.
3. Two-stage SDIRK time steps to `end_s` (second order, L-stable: fullfield/sdirk2.py), the
   viscous update inside every residual of each stage (consistent tangent). Steps start
   at η̄/50 and grow by 10 % up to η̄/5 while the branch relaxes; once a step changes
   no viscous variable by more than RELAXED_DQ the branch has relaxed, the state no
   longer moves, and the steps double up to the end (the scheme is stable for any step),
   so the cost does not grow with the protocol's length in units of η̄. A step whose
   Newton iteration fails is halved and retried. `refinement=k` divides the first and
   largest steps by 2^k and takes the 2^k-th root of the growth, which halves every
   step k times (k < 0 doubles them): the reference build's time study
   (docs/fullfield.md gives the observed order and the schedule's error).
4. The fully relaxed state under the new loads (a Newton solve from the last
   state with the branch relaxed; the steady solve where that fails, as when
   η̄ is long against the protocol and the last state is far from relaxed) is
   the reference value of t63 and t90.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from contractile import quantities
from contractile.fullfield import sdirk2
from contractile.fullfield.build import make_model
from contractile.fullfield.linsolve import TangentSolver
from contractile.fullfield.post import peak_deflection
from contractile.fullfield.sheet import SheetModel
from contractile.fullfield.solver import NewtonFailure, newton
from contractile.fullfield.steady import follow, newton_options, solve_steady

# in units of η̄; second order, this schedule's t90 is close to its limit (docs/fullfield.md measures it)
FIRST_STEP, GROWTH, LARGEST_STEP, SMALLEST_STEP = 2e-2, 1.1, 0.2, 1e-6
# Relaxed: no ln λv moved by more than this in a step (at a step ≥ η̄/200 the branch's elastic log
# strain is then below 4e-7); from there the steps grow by RELAXED_GROWTH with no cap.
RELAXED_DQ, RELAXED_GROWTH = 1e-9, 2.0


class TimeStepFailure(RuntimeError):
    """The time step fell below SMALLEST_STEP η̄ without convergence."""


@dataclass
class Transient:
    model: SheetModel
    t_s: list[float] = field(default_factory=list)
    peak_m: list[float] = field(default_factory=list)
    snapshots: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)  # (t, u nodal, q)
    u_final: np.ndarray | None = None  # nodal displacement at end_s
    q_final: np.ndarray | None = None
    u_relaxed: np.ndarray | None = None  # the fully relaxed state under the new loads
    metrics: dict = field(default_factory=dict)
    newton_iterations: int = 0
    time_steps: int = 0


def _peak(model, u_free: np.ndarray) -> float:
    return peak_deflection(model, model.full(u_free).reshape(-1, 3))


def step_crossing(t: np.ndarray, fraction: np.ndarray, level: float) -> float:
    """The first time the response reaches `level`, from the quadratic through the samples
    i − 2, i − 1, i (i: the first sample at or past the level; 0, 1, 2 when i = 1). Linear
    interpolation would add an error of O(Δt²) whose constant jumps with where the crossing
    falls between samples, which hides the integrator's order in a time study; the quadratic's
    is O(Δt³)."""
    i = int(np.argmax(fraction >= level))
    n = max(i - 2, 0)
    ts, fs = t[n:n + 3] - t[i - 1], fraction[n:n + 3] - level
    hi = t[i] - t[i - 1]
    roots = np.roots(np.polyfit(ts, fs, 2)).astype(complex)
    inside = [r.real for r in roots if abs(r.imag) <= 1e-12 * hi and -1e-12 * hi <= r.real <= hi * (1 + 1e-12)]
    if not inside:  # rounding at a sample: the linear interpolation's answer
        return float(t[i - 1] + (level - fraction[i - 1]) / (fraction[i] - fraction[i - 1]) * hi)
    return float(t[i - 1] + min(inside))


def solve_transient(scene, level: str = "coarse", progress=None, snapshot_every: int = 10, first_step: float = FIRST_STEP,
                    largest_step: float = LARGEST_STEP, growth: float = GROWTH, refinement: int = 0) -> Transient:
    """progress(t) is called after every time step; steps in units of η̄. refinement=k halves
    every step of the schedule k times (k < 0 doubles them): the time study's levels."""
    first_step, largest_step, growth = first_step / 2**refinement, largest_step / 2**refinement, growth ** (0.5**refinement)
    protocol = scene.protocol
    model = make_model(scene, level, relaxed=False)
    eta = scene.material.eta_bar_s
    u = solve_steady(scene, level, include_fields=False, model=model).u.reshape(-1)[model.free]  # sequenced in 3D
    q = model.relaxed_log_stretch(model.full(u))
    out = Transient(model)
    w_before = _peak(model, u)
    out.t_s += [0.0, protocol.activation_on_s]
    out.peak_m += [w_before, w_before]
    out.snapshots.append((protocol.activation_on_s, model.full(u).reshape(-1, 3), q))
    if scene.is_active:
        u, _ = follow(model, u, q, 0.0, "field", False)  # the instant: viscous variables held
    t, dt_eta = protocol.activation_on_s, first_step
    out.t_s.append(t)
    out.peak_m.append(_peak(model, u))
    options = newton_options(model)
    pressure, relaxed = scene.load.pressure_Pa, False
    trail = [(t, u)]  # the last converged states (t, u): the predictor's points
    symmetric = options["symmetric"] and not model.viscous(False)  # q(F̄) breaks the symmetry
    stage_options = {**options, "symmetric": symmetric, "tangent": TangentSolver(symmetric)}  # one analysis for all stages
    while t < protocol.end_s - 1e-12 * protocol.end_s:
        dt = min(dt_eta * eta, protocol.end_s - t)
        points, iterations = list(trail), []

        def solve_stage(q_base, h_stage, fraction):
            """A stage's equilibrium at t + fraction·dt, from the secant through the last two states."""
            t_stage = t + fraction * dt
            (ta, ua), (tb, ub) = points[-2:] if len(points) > 1 else points * 2
            guess = ub if tb == ta else ub + (ub - ua) * (t_stage - tb) / (tb - ta)
            u_stage, q_stage, history = newton(
                lambda x, nt: model.evaluate(x, q_base, h_stage, pressure, 1.0, nt), guess, **stage_options)
            points.append((t_stage, u_stage))
            iterations.append(len(history) - 1)
            return u_stage, q_stage

        try:
            u_new, q_new = sdirk2.step(q, dt / eta, solve_stage)
        except (NewtonFailure, FloatingPointError):
            dt_eta /= 2
            if dt_eta < SMALLEST_STEP:
                raise TimeStepFailure(f"time step below {SMALLEST_STEP} η̄ at t = {t:.6g} s") from None
            continue
        relaxed = relaxed or np.abs(q_new - q).max(initial=0.0) < RELAXED_DQ
        trail, u, q, t = points[-2:], u_new, q_new, t + dt
        out.t_s.append(t)
        out.peak_m.append(_peak(model, u))
        out.newton_iterations += sum(iterations)
        out.time_steps += 1
        if out.time_steps % snapshot_every == 0:
            out.snapshots.append((t, model.full(u).reshape(-1, 3), q))
        if progress is not None:
            progress(t)
        dt_eta = dt_eta * RELAXED_GROWTH if relaxed else min(dt_eta * growth, largest_step)
    out.u_final, out.q_final = model.full(u).reshape(-1, 3), q
    out.snapshots.append((t, out.u_final, q))
    try:
        u_rel, _, _ = newton(lambda x, nt: model.evaluate(x, q, 0.0, pressure, 1.0, nt, relaxed=True), u, **options)
        out.u_relaxed = model.full(u_rel).reshape(-1, 3)
    except NewtonFailure:
        out.u_relaxed = solve_steady(scene, level, model=model).u
    w_final = peak_deflection(model, out.u_relaxed)
    if scene.is_active and w_final != w_before:
        i_on = 2  # the sample just after the step
        out.metrics = quantities.step_response(out.t_s[i_on:], out.peak_m[i_on:], protocol.activation_on_s, w_before, w_final)
        fraction = (np.asarray(out.peak_m[i_on:]) - w_before) / (w_final - w_before)
        for name, level in (("t63_s", 0.63), ("t90_s", 0.90)):
            if out.metrics[name]:  # reached after the step: from the step's own quadratic
                out.metrics[name] = step_crossing(np.asarray(out.t_s[i_on:]), fraction, level) - protocol.activation_on_s
    else:
        out.metrics = {"t63_s": None, "t90_s": None, "instant_fraction": None}
    out.metrics["final_relaxed_peak_deflection_m"] = w_final
    return out
