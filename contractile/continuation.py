"""Adaptive continuation in a load parameter τ ∈ [0, 1], for every model's steady solve.

Each step asks the model's own solver for the equilibrium at the next τ from a
predicted guess. A step that fails is halved and retried; one that converged in
few iterations lets the next one grow. A step below `min_step` ends the path at
the last converged state, so a limit point is never an endless loop: the caller
says what that means for its model (a limit point, a failed run).

The Newton iterations themselves stay with each model, because what globalises
them differs: the full field shortens a step to a largest nodal move and halves
it where it inverts an element, with inexact Krylov corrections and
pseudo-transient continuation (fullfield/solver.py); the 1D rungs veto a trial
point of infinite energy and accept only stable equilibria, checked by the LDLᵀ
of the Hessian (reduced/steady.py); the sheet rung's tangent is not symmetric
(its follower pressure has no potential at a free edge), so it solves with LU and
checks the symmetric part's pivots (reduced/sheet_steady.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Converged:
    """One converged load step: the state, what the solver returns beside it, its Newton iterations,
    and their residual norms where the solver keeps them."""

    u: object
    extra: object = None
    iterations: int = 0
    residuals: list[float] | None = None


@dataclass
class PathStats:
    iterations: list[int] = field(default_factory=list)  # per converged step
    residuals: list[list[float]] = field(default_factory=list)  # per converged step, where kept
    cuts: int = 0


def continuation(solve_at, u0, predict, failures: tuple, first_step: float, min_step: float, max_step: float = 0.5,
                 growth: float = 1.5, fast: int = 5, on_step=None):
    """Follow τ from 0 to 1 from the state u0 at τ = 0.

    solve_at(τ, guess) -> Converged, or raises one of `failures`; predict(target, τ, u, previous) -> the
    guess at `target` from the state u at τ, previous = (u, τ) one converged step earlier (None before
    the second). A step converged in at most `fast` iterations lets the next grow by `growth`, up to
    max_step. on_step(τ, Converged) after each converged step. Returns (u, extra, stats, τ reached)."""
    stats = PathStats()
    tau, step, previous = 0.0, first_step, None
    u, extra = u0, None
    while tau < 1.0:
        target = min(1.0, tau + step)
        try:
            done = solve_at(target, predict(target, tau, u, previous))
        except failures:
            stats.cuts += 1
            step /= 2
            if step < min_step:
                return u, extra, stats, tau
            continue
        previous = (u, tau)
        u, extra, tau = done.u, done.extra, target
        stats.iterations.append(done.iterations)
        if done.residuals is not None:
            stats.residuals.append(done.residuals)
        if on_step is not None:
            on_step(tau, done)
        if done.iterations <= fast:
            step = min(max_step, step * growth)
    return u, extra, stats, tau


def secant(first_guess=None):
    """The predictor of contractile.continuation: the secant through the last two converged states;
    first_guess(τ), if given, predicts the first step, and its growth from τ to the target the second
    (no secant from the start state: a membrane's deflection grows like p^(1/3), and the straight
    line from the flat sheet overshoots, docs/fullfield.md)."""
    def predict(target, tau, u, previous):
        if previous is not None and not (first_guess is not None and previous[1] == 0.0):
            u_prev, tau_prev = previous
            return u + (u - u_prev) * (target - tau) / (tau - tau_prev)
        if first_guess is not None and tau > 0:  # the guess family's growth, applied to the converged state
            return u * (np.abs(first_guess(target)).max() / np.abs(first_guess(tau)).max())
        return u if first_guess is None else first_guess(target)
    return predict
