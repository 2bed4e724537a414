"""Is a stalled pressure path a pressure maximum? Raising the apex answers.

Pressure control stalls near a pressure maximum (snap-through) and at a plain
solver failure alike: its step falls below 1e-4 of the load in both cases.
From the last converged state the apex deflection is then prescribed, in
steps of 0.5 %, with the pressure as an unknown:

    R(u; p) = R_int(u) − p f(u) = 0,   w_apex(u) = w* (1 + k δ),

which stays regular through a maximum. If the pressure rises and then falls
within 10 %, the path has a maximum: a snap-through at the largest pressure
met. Otherwise the stall is reported as the failure it is. ∂R/∂p = −f comes
from the residual at p = 0 (R is affine in p); w_apex is the mid-surface's
deflection at the centre, interpolated as in fullfield/post.py.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import bmat, csr_matrix

from contractile.fullfield.axisym import AxisymmetricSheet
from contractile.fullfield.linsolve import solve as linear_solve
from contractile.fullfield.post import DEFLECTION_COMPONENT, mid_surface_columns
from contractile.fullfield.sheet import SheetModel

RAISE = 5e-3  # the apex goes up in steps of 0.5 % of its height at the stall
STEPS = 20  # up to 10 % higher: a stall further than that from a maximum is a failure


def apex_row(model: SheetModel) -> np.ndarray:
    """w_apex = row · u_free: the centre of the mid-surface, its out-of-plane component."""
    lo, hi, weight = mid_surface_columns(model.sheet)
    X = model.X[lo]
    radius = X[:, 0] if isinstance(model, AxisymmetricSheet) else np.hypot(X[:, 0], X[:, 1])
    centre = int(np.argmin(radius))
    component = DEFLECTION_COMPONENT[type(model)]
    position = np.full(model.n_nodes * 3, -1)
    position[model.free] = np.arange(model.n_free)
    row = np.zeros(model.n_free)
    for node, share in ((lo[centre], 1 - weight), (hi[centre], weight)):
        if share and position[3 * node + component] >= 0:
            row[position[3 * node + component]] += share
    return row


def _at_apex(model: SheetModel, u, pressure, row, target, force_scale, max_iter=15):
    """Newton on (u, p) with w_apex = target; converged at |R| <= 1e-9 of the force scale, or at
    the round-off floor (|R| <= 1e-6 of it and a correction below 1e-12 of the apex height),
    as fullfield.solver.newton. None if it does not converge."""
    q = np.zeros((model.n_el, model.n_qp))
    for _ in range(max_iter):
        R, K, _ = model.evaluate(u, q, 0.0, pressure, 0.0, True, relaxed=True)
        R0, _, _ = model.evaluate(u, q, 0.0, 0.0, 0.0, False, relaxed=True)
        gap = float(row @ u) - target
        if np.abs(R).max() <= 1e-9 * force_scale and abs(gap) <= 1e-12 * abs(target):
            return u, pressure
        dR_dp = (R - R0) / pressure
        J = bmat([[K, csr_matrix(dR_dp.reshape(-1, 1))], [csr_matrix(row.reshape(1, -1)), None]], format="csr")
        step = -linear_solve(J, np.concatenate([R, [gap]]))
        if not np.all(np.isfinite(step)):
            return None
        u, pressure = u + step[:-1], pressure + step[-1]
        if np.abs(step[:-1]).max() <= 1e-12 * abs(target) and np.abs(R).max() <= 1e-6 * force_scale:
            return u, pressure
    return None


def pressure_maximum(model: SheetModel, u_free: np.ndarray, pressure: float, force_scale: float) -> float | None:
    """From the state u_free converged at `pressure` (no field, relaxed), raise the apex in
    steps of RAISE: the largest pressure on the way if it then falls (the maximum, to the
    step), None if it keeps rising over STEPS steps or a step does not converge."""
    row = apex_row(model)
    height = float(row @ u_free)
    u, best = u_free.copy(), pressure
    for k in range(1, STEPS + 1):
        solved = _at_apex(model, u, best, row, height * (1 + k * RAISE), force_scale)
        if solved is None:
            return None
        u, p = solved
        if p < best:
            return best
        best = p
    return None
