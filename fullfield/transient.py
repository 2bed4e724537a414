"""The default time protocol of docs/theory.md §6 on the full field.

1. The relaxed passive state under the bias pressure (λv² = I4 everywhere),
   the steady solve's (mesh-sequenced in 3D).
2. At `activation_on_s` the fields step on: the instantaneous response is the
   equilibrium with the viscous variables held (h = 0), reached from the coarser
   levels' instants in 3D, by a field continuation otherwise (fullfield/instant.py).
3. Two-stage SDIRK time steps to `end_s` (second order, L-stable: fullfield/sdirk2.py), the
   viscous update inside every residual of each stage (consistent tangent). Steps start
   at η̄/50 and grow by 10 % up to η̄/5 while the branch relaxes; from there SDIRK2's embedded
   error estimate may lengthen them (solve_transient's tolerance); once a step changes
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
from contractile.fullfield.instant import instantaneous
from contractile.fullfield.linsolve import TangentSolver
from contractile.fullfield.model import SolidSheet
from contractile.fullfield.post import peak_deflection
from contractile.fullfield.sheet import SheetModel
from contractile.fullfield.solver import NewtonFailure, newton
from contractile.fullfield.steady import newton_options, solve_steady

# in units of η̄; second order, this schedule's t90 is close to its limit (docs/fullfield.md measures it)
FIRST_STEP, GROWTH, LARGEST_STEP, SMALLEST_STEP = 2e-2, 1.1, 0.2, 1e-6
# Relaxed: no ln λv moved by more than this in a step (at a step ≥ η̄/200 the branch's elastic log
# strain is then below 4e-7); from there the steps grow by RELAXED_GROWTH with no cap.
RELAXED_DQ, RELAXED_GROWTH = 1e-9, 2.0
# The error-sized steps (solve_transient's tolerance): the controller's safety factor and bounds
SAFETY, STEP_SHRINK, STEP_GROWTH = 0.9, 0.2, 2.0
# The instant's continuation cuts a step whose Newton has not reduced |R| tenfold in this many iterations
# (its converging steps have by their third: docs/fullfield.md)
INSTANT_STALL = 4
# The 3D solid's default tolerance: the tail it lengthens moves the normalized response by less than
# the schedule's own error (docs/fullfield.md)
TAIL_TOLERANCE = 1e-4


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
    newton_iterations: int = 0  # the rejected steps' included
    time_steps: int = 0
    rejected_steps: int = 0  # by the embedded error estimate (tolerance)
    factorizations: int = 0  # of the stages' tangents


def _peak(model, u_free: np.ndarray) -> float:
    return peak_deflection(model, model.full(u_free).reshape(-1, 3))


def next_step(dt_eta: float, error: float, tolerance: float) -> float:
    """The step after one whose embedded estimate was `error` (sdirk2.step_estimated): the estimate
    is O(h²), so h (tolerance/error)^(1/2), with a safety factor, between STEP_SHRINK and STEP_GROWTH
    times the last step."""
    if error == 0.0:
        return dt_eta * STEP_GROWTH
    return dt_eta * min(STEP_GROWTH, max(STEP_SHRINK, SAFETY * (tolerance / error) ** 0.5))


def solve_transient(scene, level: str = "coarse", progress=None, snapshot_every: int = 10, first_step: float = FIRST_STEP,
                    largest_step: float = LARGEST_STEP, growth: float = GROWTH, refinement: int = 0,
                    tolerance: float | None = None, keep_factorization: bool | None = None,
                    residual_first: bool | None = None, symmetric_part: bool | None = None,
                    instant_stall: int | None = INSTANT_STALL, sequenced_instant: bool = True) -> Transient:
    """progress(t) is called after every time step; steps in units of η̄. refinement=k halves
    every step of the schedule k times (k < 0 doubles them): the time study's levels.
    tolerance: once the schedule has reached its cap, lengthen the steps beyond it where SDIRK2's
    embedded estimate (largest |Δ ln λv| of the first-order solution's local error) allows: the
    next step is the longer of the cap and next_step's, and a step longer than the cap whose
    estimate is above the tolerance is rejected and retried shorter (never shorter than the cap).
    The steps up to the cap, where t90 and τ are decided, stay the schedule's, the time study's;
    the relaxing tail is no longer held at the cap. refinement=k divides the tolerance by 4^k (the
    estimate is O(h²)); 0: the fixed schedule throughout. keep_factorization: each
    stage's Newton solve starts from the last stage's factorization as a Krylov preconditioner
    (linsolve.TangentSolver across_solves), factoring anew only where that does not converge.
    residual_first: a stage's Newton iterate's tangent is assembled only where it has not converged
    (solver.newton). symmetric_part: the stages' tangents preconditioned with the LDLᵀ of their
    symmetric part (linsolve.TangentSolver). The tolerance defaults to TAIL_TOLERANCE and all three
    levers to on for the 3D solid, off for the axisymmetric one (whose
    residual costs its tangent, and whose systems are small: steady.newton_options).
    instant_stall: the instant's continuation cuts a step whose Newton has not reduced |R| tenfold
    in that many iterations (steady.follow; None: only after Newton's max_iter).
    sequenced_instant: the instant from the coarser levels' instants where the start was mesh-sequenced
    (the 3D solid: instant.instantaneous); False: the continuation on this level alone."""
    first_step, largest_step, growth = first_step / 2**refinement, largest_step / 2**refinement, growth ** (0.5**refinement)
    protocol = scene.protocol
    model = make_model(scene, level, relaxed=False)
    solid = isinstance(model, SolidSheet)
    tolerance = (TAIL_TOLERANCE if solid else 0.0) if tolerance is None else tolerance
    keep_factorization = solid if keep_factorization is None else keep_factorization
    residual_first = solid if residual_first is None else residual_first
    symmetric_part = solid if symmetric_part is None else symmetric_part
    tolerance /= 4**refinement  # the estimate is O(h²)
    eta = scene.material.eta_bar_s
    start = solve_steady(scene, level, include_fields=False, model=model)  # sequenced in 3D
    u = start.u.reshape(-1)[model.free]
    q = model.relaxed_log_stretch(model.full(u))
    out = Transient(model)
    w_before = _peak(model, u)
    out.t_s += [0.0, protocol.activation_on_s]
    out.peak_m += [w_before, w_before]
    out.snapshots.append((protocol.activation_on_s, model.full(u).reshape(-1, 3), q))
    if scene.is_active:
        u = instantaneous(start, instant_stall, sequenced_instant)  # the instant: viscous variables held
    del start  # and with it the coarser levels' states
    t, dt_eta = protocol.activation_on_s, first_step
    scheduled = first_step  # the fixed schedule's step here: the tolerance's steps are never shorter
    out.t_s.append(t)
    out.peak_m.append(_peak(model, u))
    options = newton_options(model)
    pressure, relaxed = scene.load.pressure_Pa, False
    trail = [(t, u)]  # the last converged states (t, u): the predictor's points
    symmetric = options["symmetric"] and not model.viscous(False)  # q(F̄) breaks the symmetry
    stage_options = {**options, "symmetric": symmetric,  # one analysis for all stages
                     "tangent": TangentSolver(symmetric, across_solves=keep_factorization, symmetric_part=symmetric_part), "residual_first": residual_first}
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
            u_new, q_new, error = sdirk2.step_estimated(q, dt / eta, solve_stage)
        except (NewtonFailure, FloatingPointError):
            dt_eta /= 2
            scheduled = min(scheduled, dt_eta)
            if dt_eta < SMALLEST_STEP:
                raise TimeStepFailure(f"time step below {SMALLEST_STEP} η̄ at t = {t:.6g} s") from None
            continue
        if error > tolerance and dt_eta > scheduled and not relaxed:
            out.rejected_steps += 1
            out.newton_iterations += sum(iterations)
            dt_eta = max(scheduled, next_step(dt_eta, error, tolerance))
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
        scheduled = min(scheduled * growth, largest_step)
        if relaxed:
            dt_eta *= RELAXED_GROWTH
        elif tolerance and scheduled == largest_step:
            dt_eta = max(scheduled, next_step(dt_eta, error, tolerance))
        else:
            dt_eta = scheduled
    out.factorizations = stage_options["tangent"].factorizations
    out.u_final, out.q_final = model.full(u).reshape(-1, 3), q
    out.snapshots.append((t, out.u_final, q))
    try:
        u_rel, _, _ = newton(lambda x, nt: model.evaluate(x, q, 0.0, pressure, 1.0, nt, relaxed=True), u, **options)
        out.u_relaxed = model.full(u_rel).reshape(-1, 3)
    except NewtonFailure:
        out.u_relaxed = solve_steady(scene, level, model=model).u
    w_final = peak_deflection(model, out.u_relaxed)
    if scene.is_active and w_final != w_before:
        out.metrics = quantities.step_response_quadratic(out.t_s[2:], out.peak_m[2:], protocol.activation_on_s, w_before, w_final)
    else:
        out.metrics = {"t63_s": None, "t90_s": None, "instant_fraction": None, "viscous_tau_s": None}
    out.metrics["final_relaxed_peak_deflection_m"] = w_final
    return out
