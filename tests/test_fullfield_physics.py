"""Coarse-mesh full-field runs that fail if the physics is wrong."""

import pytest
from classical_membrane import classical_membrane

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


@pytest.mark.regression
def test_the_classical_membrane_gives_its_earlier_balloon_height_at_the_bias_pressure():
    """The shooting of tests/classical_membrane.py, with no field, gives the height it gave before,
    2.5760566 mm at 100 Pa (docs/reduced.md), 6.8 % above Hencky's small-strain 2.413 mm: a pin of
    our own shooting, which the validation tests of the membrane rung use as their source."""
    assert classical_membrane()["h_m"] == pytest.approx(2.5760566e-3, rel=1e-7)


@pytest.mark.validation
def test_passive_peak_lies_just_below_the_classical_membrane(peaks):
    """The classical membrane of the same law (above) has no bending stiffness: a solid sheet
    is stiffer, never softer. How much stiffer is the bending correction, which no closed form
    gives for the inflated neo-Hookean sheet; its scale is the clamped edge's boundary layer,
    sqrt(D/N) ≈ 0.09 R here (D = μH³/3, N = σH ≈ 0.5 N/m), and the two models that carry
    bending put it at −1.4 % (axisymmetric solid, axi-fine, reference/fullfield) and −1.8 %
    (shell rung, docs/validation.md). So 2.5 % bounds the axisymmetric solid at axi-coarse
    (measured −1.20 %). The coarse 3D mesh (128 elements) is stiffer still, by its own
    discretisation error: −5.3 % against the converged axisymmetric solid (the 3D mesh study
    of tests/test_reference_data.py shows the 3D peak rising with refinement); its bound,
    8 %, cannot be tighter than that error, which only our own mesh study measures.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law
    """
    membrane = classical_membrane()["h_m"]
    axi = solve_steady(load_scene("circle-isotropic-passive"), "axi-coarse").peak_deflection_m
    assert 0.975 * membrane < axi < membrane
    assert 0.92 * membrane < peaks["circle-isotropic-passive"] < axi  # measured −6.6 %; the coarser 3D mesh is the stiffer
