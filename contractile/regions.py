"""Named regions of a sheet: where a zone's field acts, where patterned fibers lie.

A region is a predicate on the reference mid-plane point (x, y) [m], centred
on the sheet. `all`, the half-planes `x<0`, `x>0`, `y<0`, `y>0`, and the
named patterns of the rectangle (the paper's Fig. 7 draws its three patterns
without dimensions; these are this project's reading of them, with ξ = x/(L/2)
and η = y/(W/2) in [−1, 1]):

- `center-band`:  |ξ| < 1/3, a band across the width midway between the pinned sides;
- `long-edges`:   |η| > 1/2, two strips along the free long edges;
- `checkerboard`: ξ η > 0, two opposite quadrants.

Points on a dividing line belong to neither side (strict inequalities).
"""

from __future__ import annotations

import numpy as np

HALF_PLANES = ("x<0", "x>0", "y<0", "y>0")
RECTANGLE_PATTERNS = ("center-band", "long-edges", "checkerboard")


def regions_for(shape: str) -> tuple[str, ...]:
    if shape == "circle":
        return ("all",) + HALF_PLANES
    return ("all",) + HALF_PLANES + RECTANGLE_PATTERNS


def region_mask(region: str, x, y, half_length_m: float, half_width_m: float) -> np.ndarray:
    """True where (x, y) lies in `region`; the half sizes scale the patterns."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    xi, eta = x / half_length_m, y / half_width_m
    rules = {
        "all": lambda: np.ones(x.shape, dtype=bool),
        "x<0": lambda: x < 0,
        "x>0": lambda: x > 0,
        "y<0": lambda: y < 0,
        "y>0": lambda: y > 0,
        "center-band": lambda: np.abs(xi) < 1 / 3,
        "long-edges": lambda: np.abs(eta) > 1 / 2,
        "checkerboard": lambda: xi * eta > 0,
    }
    if region not in rules:
        raise ValueError(f"unknown region {region!r}; known: {tuple(rules)}")
    return rules[region]()


def sample_points(shape: str, half_length_m: float, half_width_m: float, n: int = 241) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centred sample points covering the sheet (for overlap/emptiness checks)."""
    s = (np.arange(n) + 0.5) / n * 2 - 1  # never exactly 0, never on the boundary
    X, Y = np.meshgrid(s * half_length_m, s * half_width_m)
    X, Y = X.ravel(), Y.ravel()
    if shape == "circle":
        keep = X**2 + Y**2 < half_length_m**2
        X, Y = X[keep], Y[keep]
    return X, Y
