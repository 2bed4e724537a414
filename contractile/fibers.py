"""Reference fiber directions a0 of the architectures of docs/theory.md §6.

Angles are in degrees. `uniform`: a0 = sin α e_x + cos α e_y (α from the y
axis, α = 0 is the paper's e_y); `radial`, `circumferential` and `spiral`:
a0 = cos α e_r + sin α e_θ with α from the radial direction (radial α = 0,
circumferential α = 90°). At the centre of a disc e_r is undefined; there a0
is taken along e_x rotated by α (a set of measure zero: no quadrature point
lies exactly there). `isotropic` has no fibers: a0 = 0; `patterned` sheets
have uniform fibers inside `fibers.pattern` and a0 = 0 outside it.
"""

from __future__ import annotations

import numpy as np

from contractile.regions import region_mask

ARCHITECTURES = ("uniform", "radial", "circumferential", "spiral", "isotropic", "patterned")
AXISYMMETRIC_ARCHITECTURES = ("radial", "circumferential", "spiral", "isotropic")


def polar_angle_deg(architecture: str, angle_deg: float) -> float:
    """The angle from radial of an axisymmetric architecture."""
    return {"radial": 0.0, "circumferential": 90.0, "spiral": angle_deg, "isotropic": 0.0}[architecture]


def fiber_directions(architecture: str, angle_deg: float, x, y) -> np.ndarray:
    """a0 at reference points (x, y) [m], shape (n, 3); `patterned` uses the uniform rule."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    a0 = np.zeros(x.shape + (3,))
    if architecture in ("uniform", "patterned"):
        alpha = np.radians(angle_deg)
        a0[..., 0] = np.sin(alpha)
        a0[..., 1] = np.cos(alpha)
    elif architecture in ("radial", "circumferential", "spiral"):
        alpha = np.radians(polar_angle_deg(architecture, angle_deg))
        theta = np.arctan2(y, x)
        phi = theta + alpha  # cos α e_r + sin α e_θ = e(θ + α)
        a0[..., 0] = np.cos(phi)
        a0[..., 1] = np.sin(phi)
    elif architecture != "isotropic":
        raise ValueError(f"fibers.architecture must be one of {ARCHITECTURES}, got {architecture!r}")
    return a0


def scene_fiber_directions(scene, x, y) -> np.ndarray:
    """a0 of a Scene at reference points (x, y) [m], the pattern applied."""
    fibers, geometry = scene.fibers, scene.geometry
    a0 = fiber_directions(fibers.architecture, fibers.angle_deg, x, y)
    if fibers.architecture == "patterned":
        outside = ~region_mask(fibers.pattern, x, y, geometry.half_length_m, geometry.half_width_m)
        a0[outside] = 0.0
    return a0
