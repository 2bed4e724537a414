"""Quantities of interest against closed forms."""

import math

import numpy as np
import pytest

from contractile import quantities


@pytest.mark.validation
def test_step_response_of_a_first_order_lag_with_an_instant_part():
    """A first-order lag with an instant part: t63 and t90 and the instant fraction are the closed form's.

    Source: the closed-form step response a + (1 − a)(1 − e^(−t/τ)) of a first-order lag
    """
    tau, t_on, instant = 0.25, 0.5, 0.3
    t = t_on + np.linspace(0, 3, 30001)
    w = 1.0 + 2.0 * (instant + (1 - instant) * (1 - np.exp(-(t - t_on) / tau)))
    out = quantities.step_response(t, w, t_on, w_before=1.0, w_final=3.0)
    assert out["instant_fraction"] == pytest.approx(instant)
    assert out["t63_s"] == pytest.approx(-tau * math.log((1 - 0.63) / (1 - instant)), rel=1e-6)
    assert out["t90_s"] == pytest.approx(-tau * math.log(0.1 / (1 - instant)), rel=1e-6)


def test_step_response_handles_falling_responses_and_unreached_levels():
    t = np.array([0.5, 1.0, 1.5])
    out = quantities.step_response(t, [2.0, 1.5, 1.3], 0.5, w_before=2.0, w_final=1.0)
    assert out["t63_s"] == pytest.approx(1.0 - 0.5 + (0.63 - 0.5) / 0.2 * 0.5)
    assert out["t90_s"] is None
    with pytest.raises(ValueError, match="changes nothing"):
        quantities.step_response(t, [1, 1, 1], 0.5, 1.0, 1.0)


@pytest.mark.validation
def test_volume_of_a_spherical_cap():
    """The volume under a spherical cap is the closed form.

    Source: the spherical cap's volume π h²(3a − h)/3
    """
    R, h = 0.01, 0.003
    a = (R**2 + h**2) / (2 * h)  # sphere radius
    theta = np.linspace(0, math.asin(R / a), 4001)
    r, z = a * np.sin(theta), a * np.cos(theta) - (a - h)
    assert quantities.axisymmetric_volume(r, z) == pytest.approx(math.pi * h * (3 * R**2 + h**2) / 6, rel=1e-6)


@pytest.mark.validation
def test_slope_and_curvature_of_a_circular_arc():
    """The slope and curvature of a circular arc are the closed form's.

    Source: a circular arc's constant curvature 1/a and its slope
    """
    a = 0.05
    x = np.linspace(-0.01, 0.01, 2001)
    w = np.sqrt(a**2 - x**2) - a
    slope, curvature = quantities.slope_and_curvature(x, w)
    assert np.allclose(slope, -x / np.sqrt(a**2 - x**2), atol=1e-7)
    assert np.allclose(curvature[5:-5], -1 / a, rtol=1e-5)


def test_twist_is_read_at_a_tenth_of_the_radius():
    rho = np.linspace(0, 0.01, 11)
    assert quantities.twist_at(rho, 2 * rho / 0.01, 0.01) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="not ρ"):
        quantities.twist_at(rho[3:], rho[3:], 0.01)


@pytest.mark.validation
def test_smallest_in_plane_principal_stress():
    """The smallest in-plane principal stress is the 2x2 eigenvalue's closed form.

    Source: the eigenvalues of a 2x2 symmetric stress, (σxx + σyy)/2 − sqrt(((σxx − σyy)/2)² + σxy²)
    """
    s = quantities.min_in_plane_principal([3.0, -1.0], [1.0, -1.0], [1.0, 0.0])
    assert s == pytest.approx([2 - math.sqrt(2), -1.0])


def test_peak_keeps_its_sign():
    assert quantities.peak_deflection([0.0, 1e-3, -3e-3]) == -3e-3


@pytest.mark.validation
def test_volume_under_a_paraboloid_of_quads():
    """The volume under a paraboloid on a quad mesh converges to the closed form.

    Source: the paraboloid's volume π a² h/2
    """
    R, h, n = 0.01, 0.002, 200
    s = np.linspace(-R, R, n + 1)
    X, Y = np.meshgrid(s, s, indexing="ij")
    Z = np.clip(h * (1 - (X**2 + Y**2) / R**2), 0, None)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    x = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    assert quantities.volume_under_quads(x, quads) == pytest.approx(math.pi * R**2 * h / 2, rel=1e-3)
