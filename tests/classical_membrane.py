"""The classical inflated membrane: an independent solution several tests compare with.

Adkins & Rivlin's axisymmetric membrane problem in Yang & Feng's form, with the
matrix field of nominal mode in the energy. Nothing here comes from
contractile.law: the energy per reference volume of the incompressible sheet is
written out,

    W(λ1, λ2) = μ/2 (λ1² + λ2² + λ1⁻²λ2⁻² − 3) − ε/2 Ẽ² λ1²λ2²

(the true field is Ẽ/λ3 = Ẽ λ1λ2), and along the reference radius ρ, with λ1
meridional, λ2 = r/ρ and the meridian angle φ,

    d(ρ W1)/dρ = W2 cos φ,   dφ/dρ = p λ1 λ2 / (H W1) − W2 sin φ / (ρ W1),
    dλ2/dρ = (λ1 cos φ − λ2) / ρ,   dh/dρ = λ1 sin φ,

shot from the pole (λ1 = λ2 = λ0, φ = 0) to the rim, where r(R) = R closes it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from contractile.scene import load_scene


def derivatives(l1, l2, mu, e):
    """W1, W2, W11, W12 of W above; e = ε Ẽ² [Pa]."""
    return (mu * (l1 - l1**-3 * l2**-2) - e * l1 * l2**2, mu * (l2 - l1**-2 * l2**-3) - e * l1**2 * l2,
            mu * (1 + 3 * l1**-4 * l2**-2) - e * l2**2, 2 * mu * l1**-3 * l2**-3 - 2 * e * l1 * l2)


def shoot(l0, p, e, mu, H, R):
    """(λ1, λ2, φ, h, V) at the rim from pole stretch l0: h the pole's height above the rim,
    V = ∫ π r² dh the volume under the meridian."""

    def rhs(rho, y):
        l1, l2, phi = y[:3]
        W1, W2, W11, W12 = derivatives(l1, l2, mu, e)
        dl2 = (l1 * np.cos(phi) - l2) / rho
        dl1 = (W2 * np.cos(phi) - W1 - rho * W12 * dl2) / (rho * W11)
        dh = l1 * np.sin(phi)
        return [dl1, dl2, p * l1 * l2 / (H * W1) - W2 * np.sin(phi) / (rho * W1), dh, np.pi * (l2 * rho) ** 2 * dh]

    start = 1e-7 * R
    y0 = [l0, l0, p * l0**2 / (2 * H * derivatives(l0, l0, mu, e)[0]) * start, 0.0, 0.0]
    return solve_ivp(rhs, (start, R), y0, rtol=1e-11, atol=1e-16, method="DOP853").y[:, -1]


def sheet(name):
    scene = load_scene(name)
    g, m = scene.geometry, scene.material
    return scene.load.pressure_Pa, m.mu_Pa, g.thickness_m, g.radius_m, m.eps_matrix_F_per_m


@lru_cache(maxsize=None)
def classical_membrane(name: str = "circle-isotropic-passive") -> dict:
    """Pole height h [m] and volume [m³] of the passive classical membrane under the scene's pressure."""
    p, mu, H, R, _ = sheet(name)
    pole = brentq(lambda l0: shoot(l0, p, 0.0, mu, H, R)[1] - 1.0, 1.0001, 1.5, xtol=1e-13)
    rim = shoot(pole, p, 0.0, mu, H, R)
    return {"pole_stretch": pole, "h_m": rim[3], "volume_m3": rim[4]}


@lru_cache(maxsize=None)
def classical_pressure_maximum_Pa(name: str = "circle-isotropic-passive") -> float:
    """The passive membrane's snap-through: the largest pressure along p(λ0), the pressure that closes
    r(R) = R for each pole stretch (939.59 Pa, p R/(μ H) = 1.879, at λ0 ≈ 2.2 for the catalog sheet)."""
    _, mu, H, R, _ = sheet(name)
    pressure = lambda l0: brentq(lambda p: shoot(l0, p, 0.0, mu, H, R)[1] - 1.0, 1e-3, 5e3, xtol=1e-12)  # noqa: E731
    best = minimize_scalar(lambda l0: -pressure(l0), bounds=(1.5, 5.0), method="bounded", options={"xatol": 1e-7})
    return -best.fun


@lru_cache(maxsize=None)
def classical_pull_in_V_per_m(name: str = "circle-isotropic-matrix10-voltage") -> float:
    """The membrane's pull-in field at the scene's bias pressure: along the equilibria Ẽ(λ0)
    (for each pole stretch, the field that closes r(R) = R) the largest field. The fold lies at
    λ0 ≈ 1.39 (1.3 … 1.45 searched; asserted interior), Ẽ = 9.7174 MV/m for the catalog sheet."""
    p, mu, H, R, eps = sheet(name)

    def field(l0):
        gap = lambda E: shoot(l0, p, eps * E * E, mu, H, R)[1] - 1.0  # noqa: E731
        lo = 0.0  # r(R) > R with no field for a pole stretched beyond the passive one
        for hi in np.arange(1e6, 11e6, 1e6):  # the first sign change: the equilibrium nearest the passive one
            if gap(hi) < 0:
                return brentq(gap, lo, hi, xtol=1.0)
            lo = hi
        raise AssertionError(f"no equilibrium below 11 MV/m at pole stretch {l0}")

    best = minimize_scalar(lambda l0: -field(l0), bounds=(1.3, 1.45), method="bounded", options={"xatol": 1e-4})
    assert 1.31 < best.x < 1.44, best.x  # a maximum inside the bracket: the fold, not its end
    return -best.fun
