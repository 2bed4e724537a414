"""Steady states of the rungs: Newton on ∇Π = 0 along a load path (contractile.continuation).

A flat membrane has no stiffness against deflection (no bending, no
prestress), so the path starts from Hencky's membrane paraboloid at a small
pressure, then follows the pressure to the scene's value in steps that grow
when Newton converges fast and are halved when it fails; the fields follow
at full pressure (√τ E, so field stresses grow linearly in τ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import splu

from contractile.continuation import Converged, continuation
from contractile.reduced.averaged import check_averageable
from contractile.reduced.ladder import DEFAULT_RUNG, rung_for
from contractile.reduced.membrane import MembraneScene
from contractile.reduced.rung import Layout, Rung
from contractile.results import RunFailed

START_FRACTION = 0.01  # the load path starts from the rung's closed-form guess at 1 % of the pressure (see follow)


class NoConvergence(RunFailed):
    """Newton or a load path failed; `last` = (x, τ) of the last stable state on a path
    (a failed run where nothing turns it into a limit point or retries it)."""

    last = None


@dataclass
class MembraneState:
    layout: Layout
    data: MembraneScene
    x: np.ndarray
    newton_iterations: int

    def profile(self) -> dict:
        """Reference radius ρ, current r, z, twist ψ [rad] along the radius (the rung's layout says how)."""
        return self.layout.profile(self.x, self.data.radius)


def _arguments(data: MembraneScene, x, pressure, field_scale, q):
    return (x, data.radius, data.thickness, pressure, data.a0, field_scale * data.matrix_field,
            field_scale * data.fiber_field, q, data.params)


def factorize(K):
    """Sparse LU of a (banded) Jacobian without pivoting: for the symmetric Hessian
    the diagonal of U holds the LDLᵀ pivots, all > 0 exactly when it is positive
    definite (a stable equilibrium). Single-threaded, no fill outside the band."""
    return splu(K.tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def newton_loop(residual, jacobian, x0, tol: float, xtol: float, acceptable=None, max_iter: int = 50):
    """Newton on residual(x) = 0 with sparse LU steps (the rungs' own: contractile/continuation.py
    says why the two models keep theirs). Converged when |residual| <= tol,
    or when the step is below xtol (the round-off floor, which on fine meshes lies
    above tol). acceptable(x) may veto a trial point: the step is then halved."""
    x = np.array(x0, dtype=float)
    for it in range(max_iter):
        g = residual(x)
        if not np.all(np.isfinite(g)):
            raise NoConvergence("the residual is not finite")
        if np.abs(g).max() <= tol:
            return x, it
        J = jacobian(x)
        if abs(J - J.T).max() == 0:
            dx = factorize(J).solve(-g)
        else:
            dx = splu(J.tocsc()).solve(-g)
        if np.abs(dx).max() <= xtol:
            return x + dx, it + 1
        step = 1.0
        while acceptable is not None and step > 1e-3 and not acceptable(x + step * dx):
            step /= 2
        x = x + step * dx
    raise NoConvergence(f"no convergence in {max_iter} Newton iterations")


def newton(rung: Rung, data: MembraneScene, x0, pressure, field_scale, q, tol=1e-10, xtol=1e-12):
    """Solve ∇Π = 0 from x0: |∇Π| <= tol p R H, or a step below xtol R."""
    f = rung.functions

    def args(x):
        return _arguments(data, x, pressure, field_scale, q)

    return newton_loop(lambda x: np.array(f["residual"](*args(x))).ravel(), lambda x: f["jacobian"](*args(x)).sparse(),
                       x0, tol * max(abs(pressure), 1e-3) * data.radius * data.thickness, xtol * data.radius,
                       acceptable=lambda x: bool(np.isfinite(float(f["energy"](*args(x))))))


def is_stable(rung: Rung, data: MembraneScene, x, pressure, field_scale, q) -> bool:
    """∇²Π positive definite: a (locally) stable equilibrium, not a saddle."""
    try:
        lu = factorize(rung.functions["jacobian"](*_arguments(data, x, pressure, field_scale, q)).sparse())
    except RuntimeError:  # exactly singular
        return False
    return bool(np.all(lu.U.diagonal() > 0))


def follow(rung, data, x0, stage: str, q, first=START_FRACTION, smallest=1e-5):
    """Continuation in τ ∈ (0, 1] of `pressure` (τ p, from the rung's small-pressure
    guess) or `field` (√τ E), by contractile.continuation with this module's Newton.

    Starts at 1 % of the pressure, where the membrane's guess (Hencky's
    paraboloid) is close; from a larger start Newton can wander through
    indefinite Hessians to a saddle (docs/reduced.md). A converged state
    that is not a stable minimum is rejected like a failed step."""
    def loads(tau):
        return (tau * data.pressure, 0.0) if stage == "pressure" else (data.pressure, np.sqrt(tau))

    def predict(target, tau, x, previous):
        return rung.layout.initial_guess(data, loads(target)[0]) if (stage == "pressure" and tau == 0.0) else x

    def solve_at(tau, guess):
        p, scale = loads(tau)
        x, its = newton(rung, data, guess, p, scale, q)
        if not is_stable(rung, data, x, p, scale, q):
            raise NoConvergence("converged to an unstable equilibrium")
        return Converged(x, iterations=its)

    x, _, stats, tau = continuation(solve_at, x0, predict, (NoConvergence, RuntimeError), first_step=first,
                                    min_step=smallest, growth=2.0)
    if tau < 1.0:
        stop = NoConvergence(f"the {stage} stage stopped at {tau:.4f} of its load")
        stop.last = (x, tau) if x is not None else None
        raise stop
    return x, sum(stats.iterations)


def solve_steady(scene, nodes: int = 80, grading: float = 1.0, rung: str = DEFAULT_RUNG, families: int = 1) -> MembraneState:
    """The relaxed steady state of an axisymmetric scene on a rung (reduced.ladder); families > 1:
    uniform fibers orientation-averaged on the membrane rung (reduced/averaged.py)."""
    if families > 1:
        check_averageable(scene)
    data = MembraneScene.from_scene(scene, relaxed=True)
    rung = rung_for(rung, nodes, data.twist, grading, families)
    layout = rung.layout
    q = np.zeros(layout.viscous_states)
    x, its = follow(rung, data, None, "pressure", q)
    if scene.is_active:
        x, its_f = follow(rung, data, x, "field", q)
        its += its_f
    return MembraneState(layout, data, x, its)
