"""The law against closed-form homogeneous solutions (docs/theory.md §2–§4)."""

import pytest

from contractile import verification


def test_free_equibiaxial_membrane_pulls_in_at_0_6874():
    check = verification.check_pull_in_equibiaxial()
    assert check.expected == pytest.approx(0.6874, abs=1e-4)
    assert check.passed, check


def test_uniaxial_along_fibers_matches_hand_derived_nominal_stress():
    assert verification.check_uniaxial_along_fibers().passed


def test_uniaxial_across_fibers_matches_hand_derived_nominal_stress():
    assert verification.check_uniaxial_across_fibers().passed


@pytest.mark.parametrize("stretch", [0.8, 1.2, 2.0])
def test_uniaxial_checks_hold_off_the_default_stretch(stretch):
    assert verification.check_uniaxial_along_fibers(stretch=stretch, fiber_field=6e6).passed
    assert verification.check_uniaxial_across_fibers(stretch=stretch, fiber_field=6e6).passed


def test_nominal_mode_matrix_term_is_the_maxwell_stress_for_any_deformation():
    assert verification.check_maxwell_nominal(seed=10).passed


def test_true_mode_matrix_term_is_eps_E2_n_n_up_to_a_pressure():
    assert verification.check_true_mode_normal_stress(seed=11).passed


def test_fiber_term_is_T0_a_a_over_J():
    assert verification.check_fiber_active_stress(seed=12).passed


def test_the_checks_can_fail():
    """A wrong expectation must be caught: the uniaxial stress without its active term."""
    check = verification.check_uniaxial_along_fibers()
    wrong = check.expected - verification.Material().fiber_active_stress_Pa(12e6) * 1.5
    assert abs(check.value - wrong) / wrong > 1e-2


def test_pull_in_example_runs_and_agrees_with_the_closed_form():
    """The example is a test too: its law column is the closed form."""
    import math

    from contractile.params import Material
    from contractile.verification import equibiaxial_equilibrium_field

    material = Material(mu_feq_ratio=0.0, mu_fneq_ratio=0.0)
    field = equibiaxial_equilibrium_field(material)
    for lam in (1.1, 1.26, 1.7):
        assert field(lam) / material.field_scale_V_per_m() == pytest.approx(math.sqrt(lam**-2 - lam**-8), rel=1e-10)
