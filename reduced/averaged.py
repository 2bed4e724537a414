"""The orientation-averaged approximation of uniform (y) fibers on the disc, asked for explicitly.

Uniform fibers make the disc non-axisymmetric, and the reduced model refuses
it by default. Asked for (`--orientation-average`, or families= in the
Python API), the membrane and shell rungs replace the one fiber direction by
the mean of the law's energy over FAMILIES directions α_k = kπ/K from
radial, each with its own viscous states (reduced.membrane.family_directions). At azimuth θ, e_y
lies at α = π/2 − θ, uniform in α over the circle: this is the azimuthal mean
of the uniform sheet's energy density, at every radius, on an axisymmetric
shape. What it cannot represent is the sheet's own non-axisymmetry (the
elliptical bulge, a twist-free but θ-dependent shape); its error against the
full field is measured in docs/reduced.md.
"""

from __future__ import annotations

FAMILIES = 6  # 12 changes the steady peaks by < 1e-4 (tests/test_reduced_averaged.py)


def check_averageable(scene) -> None:
    """Raise ValueError unless the scene is uniform fibers on the disc with one zone everywhere."""
    problems = []
    if scene.geometry.shape != "circle":
        problems.append(f"geometry {scene.geometry.shape!r} (needs the disc)")
    if scene.fibers.architecture != "uniform":
        problems.append(f"fibers {scene.fibers.architecture!r} (the average is of uniform fibers)")
    if any(z.region != "all" for z in scene.zones):
        problems.append(f"zones {[z.region for z in scene.zones]} (needs one zone, region 'all')")
    if problems:
        raise ValueError(f"the orientation-averaged approximation does not serve scene {scene.name!r}: "
                         + "; ".join(problems))
