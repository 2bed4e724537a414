"""Newton's method with the exact tangent and a step-length safeguard, for the load path of
contractile.continuation.

This Newton is the full field's own, not the reduced rungs': a step is shortened to a largest nodal
move and halved where it inverts an element, and it may take inexact Krylov corrections and
pseudo-transient continuation (contractile/continuation.py says why the two models keep their own).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contractile.fullfield.linsolve import TangentSolver
from contractile.fullfield.linsolve import solve as linear_solve
from contractile.results import RunFailed


class NewtonFailure(RunFailed):
    """Newton's method did not converge at one load step (a failed run where nothing retries it)."""


def newton(residual_tangent, u0, force_scale, max_move, rtol=1e-9, max_iter=15, max_backtracks=6, diverged=1e4,
           utol=1e-10, floor_rtol=1e-6, correct=None, shift=0.0, symmetric=False, reuse_factorization=False,
           tangent: TangentSolver | None = None, residual_first=False, stall: int | None = None):
    """Solve R(u) = 0 from u0. residual_tangent(u, need_tangent) -> (R, K, extra).

    Full Newton steps, shortened to `max_move` (largest nodal component): from
    a flat sheet the first step is the bending solution, tens of times the real
    deflection. A step is halved only when it inverts an element; a residual
    test (Armijo on |R|) is deliberately not used: a linearised rotation θ
    changes J by θ², and the near-incompressible penalty turns that into a
    residual far above the load that the next iteration removes at once, so
    the Armijo test would stall Newton (docs/fullfield.md).
    Converged when |R|_inf <= rtol * force_scale; diverged when |R| exceeds
    `diverged` times the larger of its start and force_scale (from a flat
    sheet the first step raises |R| by orders of magnitude over a small load step's start
    and is still the right step). Also converged, at the round-off floor, when
    the Newton correction is below utol * max_move while |R| <= floor_rtol *
    force_scale: on fine meshes the floor set by the stiff volumetric forces
    can lie above rtol * force_scale.
    correct(u, du), if given, replaces u + du: the second-order correction of
    the volume constraint (fullfield/isochoric.py). shift = λ0 > 0 makes it
    pseudo-transient continuation (Kelley and Keyes' switched evolution
    relaxation): (K + λ_k diag|K|) du = −R with λ_k = λ0 |R_k|/|R_0|, which turns
    into Newton as |R| falls. It globalises a start whose tangent is indefinite
    (a thin sheet interpolated from a coarser mesh, fullfield/steady.py).
    symmetric: the tangent is symmetric, and the linear solver may use it (fullfield/linsolve.py).
    reuse_factorization: after the first iteration, solve each correction by a Krylov method
    preconditioned with the last factorization, factoring anew only where that does not
    converge (linsolve.TangentSolver), to the forcing term of `forcing`.
    tangent: the TangentSolver to do that with, kept by the caller across solves of one sparsity
    (the stages of a time protocol): PARDISO's analysis is then done once, not per solve.
    residual_first: each new iterate's residual is evaluated alone (residual_tangent(u, False)),
    its tangent only where the iterate has not converged: where the residual costs a fraction of
    the tangent (the 3D solid) and most solves converge in one or two iterations (a time protocol's
    stages), the converged iterate's tangent is never assembled.
    stall: give up (NewtonFailure) once that many iterations have not brought |R| below a tenth of
    its start: a continuation step whose iterates creep at the step cap fails in `stall` iterations,
    not max_iter, and is cut (fullfield/steady.py follow).
    Returns (u, extra, residual history).
    """
    u = u0.copy()
    R, K, extra = residual_tangent(u, True)
    history = [float(np.abs(R).max())]
    if tangent is None and reuse_factorization:
        tangent = TangentSolver(symmetric)
    for _ in range(max_iter):
        if history[-1] <= rtol * force_scale:
            return u, extra, history
        if shift:
            K = K + (shift * history[-1] / history[0]) * sp.diags(np.abs(K.diagonal()), format="csr")
        if tangent is None:
            du = -linear_solve(K, R, symmetric=symmetric)
        elif len(history) == 1:  # a new solve: the last one's factorization only where the tangent keeps it across solves
            du = -tangent.solve(K, R, first_forcing(history, rtol * force_scale) if tangent.across_solves else None)
        else:
            du = -tangent.solve(K, R, forcing(history, rtol * force_scale))
        if not np.all(np.isfinite(du)):
            raise NewtonFailure("the tangent is singular")
        if np.abs(du).max() <= utol * max_move and history[-1] <= floor_rtol * force_scale:
            return u, extra, history
        du *= min(1.0, max_move / np.abs(du).max())
        for _ in range(max_backtracks):
            trial = u + du if correct is None else correct(u, du)
            try:
                R, K, extra = residual_tangent(trial, not residual_first)
                break
            except FloatingPointError:
                du *= 0.5
        else:
            raise NewtonFailure("every shortened step inverts an element")
        u = trial
        history.append(float(np.abs(R).max()))
        if not np.isfinite(history[-1]) or history[-1] > diverged * max(history[0], force_scale):
            raise NewtonFailure(f"diverged (|R| = {history[-1]:.3e})")
        if stall is not None and len(history) > stall and history[-1] > 0.1 * history[0]:
            raise NewtonFailure(f"stalled (|R| = {history[-1]:.3e} after {stall} iterations)")
        if K is None and history[-1] > rtol * force_scale:
            R, K, extra = residual_tangent(u, True)
    if history[-1] <= rtol * force_scale:
        return u, extra, history
    raise NewtonFailure(f"no convergence in {max_iter} iterations (|R| = {history[-1]:.3e})")


def forcing(history: list[float], target: float) -> float:
    """The relative accuracy of an inexact Newton correction (Eisenstat and Walker's second
    choice, γ = 0.9, α = 2: the square of the last contraction, so that the convergence stays
    quadratic), never tighter than what brings the residual to the target in one step, and at
    most 0.1."""
    contraction = history[-1] / history[-2]
    return float(min(0.1, max(0.9 * contraction**2, 0.5 * target / history[-1])))


def first_forcing(history: list[float], target: float) -> float:
    """The relative accuracy of a solve's first correction when it is preconditioned with an
    earlier solve's factorization (TangentSolver.across_solves): 0.1, or what reaches the target."""
    return float(min(0.1, max(1e-6, 0.5 * target / history[0])))

