"""Steady states of the sheet rung: Newton along a load path, limit points as the 1D rungs find them.

The flat sheet has bending stiffness, so the path starts from it: the
pressure grows as τ p from τ = 0 (the first step small, where the plate is
nearly linear), steps doubling when Newton converges in a few iterations and
halving when it fails or lands on an unstable state; then the fields grow as
√τ E at full pressure (field stresses linear in τ), as reduced/steady.py does.
A state counts only if the symmetric part of the tangent is positive definite
(its LDLᵀ pivots, by SuperLU with a symmetric ordering and no pivoting).
A path that stalls is a limit point: snap-through on the pressure, pull-in on
a nominal-mode field (reduced/run.py reports them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import splu

from contractile.continuation import Converged, continuation, secant
from contractile.reduced.sheet import SheetProblem, SheetRung
from contractile.reduced.steady import NoConvergence

FIRST_STEP = 1e-3  # of the load: the plate regime (w ≪ H at 1e-3 of the catalog's pressures)
FIRST_FIELD_STEP = 0.125  # of the field stage (τ; the field √τ E) from the inflated sheet
SMALLEST_STEP = 1e-5


def is_stable(K) -> bool:
    """Every LDLᵀ pivot of (K + Kᵀ)/2 positive: SuperLU's U diagonal with a symmetric ordering
    and diagonal pivots only (Sylvester: the permuted matrix has the same inertia)."""
    S = ((K + K.T) / 2).tocsc()
    try:
        lu = splu(S, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:  # exactly singular
        return False
    return bool(np.all(lu.U.diagonal() > 0))


def newton(rung: SheetRung, x0, pressure_scale, field_scale, q=None, max_iter: int = 30):
    """∇Π = 0 from x0: |r| <= 1e-10 p L H, or a step below 1e-12 L (L the half-length)."""
    P = rung.problem
    scale = P.mesh.half_length
    tol = 1e-10 * max(abs(P.pressure), 1e-3) * scale * P.thickness
    x = np.array(x0, dtype=float)
    for it in range(max_iter):
        r, K = rung.residual_and_jacobian(x, pressure_scale, field_scale, q)
        if not np.all(np.isfinite(r)):
            raise NoConvergence("the residual is not finite")
        if np.abs(r).max() <= tol:
            return x, it, K
        try:
            dx = splu(K).solve(-r)
        except RuntimeError:
            raise NoConvergence("singular tangent") from None
        x = x + dx
        if np.abs(dx).max() <= 1e-12 * scale:
            return x, it + 1, rung.residual_and_jacobian(x, pressure_scale, field_scale, q)[1]
        if np.abs(dx).max() > 10 * scale:
            raise NoConvergence("Newton diverged")
    raise NoConvergence(f"no convergence in {max_iter} Newton iterations")


def follow(rung: SheetRung, x0, stage: str, q=None, first: float | None = None, smallest: float = SMALLEST_STEP):
    """Continuation in τ ∈ (0, 1] of `pressure` (τ p) or `field` (√τ E, at full pressure), by
    contractile.continuation with a secant predictor; a converged state that is not stable is
    rejected like a failed step. Raises NoConvergence with `last` = (x, τ) when the step falls
    below `smallest`."""
    first = (FIRST_STEP if stage == "pressure" else FIRST_FIELD_STEP) if first is None else first

    def solve_at(tau, guess):
        x, its, K = newton(rung, guess, *((tau, 0.0) if stage == "pressure" else (1.0, np.sqrt(tau))), q)
        if not is_stable(K):
            raise NoConvergence("converged to an unstable equilibrium")
        return Converged(x, iterations=its)

    x0 = np.zeros(rung.problem.size) if x0 is None else x0
    x, _, stats, tau = continuation(solve_at, x0, secant(), (NoConvergence,), first_step=first, min_step=smallest,
                                    growth=2.0)
    if tau < 1.0:
        stop = NoConvergence(f"the {stage} stage stopped at {tau:.4f} of its load")
        stop.last = (x, tau)
        raise stop
    return x, sum(stats.iterations)


@dataclass
class SheetState:
    rung: SheetRung
    x: np.ndarray
    newton_iterations: int

    @property
    def problem(self) -> SheetProblem:
        return self.rung.problem


def solve_steady(scene, resolution: int, symmetry: bool = True) -> SheetState:
    """The relaxed steady state of a scene on the sheet rung (reduced/sheet.py)."""
    rung = SheetRung(SheetProblem.from_scene(scene, resolution, relaxed=True, symmetry=symmetry))
    x, its = follow(rung, None, "pressure")
    if scene.is_active:
        x, more = follow(rung, x, "field")
        its += more
    return SheetState(rung, x, its)
