"""The default time protocol of docs/theory.md §6 on the full field.

1. The relaxed passive state under the bias pressure (λv² = I4 everywhere),
   the steady solve's (mesh-sequenced in 3D).
2. At `activation_on_s` the fields step on: the instantaneous response is the
   equilibrium with the viscous variables held (h = 0), reached by a field
   continuation.
3. Backward-Euler time steps to `end_s`, the viscous update inside every
   residual (consistent tangent). Steps start at η̄/100 and grow by 5 % up to
   η̄/10 while the branch relaxes; once a step changes no viscous variable by
   more than RELAXED_DQ the branch has relaxed, the state no longer moves, and
   the steps double up to the end (backward Euler is stable for any step), so
   the cost does not grow with the protocol's length in units of η̄. A step
   whose Newton iteration fails is halved and retried. Backward
   Euler is first order: `refined=True` halves every step (η̄/200, growth
   sqrt(1.05), η̄/20) so that the reference build can extrapolate t63 and t90
   (docs/fullfield.md gives the schedule's measured error).
4. The fully relaxed state under the new loads (a Newton solve from the last
   state with the branch relaxed; the steady solve where that fails, as when
   η̄ is long against the protocol and the last state is far from relaxed) is
   the reference value of t63 and t90.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from contractile import quantities
from contractile.fullfield.build import make_model
from contractile.fullfield.post import peak_deflection
from contractile.fullfield.solver import NewtonFailure, newton
from contractile.fullfield.steady import follow, newton_options, solve_steady

FIRST_STEP, GROWTH, LARGEST_STEP, SMALLEST_STEP = 1e-2, 1.05, 0.1, 1e-6  # in units of η̄
# Relaxed: no ln λv moved by more than this in a step (at a step ≥ η̄/200 the branch's elastic log
# strain is then below 4e-7); from there the steps grow by RELAXED_GROWTH with no cap.
RELAXED_DQ, RELAXED_GROWTH = 1e-9, 2.0


class TimeStepFailure(RuntimeError):
    """The time step fell below SMALLEST_STEP η̄ without convergence."""


@dataclass
class Transient:
    model: object  # SolidSheet or AxisymmetricSheet
    t_s: list[float] = field(default_factory=list)
    peak_m: list[float] = field(default_factory=list)
    snapshots: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)  # (t, u nodal, q)
    u_final: np.ndarray | None = None  # nodal displacement at end_s
    q_final: np.ndarray | None = None
    u_relaxed: np.ndarray | None = None  # the fully relaxed state under the new loads
    metrics: dict = field(default_factory=dict)
    newton_iterations: int = 0


def _peak(model, u_free: np.ndarray) -> float:
    return peak_deflection(model, model.full(u_free).reshape(-1, 3))


def solve_transient(scene, level: str = "coarse", progress=None, snapshot_every: int = 10, first_step: float = FIRST_STEP,
                    largest_step: float = LARGEST_STEP, growth: float = GROWTH, refined: bool = False) -> Transient:
    """progress(t) is called after every time step; steps in units of η̄.
    refined=True halves the whole schedule (for Richardson extrapolation in time)."""
    if refined:
        first_step, largest_step, growth = first_step / 2, largest_step / 2, growth**0.5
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
    pressure, steps, relaxed = scene.load.pressure_Pa, 0, False
    u_prev, dt_prev = None, None
    while t < protocol.end_s - 1e-12 * protocol.end_s:
        dt = min(dt_eta * eta, protocol.end_s - t)
        guess = u if u_prev is None else u + (u - u_prev) * dt / dt_prev
        try:
            u_new, q_new, history = newton(lambda x, nt: model.evaluate(x, q, dt / eta, pressure, 1.0, nt), guess, **options)
        except (NewtonFailure, FloatingPointError):
            dt_eta /= 2
            if dt_eta < SMALLEST_STEP:
                raise TimeStepFailure(f"time step below {SMALLEST_STEP} η̄ at t = {t:.6g} s") from None
            continue
        relaxed = relaxed or np.abs(q_new - q).max(initial=0.0) < RELAXED_DQ
        u_prev, dt_prev, u, q, t = u, dt, u_new, q_new, t + dt
        out.newton_iterations += len(history) - 1
        steps += 1
        out.t_s.append(t)
        out.peak_m.append(_peak(model, u))
        if steps % snapshot_every == 0:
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
    else:
        out.metrics = {"t63_s": None, "t90_s": None, "instant_fraction": None}
    out.metrics["final_relaxed_peak_deflection_m"] = w_final
    return out
