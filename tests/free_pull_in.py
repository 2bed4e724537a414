"""The pull-in of a homogeneous free sheet from one element's energy, for the rungs' element tests.

In nominal mode the element's energy at an equibiaxial stretch λ is A(λ) + Ẽ² B(λ), so free
equilibrium holds λ at Ẽ² = −A'(λ)/B'(λ), whose maximum over λ is the pull-in.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar


def free_pull_in(slope, scale: float) -> tuple[float, float]:
    """(λ, Ẽ / scale) at the pull-in, from slope(λ, Ẽ) = dW/dλ of the element; B' by the difference
    at Ẽ = scale (a seed field of the problem's size: the slope is exactly quadratic in Ẽ)."""
    def field_of(lam):
        a_prime = float(slope(lam, 0.0))
        b_prime = (float(slope(lam, scale)) - a_prime) / scale**2
        return np.sqrt(-a_prime / b_prime)

    best = minimize_scalar(lambda lam: -field_of(lam), bounds=(1.01, 2.0), method="bounded", options={"xatol": 1e-10})
    return best.x, field_of(best.x) / scale
