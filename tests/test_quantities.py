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


def standard_linear_solid_creep(t, stress, e_spring, e_branch, eta):
    """Strain of a standard linear solid (a spring E1 in parallel with a Maxwell branch E2–η) after
    a stress step at t = 0: ε = σ/E1 − σ E2/(E1 (E1 + E2)) e^(−t/τ), τ = η (E1 + E2)/(E1 E2)."""
    tau = eta * (e_spring + e_branch) / (e_spring * e_branch)
    return stress / e_spring - stress * e_branch / (e_spring * (e_spring + e_branch)) * np.exp(-t / tau), tau


@pytest.mark.validation
def test_the_time_measures_of_a_standard_linear_solid_creep_step():
    """The time measures of a standard linear solid's creep under a stress step: the instantaneous
    fraction is E1/(E1 + E2), the viscous remainder's time constant η (E1 + E2)/(E1 E2), t90 the
    closed form's, on the sampling the reduced model uses (quantities.response_times).

    Source: the standard linear (Zener) solid's creep compliance
    J(t) = 1/E1 − E2/(E1 (E1 + E2)) exp(−t E1 E2/(η (E1 + E2))), R. Lakes, Viscoelastic Materials
    (Cambridge University Press, 2009), ch. 2
    """
    e_spring, e_branch, eta, stress, t_on = 40e3, 10e3, 2e3, 1e3, 0.5
    t = quantities.response_times(t_on, 3.5, 0.2, 400)
    strain, tau = standard_linear_solid_creep(t - t_on, stress, e_spring, e_branch, eta)
    out = quantities.step_response(t, strain, t_on, w_before=0.0, w_final=stress / e_spring)
    instant = e_spring / (e_spring + e_branch)
    assert out["instant_fraction"] == pytest.approx(instant, rel=1e-12)
    assert out["viscous_tau_s"] == pytest.approx(tau, rel=5e-4)  # linear interpolation on that grid: 1.0e-4
    assert out["t90_s"] == pytest.approx(tau * math.log((1 - instant) / 0.1), rel=1e-3)
    assert out["t63_s"] == 0.0  # 80 % at the instant
    # 80 % instantaneous: t90 times the last half of the viscous change, κ = 1/(0.2 ln 2) ≈ 7.2
    assert quantities.crossing_condition(instant, 0.9) == pytest.approx(1 / (0.2 * math.log(2)))
    assert quantities.poorly_conditioned(instant) is True
    assert quantities.poorly_conditioned(0.5) is False


@pytest.mark.validation
def test_the_condition_of_t90_is_its_sensitivity_to_the_instantaneous_fraction():
    """κ = |∂ ln t90/∂ f0| of a first-order lag with an instant part: crossing_condition against a
    central difference of t90 = τ ln((1 − f0)/0.1) measured on the sampled response.

    Source: the closed-form step response a + (1 − a)(1 − e^(−t/τ)) of a first-order lag
    """
    tau, t_on, delta = 0.25, 0.5, 1e-4
    t = t_on + np.linspace(0, 5, 200001)

    def t90(instant):
        w = instant + (1 - instant) * (1 - np.exp(-(t - t_on) / tau))
        return quantities.step_response(t, w, t_on, 0.0, 1.0)["t90_s"]

    for instant in (0.3, 0.7, 0.85):
        measured = (math.log(t90(instant - delta)) - math.log(t90(instant + delta))) / (2 * delta)
        assert quantities.crossing_condition(instant, 0.9) == pytest.approx(measured, rel=1e-3)
    assert quantities.crossing_condition(0.92, 0.9) == math.inf


@pytest.mark.validation
def test_the_response_distance_of_two_first_order_lags():
    """Two lags with the same τ and instantaneous fractions a and b differ by |a − b| e^(−t/τ): the
    largest distance is |a − b|, at the instant; read at a coarser reference's times.

    Source: the closed-form step response a + (1 − a)(1 − e^(−t/τ)) of a first-order lag
    """
    tau = 0.25
    fine, coarse = np.linspace(0, 3, 3001), np.geomspace(1e-3, 3, 60)
    lag = lambda a, x: a + (1 - a) * (1 - np.exp(-x / tau))  # noqa: E731
    reference = quantities.response_at(np.r_[0.0, coarse], coarse, lag(0.85, coarse))
    ours = quantities.response_at(np.r_[0.0, coarse], fine, lag(0.88, fine))
    assert reference[0] is None  # before the coarse record's first sample: not compared
    assert quantities.response_distance(reference, ours) == pytest.approx(0.03 * math.exp(-1e-3 / tau), rel=1e-5)
    assert quantities.response_distance([None], [0.5]) is None


def test_viscous_tau_of_a_falling_response_and_of_an_all_instant_one():
    t = np.array([0.5, 1.0, 1.5])
    out = quantities.step_response(t, [1.5, 1.2, 1.0], 0.5, w_before=2.0, w_final=1.0)
    assert out["instant_fraction"] == pytest.approx(0.5)
    level = quantities.VISCOUS_LEVEL  # 1 − 1/e
    assert out["viscous_tau_s"] == pytest.approx(0.5 + (level - 0.6) / 0.4 * 0.5)  # remainder 0, 0.6, 1.0
    assert quantities.step_response(t, [1.0, 1.0, 1.0], 0.5, 2.0, 1.0)["viscous_tau_s"] is None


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
