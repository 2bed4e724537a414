"""The membrane rung: an axisymmetric, incompressible membrane of the `circle` scene.

A reference material circle of radius ρ ∈ [0, R] goes to x = r(ρ) e_r(Θ + ψ(ρ))
+ z(ρ) e_z (ψ: the twist, kept only for spiral fibers). In the reference
basis (E_ρ, E_Θ) the in-plane metric is

    C_ρρ = r'² + r² ψ'² + z'²,   C_θθ = (r/ρ)²,   C_ρθ = r² ψ'/ρ,

and the energy is Π = 2π H ∫ W(C2) ρ dρ − p V, with W the law's membrane
energy (contractile.law.membrane_energy, J = 1) and V = −∫ π r² z' dρ the
volume under the membrane (a follower pressure on a membrane with a fixed
rim has this potential). Nodes ρ_0 = 0 … ρ_N = R, linear elements, one
quadrature point per element (its midpoint); V is integrated exactly.
Equilibrium is ∇Π = 0; its Jacobian is the Hessian, both by CasADi AD.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from contractile import law
from contractile.fibers import polar_angle_deg
from contractile.kernels import compiled
from contractile.quantities import TWIST_RADIUS_FRACTION, hencky_centre_deflection
from contractile.reduced.rung import RadialLayout, Rung


def smallest_principal(C, S):
    """Per row, the smaller eigenvalue of S2·C2 (rows C = (C11, C22, C12), S alike): the
    smaller in-plane principal Cauchy stress at J = 1 (S2·C2 is similar to F S Fᵀ)."""
    SC = [S[:, 0] * C[:, 0] + S[:, 2] * C[:, 2], S[:, 0] * C[:, 2] + S[:, 2] * C[:, 1],
          S[:, 2] * C[:, 0] + S[:, 1] * C[:, 2], S[:, 2] * C[:, 2] + S[:, 1] * C[:, 1]]
    trace, determinant = SC[0] + SC[3], SC[0] * SC[3] - SC[1] * SC[2]
    return trace / 2 - ca.sqrt(ca.fmax(trace**2 / 4 - determinant, 0))


def nodal_outputs(layout, e: dict):
    """Peak z_0, volume, twist at ρ = R/10 (linear between the bracketing nodes), the smallest
    thickness stretch 1/sqrt(det C2) and the smallest eigenvalue of S2·C2 over the rows of
    C2, S2: the outputs of the rungs with nodes along the radius."""
    C, S = e["C2"], e["S2"]
    nodes = layout.reference_radii(1.0)
    k = int(np.searchsorted(nodes, TWIST_RADIUS_FRACTION)) - 1
    w = (TWIST_RADIUS_FRACTION - nodes[k]) / (nodes[k + 1] - nodes[k])
    twist = (1 - w) * e["psi"][k] + w * e["psi"][k + 1] if layout.twist else type(e["x"])(0)
    det = C[:, 0] * C[:, 1] - C[:, 2] ** 2
    return ca.vertcat(e["z"][0], e["volume"], twist, ca.mmin(1 / ca.sqrt(det)), ca.mmin(smallest_principal(C, S)))


def nodal_area_fractions(rho) -> np.ndarray:
    """∫ N_i 2πρ dρ / (πR²) of the linear hat functions on the nodes rho/R (ρ from 0 to 1)."""
    node = np.zeros(len(rho))
    for k in range(len(rho) - 1):
        a, b = rho[k], rho[k + 1]
        node[k] += (b - a) * (2 * a + b) / 3
        node[k + 1] += (b - a) * (a + 2 * b) / 3
    return node


def compiled_functions(prefix: str, e: dict, outputs, extra: dict | None = None) -> dict:
    """Every rung's compiled CasADi Functions of (x, R, H, pressure, a0, Em, Ef, q, p): energy Π,
    residual ∇Π, Jacobian ∇²Π, outputs; and the fiber invariant of (x, R, H, a0)."""
    x, q, grad = e["x"], e["q"], e["grad"]
    inputs = [x, e["R"], e["H"], e["pressure"], e["a0"], e["Em"], e["Ef"], q, e["p"]]
    names = ["x", "R", "H", "pressure", "a0", "Em", "Ef", "q", "p"]
    functions = {
        "fiber_invariant": ca.Function(f"{prefix}_fiber_invariant", [x, e["R"], e["H"], e["a0"]], [e["I4"]],
                                       ["x", "R", "H", "a0"], ["I4"]),
        "energy": ca.Function(f"{prefix}_energy", inputs, [e["total"]], names, ["energy"]),
        "residual": ca.Function(f"{prefix}_residual", inputs, [grad], names, ["residual"]),
        "jacobian": ca.Function(f"{prefix}_jacobian", inputs, [ca.jacobian(grad, x)], names, ["jacobian"]),
        "outputs": ca.Function(f"{prefix}_outputs", inputs, [outputs], names, ["y"]),
        **(extra or {}),
    }
    return {name: compiled(f) for name, f in functions.items()}


def family_directions(count: int) -> np.ndarray:
    """Unit fiber directions (a_ρ, a_θ) at α_k = kπ/K from radial, k = 0 … K−1: the orientation
    average of uniform fibers (at azimuth θ, e_y is at α = π/2 − θ from radial, uniform in α
    mod π). The trapezoid rule in α integrates the elastic fiber energy, a trigonometric
    polynomial of degree 2 in 2α, exactly from K = 3; ±α pairs cancel the twist."""
    alpha = np.pi * np.arange(count) / count
    return np.column_stack([np.cos(alpha), np.sin(alpha)])


@dataclass(frozen=True)
class MembraneLayout(RadialLayout):
    """Which nodal unknowns are free: z_0…z_{N−1}, r_1…r_{N−1}, ψ_0…ψ_{N−1} (twist only)."""

    @property
    def size(self) -> int:
        return 2 * self.nodes - 1 + (self.nodes if self.twist else 0)

    @property
    def viscous_states(self) -> int:
        """One viscous log stretch q per element and fiber family (index f N + k)."""
        return self.nodes * self.families

    def initial_guess(self, data, pressure: float) -> np.ndarray:
        """Hencky's paraboloid: r = ρ, z = w0 (1 − ρ²/R²), ψ = 0, with Hencky's amplitude (E = 3μ)."""
        N, R = self.nodes, data.radius
        rho = self.reference_radii(R)
        w0 = hencky_centre_deflection(pressure, R, data.thickness, data.params[0])
        x = np.zeros(self.size)
        x[:N] = w0 * (1 - (rho[:N] / R) ** 2)
        x[N:2 * N - 1] = rho[1:N]
        return x

    def stage_order(self, viscous: bool) -> np.ndarray:
        """(x, q) indices in node order, z_i, r_i, ψ_i, q_i for i = 0 … N−1: a banded Jacobian."""
        N, order = self.nodes, []
        for i in range(N):
            order.append(i)  # z_i
            if i > 0:
                order.append(N + i - 1)  # r_i
            if self.twist:
                order.append(2 * N - 1 + i)  # ψ_i
            if viscous:
                order += [self.size + f * N + i for f in range(self.families)]  # element i's q, per family
        return np.array(order)

    @property
    def is_position(self) -> np.ndarray:
        """True for z and r (lengths), False for ψ (an angle)."""
        mask = np.ones(self.size, dtype=bool)
        mask[2 * self.nodes - 1:] = False
        return mask

    def area_weights(self) -> np.ndarray:
        """Per unknown, the area fraction of its node (nodal_area_fractions)."""
        node, N = nodal_area_fractions(self.reference_radii(1.0)), self.nodes
        weights = np.concatenate([node[:N], node[1:N]])
        return np.concatenate([weights, node[:N]]) if self.twist else weights

    def profile(self, x, radius: float) -> dict:
        """Reference radius ρ, current r, z, twist ψ [rad] at the nodes."""
        N = self.nodes
        r = np.concatenate([[0.0], x[N:2 * N - 1], [radius]])
        z = np.concatenate([x[:N], [0.0]])
        psi = np.concatenate([x[2 * N - 1:], [0.0]]) if self.twist else np.zeros(N + 1)
        return {"rho": self.reference_radii(radius), "r": r, "z": z, "psi": psi}

    def split(self, x):
        """Symbolic (r inside, z with z_N = 0, ψ with ψ_N = 0) from the unknowns x."""
        N = self.nodes
        z = ca.vertcat(x[:N], 0)
        psi = ca.vertcat(x[2 * N - 1:3 * N - 1], 0) if self.twist else None
        return x[N:2 * N - 1], z, psi


class MembraneRung(Rung):
    """Residual and tangent of the membrane rung for one scene layout
    (build it with MembraneRung.of(layout): the compiled functions are shared)."""

    @cached_property
    def expressions(self) -> dict:
        """The rung's CasADi SX expressions: the shared symbols (reduced/rung.py, q of N states per
        family); Π, ∇Π, V, and per element C2 (C_ρρ, C_θθ, C_ρθ), S2 and I4."""
        L = self.layout
        N = L.nodes
        e = self.symbols()
        a0, q, p = e["a0"], e["q"], e["p"]
        rho = e["R"] * ca.DM((np.arange(N + 1) / N) ** L.grading)
        r_inner, z, psi = L.split(e["x"])
        r = ca.vertcat(0.0, r_inner, e["R"])
        energy, volume, metrics, stresses, fiber = 0, 0, [], [], [[] for _ in range(L.families)]
        S2_of = law.membrane_point_function()
        families = [a0] if L.families == 1 else [ca.DM(d) for d in family_directions(L.families)]
        for k in range(N):
            d_rho = rho[k + 1] - rho[k]
            rho_m, r_m = (rho[k] + rho[k + 1]) / 2, (r[k] + r[k + 1]) / 2
            dr, dz = (r[k + 1] - r[k]) / d_rho, (z[k + 1] - z[k]) / d_rho
            dpsi = (psi[k + 1] - psi[k]) / d_rho if L.twist else 0
            C = [dr**2 + r_m**2 * dpsi**2 + dz**2, (r_m / rho_m) ** 2, r_m**2 * dpsi / rho_m]  # C_ρρ, C_θθ, C_ρθ
            C2 = ca.vertcat(ca.horzcat(C[0], C[2]), ca.horzcat(C[2], C[1]))
            W, S2 = 0, 0
            for f, direction in enumerate(families):  # the mean over the families (one family: the scene's a0)
                qf = q[f * N + k]
                W += law.membrane_energy(C2, direction, qf, e["Em"], e["Ef"], p) / L.families
                S2 += S2_of(ca.vertcat(*C), direction, qf, e["Em"], e["Ef"], p)[1] / L.families
                fiber[f].append(ca.dot(direction, C2 @ direction))
            energy += 2 * np.pi * e["H"] * rho_m * d_rho * W
            volume += -np.pi * (r[k] ** 2 + r[k] * r[k + 1] + r[k + 1] ** 2) / 3 * (z[k + 1] - z[k])
            metrics.append(ca.vertcat(*C))
            stresses.append(S2)
        fiber = [I4 for family in fiber for I4 in family]
        e.update(total=energy - e["pressure"] * volume, volume=volume, C2=ca.horzcat(*metrics).T,
                 S2=ca.horzcat(*stresses).T, I4=ca.vertcat(*fiber), z=z, psi=psi, rho=rho)
        e["grad"] = ca.gradient(e["total"], e["x"])
        return e

    def output_expressions(self, e: dict | None = None):
        """Peak, volume, twist at ρ = R/10 (linear between the bracketing nodes), the
        smallest thickness stretch 1/sqrt(det C2), the smallest eigenvalue of S2·C2."""
        return nodal_outputs(self.layout, self.expressions if e is None else e)

    @cached_property
    def functions(self) -> dict:
        """CasADi Functions of (x, radius, thickness, pressure, a0 (2), Em, Ef, q (N), p (7)):
        energy Π, residual ∇Π, Jacobian ∇²Π, the outputs, and the joint
        backward-Euler step; compiled to C (contractile.kernels.compiled)."""
        e = self.expressions
        x, q, grad = e["x"], e["q"], e["grad"]
        # one backward-Euler step of the viscous branch, solved jointly with equilibrium:
        # unknowns w = (x, q), residual (∇Π(x, q), q − q_n − h/2 (x_e − 1) x_e), x_e = I4 e^(−2q)
        q_n, h = ca.SX.sym("q_n", self.layout.viscous_states), ca.SX.sym("h")
        step = ca.vertcat(grad, q - q_n - h * law.viscous_rate(e["I4"], q))
        w = ca.vertcat(x, q)
        step_inputs = [w, q_n, h, e["R"], e["H"], e["pressure"], e["a0"], e["Em"], e["Ef"], e["p"]]
        step_names = ["w", "q_n", "h", "R", "H", "pressure", "a0", "Em", "Ef", "p"]
        return compiled_functions("membrane", e, self.output_expressions(e), {
            "step_residual": ca.Function("membrane_step_residual", step_inputs, [step], step_names, ["residual"]),
            "step_jacobian": ca.Function("membrane_step_jacobian", step_inputs, [ca.jacobian(step, w)], step_names,
                                         ["jacobian"])})


@dataclass
class MembraneScene:
    """The numbers a membrane solve needs from a scene (SI)."""

    radius: float
    thickness: float
    pressure: float
    a0: np.ndarray
    matrix_field: float
    fiber_field: float
    params: np.ndarray
    twist: bool

    @classmethod
    def from_scene(cls, scene, relaxed: bool = True) -> "MembraneScene":
        arch = scene.fibers.architecture
        if arch in ("isotropic", "uniform"):  # uniform: only as the orientation average (reduced/averaged.py)
            a0 = np.zeros(2)
        else:
            alpha = np.radians(polar_angle_deg(arch, scene.fibers.angle_deg))
            a0 = np.array([np.cos(alpha), np.sin(alpha)])
        zone = scene.zones[0] if scene.zones else None
        return cls(scene.geometry.radius_m, scene.geometry.thickness_m, scene.load.pressure_Pa, a0,
                   zone.matrix_field_V_per_m if zone else 0.0, zone.fiber_field_V_per_m if zone else 0.0,
                   scene.material.law_vector(scene.load.field_mode, relaxed=relaxed), arch == "spiral")
