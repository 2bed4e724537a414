"""Past a limit point: pseudo-arc-length continuation, the load an unknown.

Under load control a path ends at its limit point: the pressure maximum of
the inflated membrane, voltage pull-in in nominal mode (reduced.steady.follow
stops there and `run` reports it). With the load fraction τ (pressure τ p,
or the field √τ E at full pressure) as an unknown, the path y = (x/R, τ)
(lengths scaled by R) is followed by arc length: each point solves

    ∇Π(x; τ) = 0,   t·(y − y_pred) = 0,

t the unit secant of the last two points, y_pred = y_k + Δs t; the first
step away from the limit state prescribes the apex height instead (the
secant is not known yet). Apex-height control alone fails where the path
turns in height: past voltage pull-in it does, a little above the limit
state's height. ∇Π is affine in τ in both stages (the
pressure's work is linear in p, the field energies in E²), so ∂∇Π/∂τ is the
difference of two residual evaluations. Each point carries its stability
under load control: past the limit point the Hessian is indefinite, the
branch a real sheet jumps across.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import bmat, csc_matrix
from scipy.sparse.linalg import splu

from contractile.reduced.steady import NoConvergence, _arguments, is_stable

APEX = 0  # every rung's layout puts the apex height first (reduced.ladder)


def _load(data, stage: str, tau: float) -> tuple[float, float]:
    """(pressure, field scale) at load fraction τ of the stage."""
    return (tau * data.pressure, 0.0) if stage == "pressure" else (data.pressure, np.sqrt(max(tau, 0.0)))


def _corrector(rung, data, stage, q, x, tau, constraint, tol=1e-10, max_iter=30):
    """Newton on (x, τ): ∇Π = 0 and one scalar constraint c(x, τ) = (value, ∂c/∂x, ∂c/∂τ).
    ∇Π and its Hessian at τ from their values at τ = 0 and 1 (affine), so that τ may
    cross 0 in an iteration (the field enters as √τ)."""
    f = rung.functions
    scale = tol * data.pressure * data.radius * data.thickness

    def at(name, x, t):
        value = f[name](*_arguments(data, x, *_load(data, stage, t), q))
        return np.array(value).ravel() if name == "residual" else csc_matrix(value.sparse())

    for _ in range(max_iter):
        g0, g1 = at("residual", x, 0.0), at("residual", x, 1.0)
        g, dg_dtau = g0 + tau * (g1 - g0), g1 - g0
        c, dc_dx, dc_dtau = constraint(x, tau)
        if not np.all(np.isfinite(g)):
            raise NoConvergence("the residual is not finite on the continued path")
        if np.abs(g).max() <= scale and abs(c) <= 1e-12:
            return x, tau
        K0, K1 = at("jacobian", x, 0.0), at("jacobian", x, 1.0)
        J = bmat([[K0 + tau * (K1 - K0), csc_matrix(dg_dtau.reshape(-1, 1))],
                  [csc_matrix(dc_dx.reshape(1, -1)), csc_matrix([[dc_dtau]])]], format="csc")
        step = splu(J).solve(-np.concatenate([g, [c]]))
        x, tau = x + step[:-1], tau + step[-1]
    raise NoConvergence(f"no convergence on the continued path near τ = {tau:.6g}")


def trace_past_limit(rung, data, stage: str, q, x_limit, tau_limit: float, points: int = 12,
                     first_height_step: float = 0.01) -> dict:
    """From the last stable state (x_limit, τ_limit) of a stalled `stage` path, `points` states
    beyond it, at equal arc length (the first at an apex height first_height_step higher):
    loads, peaks and stability under load control."""
    scale = np.where(rung.layout.is_position, 1.0 / data.radius, 1.0)  # y = (x/R, τ)
    x, tau = np.array(x_limit, dtype=float), float(tau_limit)
    unit = np.zeros(x.size)
    unit[APEX] = 1.0
    height = x[APEX] * (1 + first_height_step)
    path = [(x, tau)]
    x, tau = _corrector(rung, data, stage, q, x, tau, lambda x, t: (x[APEX] - height, unit, 0.0))
    path.append((x, tau))
    arc = first_arc = np.linalg.norm(np.concatenate([(path[1][0] - path[0][0]) * scale, [path[1][1] - path[0][1]]]))
    end = None
    while len(path) < points + 1 and end is None:
        (x0, t0), (x1, t1) = path[-2], path[-1]
        secant = np.concatenate([(x1 - x0) * scale, [t1 - t0]])
        secant /= np.linalg.norm(secant)
        y_pred = np.concatenate([x1 * scale, [t1]]) + arc * secant

        def along(x, t, secant=secant, y_pred=y_pred):
            return float(secant @ (np.concatenate([x * scale, [t]]) - y_pred)), secant[:-1] * scale, secant[-1]

        try:
            x, tau = _corrector(rung, data, stage, q, y_pred[:-1] / scale, y_pred[-1], along)
        except (NoConvergence, RuntimeError):  # RuntimeError: a singular bordered matrix
            arc /= 2
            if arc < first_arc / 64:
                end = f"the continuation stopped at apex height {x1[APEX]:.6g} m: no convergence with smaller steps"
            continue
        if tau <= 0:
            end = (f"the load returns to zero at apex height about {x[APEX]:.6g} m: the path joins the "
                   "unstable branch of the sheet without this load")
            break
        path.append((x, tau))
        arc = min(2 * arc, 4 * first_arc)
    heights, loads, stable = [], [], []
    for x, tau in path[1:]:
        pressure, field_scale = _load(data, stage, tau)
        heights.append(float(x[APEX]))
        loads.append(pressure if stage == "pressure" else field_scale * max(data.matrix_field, data.fiber_field))
        stable.append(bool(is_stable(rung, data, x, pressure, field_scale, q)))
    return {"peak_deflection_m": heights, "load": loads, "load_unit": "Pa" if stage == "pressure" else "V/m",
            "stable_under_load_control": stable, "end": end or f"{points} points traced"}
