"""Where the explicit exchange of the circuit is stable: the linearised co-simulation map.

Linearised about a state, the chamber (capacity V = V0 + ΣVk, isothermal gas
stiffness p_abs / V) and a quasi-static membrane of compliance C = dV/dp (its
instant response, the viscous states held) couple through one number,

    a = p_abs C / V          (the membrane's compliance against the gas's),

and the supply relaxes toward the source within a step by e = exp(−h K / V),
K = s G p_abs the linearised flow conductance (s the valve's opening). With
the inputs held over each step (zero-order hold), one step maps the
deviations by a matrix whose characteristic polynomial is

    Jacobi        μ² (μ − e) + a e (μ − 1) = 0
    Gauss–Seidel  μ² − e (1 − a) μ − a e = 0      (either order)

(docs/system.md derives both). The exchange is stable when every root has
|μ| < 1, or |μ| ≤ 1 for the chamber's own mass mode μ = 1 with the valve shut
(e = 1). For a < 1 it is stable at every step; for a > 1 only where the supply
relaxes within the step (e small: a long step, an open valve), and never with
the valve shut: the coupling is an algebraic loop solved by a fixed-point
iteration that diverges, whatever the step.
"""

from __future__ import annotations

import math

import numpy as np

SCHEMES = ("jacobi", "gauss-seidel")


def spectral_radius(a: float, e: float, scheme: str = "jacobi") -> float:
    """The largest |μ| of the step map, the chamber's neutral mass mode (μ = 1 at e = 1) left out."""
    if scheme == "jacobi":
        roots = np.roots([1.0, -e, a * e, -a * e])
    elif scheme == "gauss-seidel":
        roots = np.roots([1.0, -e * (1.0 - a), -a * e])
    else:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    moving = [abs(r) for r in roots if not (e == 1.0 and abs(r - 1.0) < 1e-9)]
    return max(moving) if moving else 0.0


def coupling_ratio(p_abs: float, compliance: float, volume: float) -> float:
    return p_abs * compliance / volume


def relaxation(h: float, conductance: float, opening: float, p_abs: float, volume: float) -> float:
    return math.exp(-h * opening * conductance * p_abs / volume)


def smallest_stable_step(a: float, conductance: float, opening: float, p_abs: float, volume: float,
                         scheme: str = "jacobi") -> float:
    """The shortest communication step at which the exchange is stable [s]: 0 when every step is
    (a < 1), inf when none is (the valve shut, or a coupling no relaxation can tame)."""
    if spectral_radius(a, 1.0, scheme) < 1.0:
        return 0.0
    if opening * conductance <= 0.0:
        return math.inf
    lo, hi = 0.0, 1.0  # in e: stable at e = 0 (no feedback survives the step), find the largest stable e
    if spectral_radius(a, 0.0, scheme) >= 1.0:
        return math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spectral_radius(a, mid, scheme) < 1.0 else (lo, mid)
    rate = opening * conductance * p_abs / volume
    return -math.log(lo) / rate if lo > 0 else math.inf
