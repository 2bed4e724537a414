"""The implicit viscous update of docs/theory.md §3 and its explicit baseline."""

import math

import numpy as np
import pytest

from contractile import verification
from contractile.viscous import explicit_euler_log_viscous_stretch, update_log_viscous_stretch


@pytest.mark.validation
def test_branch_relaxes_with_time_constant_eta_bar_at_small_strain():
    """At small strain the viscous branch relaxes with time constant η̄.

    Source: the linearised viscous branch's closed form, q(t) = q_eq (1 − e^(−t/η̄)) at small strain
    """
    check = verification.check_relaxation_time()
    assert check.passed, check


@pytest.mark.parametrize("h", [0.0, 1e-3, 0.5, 8.0, 100.0, 1e4])
def test_update_solves_backward_euler_and_stays_between_start_and_relaxed(h):
    rng = np.random.default_rng(int(h * 10) + 1)
    I4 = np.exp(rng.uniform(-1.5, 1.5, 20000))
    q_n = rng.uniform(-0.7, 0.7, 20000)
    q = update_log_viscous_stretch(I4, q_n, h)
    x = I4 * np.exp(-2 * q)
    residual = q - q_n - h / 2 * (x - 1) * x
    assert np.abs(residual).max() < 1e-12 * (1 + h)
    assert np.all((q - q_n) * (q - np.log(I4) / 2) <= 1e-14)


def test_implicit_update_is_stable_where_explicit_euler_blows_up():
    result = verification.check_implicit_stable_large_steps(h=100.0)
    assert result["implicit"].passed
    assert result["explicit_diverges"]


@pytest.mark.consistency
def test_explicit_euler_is_fine_for_small_steps():
    """The baseline is a correct method where it does not overshoot (h < 1)."""
    I4, q_imp, q_exp = 1.1**2, 0.0, 0.0
    for _ in range(400):
        q_imp = update_log_viscous_stretch(np.array([I4]), q_imp, 0.01)[0]
        q_exp = explicit_euler_log_viscous_stretch(I4, q_exp, 0.01)
    assert q_exp == pytest.approx(q_imp, rel=1e-2)
    assert q_imp == pytest.approx(math.log(1.1), rel=1e-1)


def test_bad_update_inputs_are_named():
    with pytest.raises(ValueError, match="I4"):
        update_log_viscous_stretch(np.array([np.nan]), 0.0, 1.0)
    with pytest.raises(ValueError, match="dt/eta_bar"):
        update_log_viscous_stretch(np.array([1.0]), 0.0, -1.0)


def test_points_without_fibers_keep_their_viscous_variable():
    q = update_log_viscous_stretch(np.array([0.0, 1.21, 0.0]), np.array([0.1, 0.0, -0.2]), 5.0)
    assert q[0] == 0.1 and q[2] == -0.2
    assert 0.0 < q[1] < math.log(1.1)


def test_the_relaxed_state_is_half_log_I4_the_same_in_numpy_and_casadi():
    """λv² = I4: q = ½ ln I4, 0 where there is no fiber; a fixed point of the update."""
    import casadi as ca

    from contractile.viscous import relaxed_log_viscous_stretch

    I4 = np.array([0.0, 0.81, 1.21, 4.0])
    q = relaxed_log_viscous_stretch(I4)
    assert q[0] == 0.0 and np.array_equal(q[1:], 0.5 * np.log(I4[1:]))
    x = ca.SX.sym("I4", len(I4))
    assert np.array_equal(np.array(ca.Function("q", [x], [relaxed_log_viscous_stretch(x)])(I4)).ravel(), q)
    assert np.array_equal(update_log_viscous_stretch(I4, q, 10.0), q)
