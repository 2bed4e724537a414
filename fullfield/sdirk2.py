"""Alexander's two-stage SDIRK for the viscous flow q' = r(F̄, q)/η̄ held in equilibrium:
second order, L-stable, stiffly accurate (Alexander 1977).

With γ = 1 − 1/√2 and h = Δt/η̄, a step from q_n is two implicit stages, both of step γh:

    Q1      = q_n + γh r(Q1)                             (at t_n + γΔt)
    q_{n+1} = q_n + (1 − γ)h r(Q1) + γh r(q_{n+1})       (at t_n + Δt)

Each stage has the form of one backward-Euler update, q = q_base + γh r(F̄, q): the point
update (contractile/viscous.py) and the consistent tangent of the element kernels serve
unchanged with q_base in place of q_n. The first stage is a backward-Euler update (its root
lies between q_n and the relaxed state); the second's base, q_n + ((1 − γ)/γ)(Q1 − q_n), needs
no evaluation of r (the first stage gives γh r(Q1) = Q1 − q_n) and stays within 1.42 times
the distance to the relaxed state for any step. TR-BDF2 does not serve here: its trapezoid
base q_n + (γh/2) r(q_n) grows without bound with the step, and the flow back from an
overshoot is bounded (|r| ≤ 1/8 for x < 1), so a long step cannot undo it (docs/fullfield.md).
"""

from __future__ import annotations

import math

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


def second_base(q_n, q_stage):
    """q_base of the second stage: q_n + ((1 − γ)/γ)(Q1 − q_n)."""
    return q_n + (1.0 - GAMMA) / GAMMA * (q_stage - q_n)


def step(q_n, h, solve):
    """One step of h = Δt/η̄. solve(q_base, h_stage, fraction) -> (state, q) solves the
    equilibrium of the stage that ends at t_n + fraction·Δt (fraction γ, then 1), with the
    update q = q_base + h_stage r(F̄, q) inside it. Returns (the end state, q_{n+1})."""
    return step_estimated(q_n, h, solve)[:2]


def step_estimated(q_n, h, solve):
    """step(), with the local error estimate of its embedded first-order solution
    q̂ = q_n + h r(Q1): q_{n+1} − q̂ = γh (r(q_{n+1}) − r(Q1)), which needs no evaluation of r
    (γh r(Q1) = Q1 − q_n, γh r(q_{n+1}) = q_{n+1} − base). Returns (end state, q_{n+1}, the
    estimate's largest component)."""
    _, q_stage = solve(q_n, GAMMA * h, GAMMA)
    base = second_base(q_n, q_stage)
    state, q_new = solve(base, GAMMA * h, 1.0)
    return state, q_new, float(abs((q_new - base) - (q_stage - q_n)).max(initial=0.0))
