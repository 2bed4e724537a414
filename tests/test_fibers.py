"""Fiber directions of the architectures and regions of the sheets."""

import numpy as np
import pytest

from contractile.fibers import fiber_directions, scene_fiber_directions
from contractile.regions import region_mask
from contractile.scene import load_scene


def test_polar_architectures_at_a_point_on_the_x_axis():
    x, y = np.array([0.005]), np.array([0.0])
    assert np.allclose(fiber_directions("radial", 0.0, x, y), [[1, 0, 0]])
    assert np.allclose(fiber_directions("circumferential", 0.0, x, y), [[0, 1, 0]])
    s = np.radians(30.0)
    assert np.allclose(fiber_directions("spiral", 30.0, x, y), [[np.cos(s), np.sin(s), 0]])


def test_spiral_is_rotation_invariant():
    theta = np.linspace(0, 2 * np.pi, 13)
    x, y = 0.004 * np.cos(theta), 0.004 * np.sin(theta)
    a0 = fiber_directions("spiral", 45.0, x, y)
    e_r = np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    assert np.allclose(np.sum(a0 * e_r, axis=1), np.cos(np.radians(45.0)))
    assert np.allclose(np.linalg.norm(a0, axis=1), 1.0)


def test_uniform_angle_is_measured_from_y():
    assert np.allclose(fiber_directions("uniform", 0.0, [0.0], [0.0]), [[0, 1, 0]])
    assert np.allclose(fiber_directions("uniform", 90.0, [0.0], [0.0]), [[1, 0, 0]])


def test_patterned_fibers_lie_only_in_their_pattern():
    scene = load_scene("rect-a")
    x = np.array([0.0, 0.015])  # centre band |x| < L/6 = 6.67 mm
    a0 = scene_fiber_directions(scene, x, np.zeros(2))
    assert np.allclose(a0, [[0, 1, 0], [0, 0, 0]])
    assert np.allclose(scene_fiber_directions(load_scene("circle-isotropic-passive"), x, 0 * x), 0.0)


@pytest.mark.parametrize("region, inside, outside", [
    ("x<0", (-1e-3, 0), (1e-3, 0)),
    ("long-edges", (0, 0.012), (0, 0.0)),
    ("checkerboard", (0.01, 0.01), (0.01, -0.01)),
])
def test_regions(region, inside, outside):
    mask = region_mask(region, [inside[0], outside[0]], [inside[1], outside[1]], 0.02, 0.015)
    assert mask.tolist() == [True, False]
