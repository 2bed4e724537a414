"""The pull-in of a homogeneous free sheet from one element's energy, for the rungs' element tests.

In nominal mode the element's energy at an equibiaxial stretch λ is A(λ) + Ẽ² B(λ), so free
equilibrium holds λ at Ẽ² = −A'(λ)/B'(λ), whose maximum over λ is the pull-in.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.optimize import minimize_scalar

from contractile.params import Material

MATERIAL = Material(mu_feq_ratio=0.0, mu_fneq_ratio=0.0)  # the matrix alone: the closed form's sheet
ZHAO_SUO = (4 ** (1 / 6), np.sqrt(0.75 * 4 ** (-1 / 3)))  # (λ, Ẽ sqrt(ε0 ε_mr/μ)) at the pull-in


def free_pull_in(slope, scale: float) -> tuple[float, float]:
    """(λ, Ẽ / scale) at the pull-in, from slope(λ, Ẽ) = dW/dλ of the element; B' by the difference
    at Ẽ = scale (a seed field of the problem's size: the slope is exactly quadratic in Ẽ)."""
    def field_of(lam):
        a_prime = float(slope(lam, 0.0))
        b_prime = (float(slope(lam, scale)) - a_prime) / scale**2
        return np.sqrt(-a_prime / b_prime)

    best = minimize_scalar(lambda lam: -field_of(lam), bounds=(1.01, 2.0), method="bounded", options={"xatol": 1e-10})
    return best.x, field_of(best.x) / scale


def element_pull_in(element_energy) -> tuple[float, float]:
    """(λ, Ẽ / scale) at the pull-in of an element whose energy element_energy(λ, Ẽ, params) is
    that of the free equibiaxial stretch λ in MATERIAL's nominal mode (CasADi symbols in, SX out)."""
    stretch, field = ca.SX.sym("stretch"), ca.SX.sym("field")
    energy = element_energy(stretch, field, MATERIAL.law_vector("nominal"))
    slope = ca.Function("slope", [stretch, field], [ca.gradient(energy, stretch)])
    return free_pull_in(slope, MATERIAL.field_scale_V_per_m())
