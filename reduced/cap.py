"""The cap rung: the inflated disc lumped into a spherical cap of uniform stretch.

One unknown, the apex height h. The pinned disc of radius R becomes a
spherical cap over the same rim. Its area π(R² + h²) is spread uniformly, so
the stretch is equibiaxial, λ² = 1 + h²/R². The energy is

    Π(h) = π R² H W(C2 = λ² I) − p V(h),    V = π h (3R² + h²) / 6,

with W the law's membrane energy (contractile.law.membrane_energy); one
viscous log stretch q for the whole sheet. Every fiber direction sees the
same stretch (I4 = λ²), so the cap cannot tell radial from circumferential
fibers and has no twist: it is the cheapest rung, and its error is measured
(docs/validation.md), not hidden. Small-pressure limit:
h = (p R⁴ / (12 μ H))^(1/3), 5.9 % above Hencky's 0.595 (p R⁴/(E H))^(1/3).

The expressions carry the same names as the membrane rung's
(reduced.membrane), so the DAE builder, the steady solver and the FMU
generator take either rung.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from contractile import law
from contractile.reduced.membrane import compiled_functions, smallest_principal
from contractile.reduced.rung import Rung


@dataclass(frozen=True)
class CapLayout:
    """One unknown (h) and one viscous state; the interface of reduced.membrane.MembraneLayout."""

    nodes: int = 1  # one "element": the whole sheet
    twist: bool = False

    @property
    def size(self) -> int:
        return 1

    @property
    def viscous_states(self) -> int:
        return 1

    def initial_guess(self, data, pressure: float) -> np.ndarray:
        """The cap's own small-pressure solution h = (p R⁴ / (12 μ H))^(1/3)."""
        return np.array([small_pressure_height(pressure, data.radius, data.thickness, data.params[0])])

    def stage_order(self, viscous: bool) -> np.ndarray:
        return np.array([0, 1] if viscous else [0])

    @property
    def is_position(self) -> np.ndarray:
        return np.array([True])

    def area_weights(self) -> np.ndarray:
        return np.array([1.0])  # h moves the whole sheet

    def profile(self, x, radius: float) -> dict:
        """The spherical cap over 41 reference radii (points moved vertically)."""
        xs, w = cap_profile(x[0], radius)
        rho = xs[xs >= 0]
        return {"rho": rho, "r": rho, "z": w[xs >= 0], "psi": np.zeros_like(rho)}


def small_pressure_height(pressure: float, radius: float, thickness: float, mu: float) -> float:
    """Apex height of the neo-Hookean cap as p → 0 [m]: dΠ/dh = 6πμH h³/R² − πR²p/2 = 0."""
    return float(np.cbrt(pressure * radius**4 / (12.0 * mu * thickness)))


class CapRung(Rung):
    """Residual and tangent of the cap rung (build it with CapRung.of(layout))."""

    @cached_property
    def expressions(self) -> dict:
        """The shared symbols (x = (h), q of one state); Π, ∇Π, V, C2, S2, I4."""
        e = self.symbols()
        h, R = e["x"][0], e["R"]
        stretch2 = 1 + h**2 / R**2
        C2 = stretch2 * ca.SX.eye(2)
        energy = np.pi * R**2 * e["H"] * law.membrane_energy(C2, e["a0"], e["q"][0], e["Em"], e["Ef"], e["p"])
        volume = np.pi * h * (3 * R**2 + h**2) / 6
        S2 = law.membrane_point_function()(ca.vertcat(stretch2, stretch2, 0), e["a0"], e["q"][0], e["Em"], e["Ef"],
                                           e["p"])[1]
        fiber = ca.dot(e["a0"], e["a0"]) * stretch2
        e.update(total=energy - e["pressure"] * volume, volume=volume, C2=ca.horzcat(stretch2, stretch2, 0),
                 S2=S2.T, I4=fiber, z=ca.vertcat(h), psi=None)
        e["grad"] = ca.gradient(e["total"], e["x"])
        return e

    def output_expressions(self, e: dict | None = None):
        """Peak h, volume, twist (none: 0), thickness stretch 1/λ², smallest eigenvalue of S2·C2."""
        e = self.expressions if e is None else e
        C, S = e["C2"], e["S2"]
        return ca.vertcat(e["z"][0], e["volume"], ca.SX(0), 1 / C[0], smallest_principal(C, S))

    @cached_property
    def functions(self) -> dict:
        """The same Functions, names and inputs as MembraneRung.functions."""
        e = self.expressions
        return compiled_functions("cap", e, self.output_expressions(e))


def cap_profile(height: float, radius: float, samples: int = 81) -> tuple[np.ndarray, np.ndarray]:
    """The centerline of the spherical cap: x in [−R, R], w(x) = sqrt(a² − x²) − (a − h), a = (R² + h²)/(2h)."""
    x = np.linspace(-radius, radius, samples)
    if abs(height) < 1e-15 * radius:
        return x, np.zeros_like(x)
    a = (radius**2 + height**2) / (2 * height)
    return x, np.sign(a) * np.sqrt(a**2 - x**2) - (a - height)
