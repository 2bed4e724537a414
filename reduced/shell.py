"""The shell rung: the membrane plus bending, with finite rotations (Kirchhoff–Love).

The mid-surface is x(ρ, Θ) = r(ρ) e_r(Θ + ψ(ρ)) + z(ρ) e_z as in the membrane
rung, and the material line normal to it stays normal, stretched by λ3 = 1/sqrt(det a).
The layer at reference height ζ ∈ [−H/2, H/2] then has the in-plane metric

    C(ζ) = a − 2 ζ' b + ζ'² b a⁻¹ b,   ζ' = λ3 ζ,

with a the mid-surface metric (C_ρρ = r'² + r²ψ'² + z'², C_θθ = (r/ρ)²,
C_ρθ = r²ψ'/ρ) and b its second fundamental form, exact for any rotation
(n = (−z' e_r + r' e_z)/L, L = sqrt(r'² + z'²)):

    b_ρρ = (r' z'' − z' (r'' − r ψ'²)) / L,  b_ρθ = r z' ψ' / (L ρ),  b_θθ = r z' / (L ρ²).

The energy per reference area is ∫ W(C(ζ)) dζ over the thickness (3 Gauss
points), with W the law's incompressible membrane energy in every layer, so
the bending stiffness comes from the law (μH³/3 at small strain, since the
plane-stress incompressible modulus is 4μ). r and z are Hermite cubics
(nodal values and slopes: curvature needs C¹), ψ is linear; 4 Gauss points
per element. Rim: r = R, z = 0 and, by default, z' = 0: MODEL.md §6 fixes the
whole lateral face of the sheet, which then cannot rotate (clamped; a pinned
rim, rotation free, is a layout option). Centre: r = 0, z' = 0. The
pressure does work on the volume under the bottom face (λ3 H/2 below the
mid-surface along the normal), the volume output is the mid-surface's.
One viscous state q per element, driven by the mid-surface I4 at the element
midpoint and acting in every layer: the bending part of the fiber strain
relaxes with the membrane part (a decision: docs/reduced.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from contractile import law
from contractile.kernels import compiled
from contractile.quantities import TWIST_RADIUS_FRACTION, hencky_centre_deflection
from reduced.membrane import smallest_principal

ALONG = np.polynomial.legendre.leggauss(4)  # on [−1, 1]
THROUGH = np.polynomial.legendre.leggauss(3)


def _hermite(s, h):
    """Cubic Hermite shape functions on [0, 1] (values, ρ-derivatives, second ρ-derivatives)
    for (f_k, f'_k, f_{k+1}, f'_{k+1}) on an element of length h."""
    N = [1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, h * (-s**2 + s**3)]
    dN = [(-6 * s + 6 * s**2) / h, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / h, -2 * s + 3 * s**2]
    d2N = [(-6 + 12 * s) / h**2, (-4 + 6 * s) / h, (6 - 12 * s) / h**2, (-2 + 6 * s) / h]
    return N, dN, d2N


_S = ca.SX.sym("s")  # the element coordinate, symbolic where a ρ-derivative of a derived field is needed


def _bottom_face(z, dz, r, dr, dpsi, ends, H):
    """r_b and dz_b/dρ of the bottom face x_b = x − (λ3 H/2) n, as SX in _S: the pressure
    does work on the volume under it, V_b = −∫ π r_b² z_b' dρ (MODEL.md §6: the
    pressure acts on the bottom face), a few per cent less than under the
    mid-surface on a dome as curved as the paper's (H κ ≈ 0.05)."""
    h = ends[1] - ends[0]
    Nf, dN, _ = _hermite(_S, h)
    rr, r1, z0, z1 = (_interpolate(f, df, 0, B) for f, df, B in ((r, dr, Nf), (r, dr, dN), (z, dz, Nf), (z, dz, dN)))
    a = _metric(rr, r1, z1, dpsi, ends[0] + _S * h)
    half = H / (2 * ca.sqrt(ca.det(a))) / ca.sqrt(r1**2 + z1**2)  # λ3 H/2 over |x_ρ| (n = (−z', r')/L)
    r_b, z_b = rr + half * z1, z0 - half * r1
    return r_b, ca.jacobian(z_b, _S) / h


def _metric(r, dr, dz, dpsi, rho):
    """The mid-surface metric a in the reference basis (E_ρ, E_Θ)."""
    return ca.vertcat(ca.horzcat(dr**2 + r**2 * dpsi**2 + dz**2, r**2 * dpsi / rho),
                      ca.horzcat(r**2 * dpsi / rho, (r / rho) ** 2))


def _interpolate(f, df, k, B):
    """Σ of the Hermite functions B times (f_k, f'_k, f_{k+1}, f'_{k+1})."""
    return B[0] * f[k] + B[1] * df[k] + B[2] * f[k + 1] + B[3] * df[k + 1]


@dataclass(frozen=True)
class ShellLayout:
    """Unknowns x = (z_0…z_{N−1}, z'_1…z'_M, r_1…r_{N−1}, r'_0…r'_N, ψ_0…ψ_{N−1} (twist only)),
    M = N − 1 with a clamped rim (z'(R) = 0), N with a pinned one."""

    nodes: int  # N elements, N + 1 nodes
    twist: bool
    grading: float = 1.0
    clamped: bool = True  # MODEL.md §6 fixes the whole lateral face r = R: it cannot rotate

    @property
    def slopes(self) -> int:
        """How many z' are free (z'_0 = 0 at the centre; z'_N = 0 when clamped)."""
        return self.nodes - 1 if self.clamped else self.nodes

    def reference_radii(self, radius: float) -> np.ndarray:
        return radius * (np.arange(self.nodes + 1) / self.nodes) ** self.grading

    @property
    def size(self) -> int:
        return 3 * self.nodes + self.slopes + (self.nodes if self.twist else 0)

    def fields(self, x, radius):
        """Nodal (z, z', r, r', ψ), each N + 1 long, with the supports filled in."""
        N = self.nodes
        symbolic = isinstance(x, (ca.SX, ca.MX))
        zero = ca.DM.zeros(1) if symbolic else np.zeros(1)

        def cat(parts):
            return ca.vertcat(*parts) if symbolic else np.concatenate(parts)

        M = N + self.slopes
        z = cat([x[:N], zero])
        dz = cat([zero, x[N:M]] + ([zero] if self.clamped else []))
        r = cat([zero, x[M:M + N - 1], zero + radius])
        dr = x[M + N - 1:M + 2 * N]
        psi = cat([x[M + 2 * N:M + 3 * N], zero]) if self.twist else None
        return z, dz, r, dr, psi

    def initial_guess(self, data, pressure: float) -> np.ndarray:
        """Hencky's paraboloid with its slopes, r = ρ, ψ = 0."""
        N, R = self.nodes, data.radius
        rho = self.reference_radii(R)
        w0 = hencky_centre_deflection(pressure, R, data.thickness, data.params[0])
        M = N + self.slopes
        x = np.zeros(self.size)
        x[:N] = w0 * (1 - (rho[:N] / R) ** 2)
        x[N:M] = -2 * w0 * rho[1:self.slopes + 1] / R**2
        x[M:M + N - 1] = rho[1:N]
        x[M + N - 1:M + 2 * N] = 1.0
        return x

    def stage_order(self, viscous: bool) -> np.ndarray:
        """(x, q) indices node by node: z_i, z'_i, r_i, r'_i, ψ_i, q_i (a banded Jacobian)."""
        N, M, order = self.nodes, self.nodes + self.slopes, []
        for i in range(N + 1):
            if i < N:
                order.append(i)
            if 0 < i <= self.slopes:
                order.append(N + i - 1)
            if 0 < i < N:
                order.append(M + i - 1)
            order.append(M + N - 1 + i)
            if self.twist and i < N:
                order.append(M + 2 * N + i)
            if viscous and i < N:
                order.append(self.size + i)
        return np.array(order)

    @property
    def is_position(self) -> np.ndarray:
        """z and r are lengths; the slopes and ψ are not."""
        N, M, mask = self.nodes, self.nodes + self.slopes, np.zeros(self.size, dtype=bool)
        mask[:N] = True
        mask[M:M + N - 1] = True
        return mask

    def area_weights(self) -> np.ndarray:
        """Nodal area fractions for values; for slopes, the same times (h/R)²/10 (a lumped
        Hermite mass: a slope moves the surface by about h/√10 over its element)."""
        rho, N = self.reference_radii(1.0), self.nodes
        node, span = np.zeros(N + 1), np.zeros(N + 1)
        for k in range(N):
            a, b = rho[k], rho[k + 1]
            node[k] += (b - a) * (2 * a + b) / 3
            node[k + 1] += (b - a) * (a + 2 * b) / 3
            span[k] = max(span[k], b - a)
            span[k + 1] = max(span[k + 1], b - a)
        slope = node * span**2 / 10
        parts = [node[:N], slope[1:self.slopes + 1], node[1:N], slope]
        return np.concatenate(parts + ([node[:N]] if self.twist else []))

    def profile(self, x, radius: float) -> dict:
        z, _, r, _, psi = self.fields(np.asarray(x, dtype=float), radius)
        return {"rho": self.reference_radii(radius), "r": r, "z": z,
                "psi": psi if psi is not None else np.zeros(self.nodes + 1)}


class ShellRung:
    """Residual and tangent of the shell rung (build it with ShellRung.of(layout))."""

    def __init__(self, layout: ShellLayout):
        self.layout = layout

    @staticmethod
    @lru_cache(maxsize=16)
    def of(layout: ShellLayout) -> "ShellRung":
        return ShellRung(layout)

    @staticmethod
    @lru_cache(maxsize=1)
    def element() -> ca.Function:
        """One element's energy without the pressure term [J], its volume term [m³], the
        mid-surface C2 and S2 at its 4 Gauss points (12 each) and the midpoint I4, from
        its local unknowns (z, z', r, r', ψ at both nodes), ρ at both ends, H, a0, Em,
        Ef, q and p. An SX Function, mapped over the elements (MX), so that the
        generated code holds one element, not N copies."""
        loc, ends = ca.SX.sym("loc", 10), ca.SX.sym("ends", 2)
        H, a0, Em, Ef, qk, p = (ca.SX.sym("H"), ca.SX.sym("a0", 2), ca.SX.sym("Em"), ca.SX.sym("Ef"), ca.SX.sym("q"),
                                ca.SX.sym("p", 7))
        z, dz, r, dr, psi = ([loc[i], loc[5 + i]] for i in range(5))
        h = ends[1] - ends[0]
        dpsi = (psi[1] - psi[0]) / h
        S2_of = law.membrane_point_function()
        bottom_r, bottom_dz = _bottom_face(z, dz, r, dr, dpsi, ends, H)
        energy, volume, loaded, metrics, stresses = 0, 0, 0, [], []
        for s_hat, w_g in zip(*ALONG):
            s = (s_hat + 1) / 2
            Nf, dN, d2N = _hermite(s, h)
            rr, r1, r2 = (_interpolate(r, dr, 0, B) for B in (Nf, dN, d2N))
            z1, z2 = (_interpolate(z, dz, 0, B) for B in (dN, d2N))
            rg = ends[0] + s * h
            a = _metric(rr, r1, z1, dpsi, rg)
            length = ca.sqrt(r1**2 + z1**2)
            b = ca.vertcat(ca.horzcat((r1 * z2 - z1 * (r2 - rr * dpsi**2)) / length, rr * z1 * dpsi / (length * rg)),
                           ca.horzcat(rr * z1 * dpsi / (length * rg), rr * z1 / (length * rg**2)))
            stretch3 = 1 / ca.sqrt(ca.det(a))
            bab = b @ ca.solve(a, b)
            layers = 0
            for t_hat, w_t in zip(*THROUGH):
                zeta = stretch3 * H * t_hat / 2
                layers += w_t / 2 * law.membrane_energy(a - 2 * zeta * b + zeta**2 * bab, a0, qk, Em, Ef, p)
            energy += w_g * h / 2 * 2 * np.pi * rg * H * layers
            volume += w_g * h / 2 * (-np.pi * rr**2 * z1)
            loaded += w_g * h / 2 * (-np.pi * ca.substitute(bottom_r**2 * bottom_dz, _S, s))
            C = ca.vertcat(a[0, 0], a[1, 1], a[0, 1])
            metrics.append(C)
            stresses.append(S2_of(C, a0, qk, Em, Ef, p)[1])
        return ca.Function("shell_element", [loc, ends, H, a0, Em, Ef, qk, p],
                           [energy, volume, loaded, ca.vertcat(*metrics), ca.vertcat(*stresses)],
                           ["loc", "ends", "H", "a0", "Em", "Ef", "q", "p"],
                           ["energy", "volume", "loaded_volume", "C2", "S2"])

    @staticmethod
    @lru_cache(maxsize=1)
    def midpoint_fiber() -> ca.Function:
        """I4 of the mid-surface at the element midpoint: the viscous branch's stretch."""
        loc, ends, a0 = ca.SX.sym("loc", 10), ca.SX.sym("ends", 2), ca.SX.sym("a0", 2)
        z, dz, r, dr, psi = ([loc[i], loc[5 + i]] for i in range(5))
        h = ends[1] - ends[0]
        Nf, dN, _ = _hermite(0.5, h)
        a = _metric(_interpolate(r, dr, 0, Nf), _interpolate(r, dr, 0, dN), _interpolate(z, dz, 0, dN),
                    (psi[1] - psi[0]) / h, ends[0] + h / 2)
        return ca.Function("shell_midpoint_fiber", [loc, ends, a0], [ca.dot(a0, a @ a0)], ["loc", "ends", "a0"], ["I4"])

    @cached_property
    def expressions(self) -> dict:
        """The membrane rung's names (as MX): x, R, H, pressure, a0, Em, Ef, q (N), p (7);
        Π, ∇Π, V, per Gauss point the mid-surface C2 and S2, per element the midpoint I4."""
        L = self.layout
        N = L.nodes
        e = {"x": ca.MX.sym("x", L.size), "R": ca.MX.sym("R"), "H": ca.MX.sym("H"), "pressure": ca.MX.sym("pressure"),
             "a0": ca.MX.sym("a0", 2), "Em": ca.MX.sym("Em"), "Ef": ca.MX.sym("Ef"), "q": ca.MX.sym("q", N),
             "p": ca.MX.sym("p", 7)}
        rho = e["R"] * ca.DM((np.arange(N + 1) / N) ** L.grading)
        z, dz, r, dr, psi = L.fields(e["x"], e["R"])
        psi = psi if L.twist else ca.MX.zeros(N + 1)
        local = ca.horzcat(*[ca.vertcat(z[k], dz[k], r[k], dr[k], psi[k], z[k + 1], dz[k + 1], r[k + 1], dr[k + 1],
                                        psi[k + 1]) for k in range(N)])
        ends = ca.horzcat(*[ca.vertcat(rho[k], rho[k + 1]) for k in range(N)])
        energy, volume, loaded, C2, S2 = self.element().map(N)(local, ends, e["H"], e["a0"], e["Em"], e["Ef"], e["q"].T,
                                                               e["p"])
        I4 = self.midpoint_fiber().map(N)(local, ends, e["a0"])
        total = ca.sum2(energy) - e["pressure"] * ca.sum2(loaded)  # the pressure acts on the bottom face
        e.update(total=total, volume=ca.sum2(volume), C2=ca.reshape(C2, 3, 4 * N).T, S2=ca.reshape(S2, 3, 4 * N).T,
                 I4=I4.T, z=z, psi=psi if L.twist else None, rho=rho)
        e["grad"] = ca.gradient(total, e["x"])
        return e

    def output_expressions(self, e: dict | None = None):
        """Peak, volume, twist at ρ = R/10, smallest thickness stretch and smallest principal
        stress of the mid-surface over the Gauss points."""
        e = self.expressions if e is None else e
        C, S = e["C2"], e["S2"]
        nodes = self.layout.reference_radii(1.0)
        k = int(np.searchsorted(nodes, TWIST_RADIUS_FRACTION)) - 1
        w = (TWIST_RADIUS_FRACTION - nodes[k]) / (nodes[k + 1] - nodes[k])
        twist = (1 - w) * e["psi"][k] + w * e["psi"][k + 1] if self.layout.twist else ca.MX(0)
        det = C[:, 0] * C[:, 1] - C[:, 2] ** 2
        return ca.vertcat(e["z"][0], e["volume"], twist, ca.mmin(1 / ca.sqrt(det)), ca.mmin(smallest_principal(C, S)))

    @cached_property
    def functions(self) -> dict:
        """The same Functions, names and inputs as MembraneRung.functions (without the BE step)."""
        e = self.expressions
        x, q, grad = e["x"], e["q"], e["grad"]
        inputs = [x, e["R"], e["H"], e["pressure"], e["a0"], e["Em"], e["Ef"], q, e["p"]]
        names = ["x", "R", "H", "pressure", "a0", "Em", "Ef", "q", "p"]
        return {name: compiled(f) for name, f in {
            "fiber_invariant": ca.Function("shell_fiber_invariant", [x, e["R"], e["a0"]], [e["I4"]], ["x", "R", "a0"], ["I4"]),
            "energy": ca.Function("shell_energy", inputs, [e["total"]], names, ["energy"]),
            "residual": ca.Function("shell_residual", inputs, [grad], names, ["residual"]),
            "jacobian": ca.Function("shell_jacobian", inputs, [ca.jacobian(grad, x)], names, ["jacobian"]),
            "outputs": ca.Function("shell_outputs", inputs, [self.output_expressions(e)], names, ["y"]),
        }.items()}
