"""Coarse-mesh full-field runs that fail if the physics is wrong (issue 3)."""

import pytest

from contractile.quantities import hencky_centre_deflection
from contractile.scene import load_scene
from contractile.fullfield.steady import solve_steady


@pytest.fixture(scope="module")
def peaks():
    names = ("circle-passive", "circle-fiber12", "circle-matrix10", "circle-isotropic-passive")
    return {name: solve_steady(load_scene(name), "coarse").peak_deflection_m for name in names}


def test_matrix_activation_raises_and_fiber_activation_lowers_the_peak(peaks):
    assert peaks["circle-matrix10"] > 1.2 * peaks["circle-passive"]
    assert peaks["circle-fiber12"] < 0.9 * peaks["circle-passive"]


def test_fibers_stiffen_the_passive_sheet(peaks):
    assert peaks["circle-isotropic-passive"] > peaks["circle-passive"]


def test_passive_peak_is_of_the_membrane_order(peaks):
    """Hencky's membrane estimate w0 = 0.595 R (pR/(E H))^(1/3), E = 3μ (ν = 1/2), sets
    the scale; a solid sheet is a little stiffer and the fibers stiffen it further."""
    scene = load_scene("circle-isotropic-passive")
    R, H, p = scene.geometry.radius_m, scene.geometry.thickness_m, scene.load.pressure_Pa
    hencky = hencky_centre_deflection(p, R, H, scene.material.mu_Pa)
    assert 0.6 * hencky < peaks["circle-isotropic-passive"] < 1.1 * hencky
