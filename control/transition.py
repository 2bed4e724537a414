"""The open-loop fastest transition between two shapes, under the NMPC's limits.

From rest under fields E_A (the relaxed equilibrium), reach the peak y_B [mm] and stay within
a tolerance of it, as early as possible. On a grid of K samples of h (backward Euler, as the
NMPC's model; fields piecewise constant, as squared fields a = (E / 10 MV/m)²), the earliest
arrival sample k* is found by bisection on feasibility problems, solved by CasADi Opti with
IPOPT:

    min  w_s Σ s_k + ρ Σ |a_k − a_{k−1}|²
    s.t. x_{k+1} = x_k + h ode(x_{k+1}, z_{k+1}, E_k),  alg(x_{k+1}, z_{k+1}, E_k) = 0
         |peak_k − y_B| ≤ tol + s_k  for k ≥ k*,   s_k ≥ 0
         0 ≤ a_k ≤ (E_max / E_ref)²,  margin_k ≥ m_min (Rayleigh quotient at the start's softest mode)

k* is feasible where the slacks vanish. "Stay" holds to the end of the grid (several η̄), with the
fields still free: they keep easing as the viscous branch relaxes. ρ is small; it only picks one
plan among equally fast ones. The reference for the gain: the plain step to the fields that hold
y_B at rest (holding_fields), which arrives when the viscous branch has relaxed.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from contractile.control.model import MM, MV, SampledModel, sampled
from contractile.control.nmpc import FIELD_REF_MV, ROUND_OFF, Tuning, fields_of, squared

STEP_SPAN = 5  # the plain step is followed over 5 grids: its arrival is later than the optimal one's


@dataclass
class Transition:
    h: float  # [s]
    fields_MV: np.ndarray  # (K, 2): held over [k h, (k + 1) h)
    peak_mm: np.ndarray  # the model's peak at the K sample ends
    arrival_s: float  # from then on within tolerance_mm of the target
    step_arrival_s: float  # the same for the plain step to the holding fields (inf: not within STEP_SPAN grids)
    start_fields_MV: np.ndarray
    holding_fields_MV: np.ndarray
    target_mm: float
    tolerance_mm: float


def relaxed_state(model: SampledModel, fields_MV, pressure_Pa: float):
    """(x, ζ) at rest under the fields, ode = 0 and alg = 0, from the relaxed passive state by
    continuation in the fields (quarters)."""
    m = model.model
    xs, zs, fs = ca.MX.sym("x", model.n_x), ca.MX.sym("zeta", model.n_z), ca.MX.sym("f", 2)
    u, z = ca.vertcat(pressure_Pa, MV * fs), zs * model.z_scale
    rest = ca.Function("rest", [ca.vertcat(xs, zs), fs], [ca.vertcat(m.ode(xs, z, u), m.alg(xs, z, u))])
    newton = ca.rootfinder("rest_newton", "newton", rest, {"abstol": 1e-11, "error_on_fail": True})
    sol = np.concatenate(model.relaxed_passive())
    for tau in (0.25, 0.5, 0.75, 1.0):
        sol = np.array(newton(sol, tau * np.asarray(fields_MV, dtype=float))).ravel()
    return sol[: model.n_x], sol[model.n_x:]


def holding_fields(model: SampledModel, target_mm: float, start_fields_MV, pressure_Pa: float, tuning: Tuning):
    """Fields that hold target_mm at rest: one field moved from the start's (the matrix field to
    raise, the fiber field to lower; bisection on the relaxed peak)."""
    def peak(fields):
        x, zeta = relaxed_state(model, fields, pressure_Pa)
        return float(model.peak_mm(x, zeta, fields, pressure_Pa))

    start = np.asarray(start_fields_MV, dtype=float)
    index = 0 if target_mm > peak(start) else 1
    low, high = start[index], tuning.field_max[index]
    for _ in range(30):
        trial = start.copy()
        trial[index] = 0.5 * (low + high)
        try:
            too_far = (peak(trial) > target_mm) == (index == 0)
        except RuntimeError:  # past the model's pull-in
            too_far = True
        low, high = (low, trial[index]) if too_far else (trial[index], high)
    held = start.copy()
    held[index] = 0.5 * (low + high)
    return held


def _arrival(peaks, target_mm, tolerance_mm, h) -> float:
    """The time after which every peak stays within the tolerance [s] (inf if the last does not)."""
    outside = np.flatnonzero(np.abs(np.asarray(peaks) - target_mm) > tolerance_mm)
    if len(outside) and outside[-1] == len(peaks) - 1:
        return float("inf")
    return h * (outside[-1] + 2 if len(outside) else 1)


def fastest(model: SampledModel, target_mm: float, start_fields_MV=(0.0, 0.0), tuning: Tuning | None = None,
            h: float = 0.01, duration_s: float = 0.6, tolerance_mm: float | None = None,
            margin_offset: float = 0.0) -> Transition:
    """The fastest move of `model` from rest under start_fields_MV to target_mm (tolerance: default 1 %
    of the move) at the scene's pressure, on K = duration_s / h samples. margin_offset: the plant's pull-in margin minus the
    model's at the start (the NMPC's correction, as each rung's margin has its own scale; 0: the
    model's own). Raises ValueError if even the whole grid cannot reach it (outside the reachable
    set within the limits)."""
    tuning = tuning or Tuning()
    m, K = model.model, int(round(duration_s / h))
    p = model.scene.load.pressure_Pa  # the model's passive state is at the scene's pressure
    start = np.asarray(start_fields_MV, dtype=float)
    x0, zeta0 = relaxed_state(model, start, p)
    start_mm = float(model.peak_mm(x0, zeta0, start, p))
    tol = 0.01 * abs(target_mm - start_mm) if tolerance_mm is None else tolerance_mm
    _, mode = model.margin(x0, zeta0, start, p)
    held = holding_fields(model, target_mm, start, p, tuning)
    step_peaks, states = _play(model, x0, zeta0, start, np.tile(held, (STEP_SPAN * K, 1)), h, p)

    opti = ca.Opti()
    a, s = opti.variable(2, K), opti.variable(K)
    X, Zeta = opti.variable(model.n_x, K + 1), opti.variable(model.n_z, K)
    after = opti.parameter(K)  # 1 from the arrival sample on
    opti.subject_to(X[:, 0] == x0)
    cost = 1e3 * ca.sum1(s)
    for k in range(K):
        E = FIELD_REF_MV * ca.sqrt(a[:, k] + ROUND_OFF)
        u, z = ca.vertcat(p, MV * E), Zeta[:, k] * model.z_scale
        opti.subject_to(X[:, k + 1] == X[:, k] + h * m.ode(X[:, k + 1], z, u))
        opti.subject_to(m.alg(X[:, k + 1], z, u) == 0)
        opti.subject_to(model.rayleigh(X[:, k + 1], Zeta[:, k], E, p, mode) + margin_offset >= tuning.margin_min)
        miss = after[k] * (model.peak_mm(X[:, k + 1], Zeta[:, k], E, p) - target_mm)
        opti.subject_to(opti.bounded(-tol - s[k], miss, tol + s[k]))
        cost += 1e-3 * ca.sumsqr(a[:, k] - (squared(start) if k == 0 else a[:, k - 1]))
        opti.set_initial(X[:, k + 1], states[k][: model.n_x])
        opti.set_initial(Zeta[:, k], states[k][model.n_x:])
    opti.subject_to(s >= 0)
    opti.subject_to(opti.bounded(0, a, np.tile(squared(tuning.field_max)[:, None], (1, K))))
    opti.set_initial(a, np.tile(squared(held)[:, None], (1, K)))
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False, "show_eval_warnings": False},
                {"print_level": 0, "sb": "yes", "max_iter": 300, "tol": 1e-8})

    def plan(k_star):
        opti.set_value(after, (np.arange(K) >= k_star).astype(float))
        try:
            sol = opti.solve()
        except RuntimeError:
            return None
        if float(np.max(sol.value(s))) > 1e-6:
            return None
        opti.set_initial(sol.value_variables())
        return fields_of(np.array(sol.value(a)).reshape(2, K).T)

    low, high, best = 0, K - 1, plan(K - 1)  # the last sample alone: reachable at all?
    if best is None:
        raise ValueError(f"the target {target_mm:.3f} mm is not reachable from rest at fields {start} MV/m within "
                         f"the limits ({tuning.matrix_max_MV:g}, {tuning.fiber_max_MV:g} MV/m, margin >= "
                         f"{tuning.margin_min:g}) in {duration_s:g} s")
    while high - low > 1:
        middle = (low + high) // 2
        fields = plan(middle)
        low, high, best = (low, middle, fields) if fields is not None else (middle, high, best)
    peaks, _ = _play(model, x0, zeta0, start, best, h, p)
    return Transition(h, best, peaks, _arrival(peaks, target_mm, tol, h), _arrival(step_peaks, target_mm, tol, h),
                      start, held, target_mm, tol)


def _play(model, x0, zeta0, start, fields, h, p):
    """The model under the fields, sample by sample (backward Euler at h): peaks [mm] and states."""
    at_h = model if abs(model.h - h) < 1e-12 else sampled(model.scene, model.model.rung_name, model.model.layout.nodes, h)
    x, zeta, before, peaks, states = x0, zeta0, start, [], []
    for f in fields:
        x, zeta = at_h.step(x, zeta, f, p, before)
        before = f
        peaks.append(float(at_h.peak_mm(x, zeta, f, p)))
        states.append(np.concatenate([x, zeta]))
    return np.array(peaks), states


def replay(transition: Transition, plant, settle_s: float = 3.0) -> dict:
    """Play the move on a plant stepped at the transition's h (plant.advance): first `settle_s` at the
    start fields (to rest: 12 η̄), then the move. Returns the plant's peaks [mm] at the sample ends and
    the time after which they stay within the tolerance."""
    h = transition.h
    for _ in range(int(round(settle_s / h))):
        plant.advance(transition.start_fields_MV)
    peaks = np.array([MM * plant.advance(f).peak_m for f in transition.fields_MV])
    return {"peak_mm": peaks, "arrival_s": _arrival(peaks, transition.target_mm, transition.tolerance_mm, h)}
