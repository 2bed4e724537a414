"""Implicit (backward-Euler) update of the viscous fiber stretch, docs/theory.md §3.

With q = ln λv, x = I4e = I4 e^(−2q) and h = Δt/η̄, the flow rule
d q/dt = (x − 1) x / (2 η̄) discretised by backward Euler reads

    q = q_n + (h/2) (x − 1) x.

In y = ln x = ln I4 − 2q this is one scalar equation per point,

    φ(y) = y + h (e^(2y) − e^y) = β,   β = ln I4 − 2 q_n  (the elastic trial),

whose root always lies between 0 (fully relaxed) and β (no flow): the update
never overshoots the relaxed state, for any step. It is solved by Newton's
method safeguarded by bisection on that bracket, so it converges for every
h ≥ 0. φ is monotone for h ≤ 8; beyond that a second root can exist only where
the elastic fiber is compressed below λe² = 1/2, and the bracketed Newton
started from the linearised root β/(1+h) returns one of them.

The two stages of the full field's SDIRK step (fullfield/sdirk2.py) are updates of this same form, with q_n
replaced by a stage's known base and h by the stage's step.

Points without fibers (a0 = 0, so I4 = 0: isotropic sheets, the outside of a
pattern) have no viscous flow; their q is returned unchanged.

The consistent tangent of this update is part of the material kernel
(contractile.law.solid_point_function); this module only returns q.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def relaxed_log_viscous_stretch(I4):
    """q = ln λv of the fully relaxed branch: λv² = I4, so q = ½ ln I4; q = 0 where there is no
    fiber (I4 = 0). I4: numbers or arrays, or CasADi expressions (the generated model, reduced/codegen.py)."""
    symbolic = isinstance(I4, (ca.SX, ca.MX, ca.DM))
    where, log = (ca.if_else, ca.log) if symbolic else (np.where, np.log)
    I4 = I4 if symbolic else np.asarray(I4, dtype=float)
    fiber = I4 > 0
    return where(fiber, 0.5 * log(where(fiber, I4, 1.0)), 0.0)


def update_log_viscous_stretch(I4, q_n, h, tol: float = 1e-14, max_iter: int = 200) -> np.ndarray:
    """q_{n+1} = ln λv after a backward-Euler step h = Δt/η̄ at fiber invariant I4."""
    I4 = np.asarray(I4, dtype=float)
    q_n = np.broadcast_to(np.asarray(q_n, dtype=float), I4.shape)
    h = np.broadcast_to(np.asarray(h, dtype=float), I4.shape)
    if np.any(I4 < 0) or not np.all(np.isfinite(I4)):
        raise ValueError("fiber invariant I4 must be finite and >= 0 (0: no fiber)")
    if np.any(h < 0) or not np.all(np.isfinite(h)):
        raise ValueError("viscous step h = dt/eta_bar must be finite and >= 0")
    fiber = I4 > 0
    if not fiber.all():
        q = np.array(q_n, dtype=float)
        q[fiber] = update_log_viscous_stretch(I4[fiber], q_n[fiber], h[fiber], tol, max_iter)
        return q
    beta = np.log(I4) - 2 * q_n
    lo, hi = np.minimum(beta, 0.0), np.maximum(beta, 0.0)
    y = beta / (1 + h)
    for _ in range(max_iter):
        ey = np.exp(y)
        g = y + h * (ey * ey - ey) - beta
        lo = np.where(g < 0, y, lo)
        hi = np.where(g > 0, y, hi)
        dg = 1 + h * ey * (2 * ey - 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = y - g / dg
        inside = (dg > 0) & (newton > lo) & (newton < hi)
        y_next = np.where(inside, newton, 0.5 * (lo + hi))
        y_next = np.where(g == 0, y, y_next)
        if np.all(np.abs(y_next - y) <= tol * (1 + np.abs(y))):
            y = y_next
            break
        y = y_next
    else:
        raise RuntimeError("viscous update did not converge")  # cannot happen on a bracket; kept loud
    return (np.log(I4) - y) / 2


def explicit_euler_log_viscous_stretch(I4, q_n, h) -> np.ndarray:
    """The seed paper's forward-Euler update, q = q_n + (h/2)(x_n − 1) x_n.

    Kept only as the baseline the implicit update is tested against: it is
    at small strain it overshoots the relaxed state for h > 1 and diverges for h > 2
    (amplification factor 1 − h).
    """
    x_n = np.asarray(I4, dtype=float) * np.exp(-2 * np.asarray(q_n, dtype=float))
    return q_n + np.asarray(h) / 2 * (x_n - 1) * x_n
