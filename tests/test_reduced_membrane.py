"""The membrane rung, verified without the full field: convergence in N,
Hencky's small-pressure limit, twist of spiral sheets."""

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from contractile.scene import load_scene
from contractile.reduced.steady import solve_steady


def foppl_hencky_centre_deflection(pressure, radius, thickness, E, nu=0.5):
    """Centre deflection of the clamped Föppl–Hencky membrane, solved as a BVP in the
    dimensionless ρ = r/a, U = u/a, W = w/a, M = ρ σ_r/E with P = p a/(E h):
    W' = −P ρ/(2 σ), U' = ε_r − W'²/2, M' = σ_θ/E, U(0) = U(1) = W(1) = 0."""
    P = pressure * radius / (E * thickness)
    D = 1 / (1 - nu**2)
    r0 = 1e-4

    def rhs(r, y):
        U, W, M = y
        s = M / r
        et = U / r
        er = s / D - nu * et
        dW = -P * r / (2 * s)
        return np.vstack([er - 0.5 * dW**2, dW, D * (et + nu * er)])

    def bc(ya, yb):
        return np.array([ya[0], yb[0], yb[1]])

    r = np.linspace(r0, 1.0, 200)
    W0 = 0.65 * P ** (1 / 3)
    s0 = P / (4 * W0)
    guess = np.vstack([np.zeros_like(r), W0 * (1 - r**2), s0 * r])
    sol = solve_bvp(rhs, bc, r, guess, tol=1e-10, max_nodes=200000)
    assert sol.success, sol.message
    return float(sol.sol(r0)[1]) * radius


def peak(name, nodes, overrides=()):
    return solve_steady(load_scene(name, list(overrides)), nodes, rung="membrane").profile()["z"][0]


@pytest.mark.slow
def test_membrane_rung_converges_in_N_at_second_order():
    w = [peak("circle-isotropic-passive", n) for n in (20, 40, 80)]
    order = np.log2(abs(w[1] - w[0]) / abs(w[2] - w[1]))
    assert 1.5 < order < 2.5
    assert abs(w[2] - w[1]) < 5e-4 * w[2]


@pytest.mark.validation
@pytest.mark.parametrize("pressure", [1.0, 0.1])
@pytest.mark.slow
def test_small_pressure_limit_is_hencky(pressure):
    """At small pressure the membrane rung's peak is Hencky's w0 = c a (p a/(E h))^(1/3).

    Source: Hencky's small-pressure solution of the clamped circular membrane (Hencky 1915; coefficients corrected by Chien 1948 and Fichter, NASA TP-3658, 1997)
    """
    scene = load_scene("circle-isotropic-passive", [f"load.pressure_Pa={pressure}"])
    E = 3 * scene.material.mu_Pa  # small-strain modulus of the incompressible neo-Hookean matrix
    hencky = foppl_hencky_centre_deflection(pressure, scene.geometry.radius_m, scene.geometry.thickness_m, E)
    ours = peak("circle-isotropic-passive", 80, [f"load.pressure_Pa={pressure}"])
    # measured: 0.29 % at 1 Pa, 0.075 % at 0.1 Pa (the strain-stiffening of the neo-Hookean law fades as p -> 0)
    assert ours == pytest.approx(hencky, rel=0.005 if pressure == 1.0 else 0.0015)


@pytest.mark.validation
def test_hencky_coefficient_for_an_incompressible_membrane():
    """w0 = c a (p a/(E h))^(1/3). At ν = 0.3 the corrected Hencky value is c = 0.653
    (Hencky's original truncated series gave 0.662); at ν = 1/2 the BVP gives 0.595.

    Source: Hencky's solution (Hencky 1915; Fichter 1997's corrected coefficient 0.653 at ν = 0.3)
    """
    P = 1e-3  # p a/(E h)
    from contractile.quantities import HENCKY_COEFFICIENT

    c = foppl_hencky_centre_deflection(P, 1.0, 1.0, 1.0) / P ** (1 / 3)
    assert c == pytest.approx(0.5949, abs=2e-4)
    assert HENCKY_COEFFICIENT == pytest.approx(c, abs=1e-3)  # the models' first guess uses this constant
    assert foppl_hencky_centre_deflection(P, 1.0, 1.0, 1.0, nu=0.3) / P ** (1 / 3) == pytest.approx(0.653, abs=1e-3)


@pytest.mark.slow
def test_spiral_membrane_twists_and_activation_twists_more():
    twist = {}
    for kind in ("passive", "fiber12"):
        prof = solve_steady(load_scene(f"circle-spiral45-{kind}"), 40, rung="membrane").profile()
        twist[kind] = np.degrees(np.interp(1e-3, prof["rho"], prof["psi"]))
    assert twist["passive"] > 1.0 and twist["fiber12"] > 2 * twist["passive"]
