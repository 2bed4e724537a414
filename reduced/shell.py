"""The shell rung: the membrane plus bending and transverse shear (Reissner–Mindlin), finite rotations.

The mid-surface is x(ρ, Θ) = r(ρ) e_r(Θ + ψ(ρ)) + z(ρ) e_z as in the membrane
rung. A director d = (−sin β) e_r + (cos β) e_z, with its own angle β(ρ),
carries the material line across the thickness: the layer at reference height
ζ ∈ [−H/2, H/2] sits at x + ζ λ3 d, with λ3 the mid-surface's thickness
stretch. Each layer is a 3D material point with the deformation gradient

    F = [g_ρ, g_θ, λ3(ζ) d],   g_ρ = ∂x(ζ)/∂ρ,   g_θ = r(ζ)/ρ e_θ,   det F = 1,

so the law's energy of such a point (contractile.law.isochoric_energy: J ≡ 1,
the volumetric term zero) gives stretching, bending (β') and transverse shear
(g_ρ · d ≠ 0) in one formula, with 2 Gauss points through the thickness.
Linear elements, one point along ρ (the membrane rung's rule; it does not
lock in shear). The pressure does work on the volume under the bottom face
(λ3 H/2 below the mid-surface along d); the volume output is the mid-surface's.

Supports: r = 0 and β = 0 at the centre; at the rim r = R, z = 0 and β = 0.
docs/theory.md §6 fixes the whole lateral face, which keeps the director vertical,
but the mid-surface may still slope there through transverse shear. A
Kirchhoff shell (normal = director) brackets the solid instead, below it
clamped and above it pinned (docs/reduced.md).

One viscous state q per layer (2 per element) through the thickness,
each driven by its own layer's I4, so that the bending part of the fiber
strain relaxes too (one q per element from the mid-surface would leave the
layers' I4 e^(−2q) ≠ 1 for ever; docs/reduced.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from contractile import law
from contractile.reduced.membrane import MembraneLayout, compiled_functions, family_directions, nodal_area_fractions, nodal_outputs
from contractile.reduced.rung import RadialLayout, Rung

THROUGH = np.polynomial.legendre.leggauss(2)  # through the thickness, on [−1, 1]: exact for cubics
# (docs/reduced.md: why not three)
LAYERS = len(THROUGH[0])  # one viscous state per layer


def _kinematics(loc, ends, H) -> dict:
    """An element's midpoint: the nodal r, z, β; ρ, h; the mid-surface thickness stretch; and per
    layer (Gauss points through the thickness) the deformation gradient F = [g_ρ, g_θ, λ3 d]
    in (e_r, e_θ, e_z), λ3 from det F = 1."""
    z, r, beta, psi = ([loc[i], loc[4 + i]] for i in range(4))
    h = ends[1] - ends[0]
    rho = (ends[0] + ends[1]) / 2
    rm, bm = (r[0] + r[1]) / 2, (beta[0] + beta[1]) / 2
    dr, dz, db, dpsi = ((f[1] - f[0]) / h for f in (r, z, beta, psi))
    director = ca.vertcat(-ca.sin(bm), 0, ca.cos(bm))

    def columns(zeta_current):
        """g_ρ and g_θ of the layer at current distance ζ' along the director."""
        rc = rm - zeta_current * ca.sin(bm)
        g_rho = ca.vertcat(dr - zeta_current * ca.cos(bm) * db, rc * dpsi, dz - zeta_current * ca.sin(bm) * db)
        return g_rho, ca.vertcat(0, rc / rho, 0)

    mid = columns(0)
    stretch3 = 1 / ca.det(ca.horzcat(*mid, director))  # the mid-surface's thickness stretch
    F = []
    for t_hat in THROUGH[0]:
        g_rho, g_theta = columns(stretch3 * H * t_hat / 2)
        F.append(ca.horzcat(g_rho, g_theta, director / ca.det(ca.horzcat(g_rho, g_theta, director))))
    return {"r": r, "z": z, "beta": beta, "rho": rho, "h": h, "mid": mid, "stretch3": stretch3, "F": F}


@dataclass(frozen=True)
class ShellLayout(RadialLayout):
    """Reissner–Mindlin unknowns x = (z_0…z_{N−1}, r_1…r_{N−1}, β_1…β_{N−1}, ψ_0…ψ_{N−1} (twist only)):
    the mid-surface and the director angle β, linear elements. β = 0 at the centre
    (symmetry) and at the rim, where the fixed lateral face of docs/theory.md §6 keeps the
    director vertical while the mid-surface may still slope (transverse shear)."""

    @property
    def size(self) -> int:
        return 3 * self.nodes - 2 + (self.nodes if self.twist else 0)

    def fields(self, x, radius):
        """Nodal (z, r, β, ψ), each N + 1 long, with the supports filled in."""
        N = self.nodes
        symbolic = isinstance(x, (ca.SX, ca.MX))
        zero = ca.DM.zeros(1) if symbolic else np.zeros(1)

        def cat(parts):
            return ca.vertcat(*parts) if symbolic else np.concatenate(parts)

        z = cat([x[:N], zero])
        r = cat([zero, x[N:2 * N - 1], zero + radius])
        beta = cat([zero, x[2 * N - 1:3 * N - 2], zero])
        psi = cat([x[3 * N - 2:4 * N - 2], zero]) if self.twist else None
        return z, r, beta, psi

    def initial_guess(self, data, pressure: float) -> np.ndarray:
        """The membrane's guess (Hencky's paraboloid, r = ρ, ψ = 0) with the director normal to it."""
        N, R = self.nodes, data.radius
        x = np.zeros(self.size)
        x[:2 * N - 1] = MembraneLayout(N, False, self.grading).initial_guess(data, pressure)
        slope = (x[1:N] - x[:N - 1]) / np.diff(self.reference_radii(R)[:N])  # dz/dρ, backward at node i
        x[2 * N - 1:3 * N - 2] = np.arctan(slope)  # d = (−sin β, cos β) normal to the surface
        return x

    @property
    def viscous_states(self) -> int:
        """One per layer through the thickness, element and fiber family
        (q index f·LAYERS·N + LAYERS·k + layer)."""
        return LAYERS * self.nodes * self.families

    def stage_order(self, viscous: bool) -> np.ndarray:
        """(x, q) indices node by node: z_i, r_i, β_i, ψ_i and element i's q, one per layer (a banded Jacobian)."""
        N, order = self.nodes, []
        for i in range(N):
            order.append(i)
            if i > 0:
                order += [N + i - 1, 2 * N - 2 + i]
            if self.twist:
                order.append(3 * N - 2 + i)
            if viscous:
                order += [self.size + (f * N + i) * LAYERS + t for f in range(self.families) for t in range(LAYERS)]
        return np.array(order)

    @property
    def is_position(self) -> np.ndarray:
        mask = np.zeros(self.size, dtype=bool)
        mask[:2 * self.nodes - 1] = True
        return mask

    def area_weights(self) -> np.ndarray:
        """Nodal area fractions; β weighs like a slope: times (h/R)²/10, h the longer element at
        the node (a rotation moves the surface by about h/√10 over its element)."""
        rho, N = self.reference_radii(1.0), self.nodes
        node, lengths = nodal_area_fractions(rho), np.diff(rho)
        span = np.maximum(lengths[:-1], lengths[1:])  # at the inner nodes 1 … N−1
        parts = [node[:N], node[1:N], node[1:N] * span**2 / 10]
        return np.concatenate(parts + ([node[:N]] if self.twist else []))

    def profile(self, x, radius: float) -> dict:
        z, r, _, psi = self.fields(np.asarray(x, dtype=float), radius)
        return {"rho": self.reference_radii(radius), "r": r, "z": z,
                "psi": psi if psi is not None else np.zeros(self.nodes + 1)}


class ShellRung(Rung):
    """Residual and tangent of the shell rung (build it with ShellRung.of(layout))."""

    @staticmethod
    @lru_cache(maxsize=1)
    def element() -> ca.Function:
        """One element at its midpoint, from its local unknowns (z, r, β, ψ at both nodes), ρ at
        both ends, H, a0, Em, Ef, the viscous q of its layers and p: F = [g_ρ, g_θ, λ3 d]
        per layer with λ3 from det F = 1, the energy by the law's solid form, the volumes
        under the mid-surface and the bottom face, the mid-surface C2 and S2. An SX
        Function, mapped over the elements (MX), so that the generated code holds one
        element, not N copies."""
        loc, ends = ca.SX.sym("loc", 8), ca.SX.sym("ends", 2)
        H, a0, Em, Ef, qk, p = (ca.SX.sym("H"), ca.SX.sym("a0", 2), ca.SX.sym("Em"), ca.SX.sym("Ef"), ca.SX.sym("q", LAYERS),
                                ca.SX.sym("p", len(law.PARAMETER_NAMES)))
        k = _kinematics(loc, ends, H)
        a0_3d, normal = ca.vertcat(a0, 0), ca.DM([0, 0, 1])
        layers = sum(w_t / 2 * law.isochoric_energy(F, a0_3d, normal, qk[t], Em, Ef, p)
                     for t, (F, w_t) in enumerate(zip(k["F"], THROUGH[1])))
        energy = 2 * np.pi * k["rho"] * k["h"] * H * layers
        r, z, beta = k["r"], k["z"], k["beta"]
        volume = -np.pi * (r[0] ** 2 + r[0] * r[1] + r[1] ** 2) / 3 * (z[1] - z[0])
        half = k["stretch3"] * H / 2
        rb = [r[i] + half * ca.sin(beta[i]) for i in range(2)]
        zb = [z[i] - half * ca.cos(beta[i]) for i in range(2)]
        loaded = -np.pi * (rb[0] ** 2 + rb[0] * rb[1] + rb[1] ** 2) / 3 * (zb[1] - zb[0])
        # closed at the outer end by the cylinder down to the reference bottom plane z = −H/2 (used at the rim)
        closure = np.pi * rb[1] ** 2 * (zb[1] + H / 2)
        g_rho, g_theta = k["mid"]
        C = ca.vertcat(ca.dot(g_rho, g_rho), ca.dot(g_theta, g_theta), ca.dot(g_rho, g_theta))
        S = law.membrane_point_function()(C, a0, ca.sum1(qk) / LAYERS, Em, Ef, p)[1]  # q: the layers' mean
        return ca.Function("shell_element", [loc, ends, H, a0, Em, Ef, qk, p], [energy, volume, loaded, C, S, closure],
                           ["loc", "ends", "H", "a0", "Em", "Ef", "q", "p"],
                           ["energy", "volume", "loaded_volume", "C2", "S2", "closure"])

    @staticmethod
    @lru_cache(maxsize=1)
    def element_gradient() -> ca.Function:
        """∂(energy − pressure · loaded volume)/∂loc of one element, differentiated in SX: the
        residual maps it and scatters (fewer instructions than reverse mode through the
        mapped element)."""
        element = ShellRung.element()
        inputs = [ca.SX.sym(name, element.sparsity_in(i)) for i, name in enumerate(element.name_in())]
        pressure, rim = ca.SX.sym("pressure"), ca.SX.sym("rim")
        energy, _, loaded, _, _, closure = element(*inputs)
        gradient = ca.gradient(energy - pressure * (loaded + rim * closure), inputs[0])
        return ca.Function("shell_element_gradient", inputs + [pressure, rim], [gradient],
                           element.name_in() + ["pressure", "rim"], ["gradient"])

    @staticmethod
    @lru_cache(maxsize=1)
    def layer_fiber() -> ca.Function:
        """I4 = a0·C a0 of the element's layers: what drives their viscous states."""
        loc, ends, H, a0 = ca.SX.sym("loc", 8), ca.SX.sym("ends", 2), ca.SX.sym("H"), ca.SX.sym("a0", 2)
        a0_3d = ca.vertcat(a0, 0)
        I4 = [ca.dot(a0_3d, F.T @ F @ a0_3d) for F in _kinematics(loc, ends, H)["F"]]
        return ca.Function("shell_layer_fiber", [loc, ends, H, a0], [ca.vertcat(*I4)], ["loc", "ends", "H", "a0"], ["I4"])

    @cached_property
    def expressions(self) -> dict:
        """The shared symbols as MX (reduced/rung.py; q: LAYERS per element and family, layer by layer);
        Π, ∇Π, V, per element the mid-surface C2 and S2, per layer I4."""
        L = self.layout
        N = L.nodes
        e = self.symbols(ca.MX)
        rho = e["R"] * ca.DM(L.reference_radii(1.0))
        z, r, beta, psi = L.fields(e["x"], e["R"])
        psi = psi if L.twist else ca.MX.zeros(N + 1)
        local = ca.horzcat(*[ca.vertcat(z[k], r[k], beta[k], psi[k], z[k + 1], r[k + 1], beta[k + 1], psi[k + 1])
                             for k in range(N)])
        ends = ca.horzcat(*[ca.vertcat(rho[k], rho[k + 1]) for k in range(N)])
        scatter = ca.sparsify(ca.evalf(ca.jacobian(ca.vec(local), e["x"])))  # local = scatter x + supports
        families = [e["a0"]] if L.families == 1 else [ca.DM(d) for d in family_directions(L.families)]
        q_of = ca.reshape(e["q"], LAYERS, N * L.families)  # family f: columns f N … (f + 1) N − 1
        energies, stresses, I4, grads = [], [], [], []
        rim = ca.DM([[0.0] * (N - 1) + [1.0]])  # the last element ends at the rim
        for f, a0 in enumerate(families):  # the mean over the families (one family: the scene's a0)
            qf = q_of[:, f * N:(f + 1) * N]
            out = self.element().map(N)(local, ends, e["H"], a0, e["Em"], e["Ef"], qf, e["p"])
            energies.append(out[0])
            stresses.append(out[4])
            volume, loaded, C2, closure = out[1], out[2], out[3], out[5]  # kinematic: the same for every family
            I4.append(ca.reshape(self.layer_fiber().map(N)(local, ends, e["H"], a0), LAYERS * N, 1))
            gradients = self.element_gradient().map(N)(local, ends, e["H"], a0, e["Em"], e["Ef"], qf, e["p"],
                                                        e["pressure"], rim)
            grads.append(ca.mtimes(scatter.T, ca.vec(gradients)))  # ∇Π, assembled

        def mean(parts):  # one family: the expression itself, no extra operations in the generated code
            return parts[0] if len(parts) == 1 else sum(parts) / len(parts)

        energy, S2, grad = mean(energies), mean(stresses), mean(grads)
        # the pressure acts on the bottom face; its volume is closed at the rim down to the reference plane
        total = ca.sum2(energy) - e["pressure"] * (ca.sum2(loaded) + closure[N - 1])
        e.update(total=total, volume=ca.sum2(volume), C2=C2.T, S2=S2.T, I4=ca.vertcat(*I4), z=z,
                 psi=psi if L.twist else None, rho=rho, grad=grad)
        return e

    def output_expressions(self, e: dict | None = None):
        """Peak, volume, twist at ρ = R/10, smallest thickness stretch and smallest principal
        stress of the mid-surface over the element midpoints."""
        return nodal_outputs(self.layout, self.expressions if e is None else e)

    @cached_property
    def functions(self) -> dict:
        """The same Functions, names and inputs as MembraneRung.functions (without the BE step)."""
        e = self.expressions
        return compiled_functions("shell", e, self.output_expressions(e))
