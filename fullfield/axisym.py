"""Axisymmetric solid mode of the disc: a 2D (R, Z) mesh with the twist kept.

The motion is x = r(R, Z) e_r(Θ + φ(R, Z)) + z(R, Z) e_z: nodal unknowns are
u_r = r − R, u_z = z − Z and the twist angle φ. In the reference and current
cylindrical bases,

    F = [[r,R, 0, r,Z], [r φ,R, r/R, r φ,Z], [z,R, 0, z,Z]],

and the fibers of every axisymmetric architecture are constant in the
reference basis (a0 = cos α E_R + sin α E_Θ), so the same law
(contractile.law.solid_energy) applies unchanged. The element is the bilinear
quad with mean-dilatation F-bar (J̄ = ∫J dV / V with dV = 2πR dR dZ), the
analogue of the 3D element. F is not linear in the unknowns (r φ,R), so the
element residual and stiffness come from one CasADi AD kernel of the element
energy, small enough for whole-element AD (docs/fullfield.md). The pressure acts on
the bottom edge Z = 0 with n da = r (−z,R e_r + r,R e_z) dR dΘ.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
from skfem import MeshQuad

from contractile import law
from contractile.fibers import polar_angle_deg
from contractile.kernels import Kernel
from contractile.viscous import relaxed_log_viscous_stretch, update_log_viscous_stretch
from contractile.fullfield.mesh import SheetMesh
from contractile.fullfield.model import NORMAL, SparseAssembler

AXI_LEVELS = {"axi-coarse": (40, 4), "axi-medium": (80, 8), "axi-fine": (160, 16), "axi-paper": (320, 32)}  # ratio 2 in R and Z
RIM_GRADING = 4.0  # radial cells shrink geometrically toward the pinned rim, 4x smaller there
_G = 1 / np.sqrt(3)
GAUSS = [((1 - a) / 2, (1 - b) / 2) for b in (-_G, _G) for a in (-_G, _G)]  # on [0, 1]²
CORNERS = ((0, 0), (1, 0), (1, 1), (0, 1))


def axisymmetric_mesh(scene, level: str) -> SheetMesh:
    """nr × nz quads on [0, R] × [0, H], graded toward the rim; nodes layer by layer."""
    if level not in AXI_LEVELS:
        raise ValueError(f"axisymmetric mesh level must be one of {', '.join(AXI_LEVELS)}, got {level!r}")
    nr, nz = AXI_LEVELS[level]
    R, H = scene.geometry.radius_m, scene.geometry.thickness_m
    ratio = RIM_GRADING ** (-1.0 / (nr - 1))
    sizes = ratio ** np.arange(nr)
    r = np.concatenate([[0.0], np.cumsum(sizes) / sizes.sum()]) * R
    z = np.linspace(0.0, H, nz + 1)
    points = np.array([[ri, zk] for zk in z for ri in r])
    idx = np.arange((nr + 1) * (nz + 1)).reshape(nz + 1, nr + 1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    edges = np.stack([idx[0, :-1], idx[0, 1:]], axis=1)  # bottom edge, R increasing
    rim = idx[:, -1]
    return SheetMesh(MeshQuad(np.ascontiguousarray(points.T), np.ascontiguousarray(quads.T)), edges, rim, H, nz, level)


def _shape(s, t):
    N = [((1 - s) if cs == 0 else s) * ((1 - t) if ct == 0 else t) for cs, ct in CORNERS]
    dNs = [(-1 if cs == 0 else 1) * ((1 - t) if ct == 0 else t) for cs, ct in CORNERS]
    dNt = [((1 - s) if cs == 0 else s) * (-1 if ct == 0 else 1) for cs, ct in CORNERS]
    return N, dNs, dNt


def _point_kinematics(X, U, s, t):
    """F (cylindrical, 3x3), J and the volume weight 2πR det(∂X/∂(s,t)) at local (s, t)."""
    N, dNs, dNt = _shape(s, t)
    jac = ca.horzcat(sum(dNs[a] * X[a, :].T for a in range(4)), sum(dNt[a] * X[a, :].T for a in range(4)))
    inv = ca.inv(jac)
    grad = [ca.horzcat(dNs[a], dNt[a]) @ inv for a in range(4)]  # (∂/∂R, ∂/∂Z) of N_a
    R = sum(N[a] * X[a, 0] for a in range(4))
    g_r, g_z, g_phi = (sum(grad[a] * U[a, c] for a in range(4)) for c in range(3))
    r = R + sum(N[a] * U[a, 0] for a in range(4))
    F = ca.vertcat(ca.horzcat(1 + g_r[0], 0, g_r[1]), ca.horzcat(r * g_phi[0], r / R, r * g_phi[1]),
                   ca.horzcat(g_z[0], 0, 1 + g_z[1]))
    return F, ca.det(F), 2 * np.pi * R * ca.det(jac)


def _element_fbar(X, U):
    """F̄ at the four Gauss points, their weights w (Σ w = element volume) and J̄."""
    kin = [_point_kinematics(X, U, s, t) for s, t in GAUSS]
    w = [k[2] / 4 for k in kin]
    Jbar = sum(k[1] * wk for k, wk in zip(kin, w)) / sum(w)
    return [(Jbar / k[1]) ** (1 / 3) * k[0] for k in kin], w, Jbar


def _symbols():
    s = law.point_symbols()
    X, u, q = ca.SX.sym("X", 8), ca.SX.sym("u", 12), ca.SX.sym("q", 4)
    return X, u, q, s


@lru_cache(maxsize=None)
def element_kernel() -> Kernel:
    """X (8: nodes' R, Z), u (12: nodes' u_r, u_z, φ), a0, N, q (4), h, Em, Ef, p
    -> residual (12), stiffness (144, row-major), energy; consistent with q(F̄)."""
    X, u, q, s = _symbols()
    Xm, U = ca.reshape(X, 2, 4).T, ca.reshape(u, 3, 4).T
    Fbs, w, _ = _element_fbar(Xm, U)
    W, r_visc = 0, []
    for k, Fb in enumerate(Fbs):
        W += w[k] * law.solid_energy(Fb, s["a0"], s["N"], q[k], s["Em"], s["Ef"], s["p"])
        r_visc.append(q[k] - s["h"] * law.viscous_rate(ca.dot(s["a0"], (Fb.T @ Fb) @ s["a0"]), q[k]))
    R = ca.gradient(W, u)
    rv = ca.vertcat(*r_visc)
    dq_du = -ca.jacobian(rv, u) / ca.repmat(ca.diag(ca.jacobian(rv, q)), 1, 12)
    K = ca.jacobian(R, u) + ca.jacobian(R, q) @ dq_du
    f = ca.Function("contractile_axisym_element", [X, u, s["a0"], s["N"], q, s["h"], s["Em"], s["Ef"], s["p"]],
                    [ca.densify(R), ca.densify(ca.reshape(K.T, 144, 1)), W], {"cse": True})
    return Kernel(f)


@lru_cache(maxsize=None)
def fbar_kernel() -> Kernel:
    """X, u -> F̄ (4 x 9, row-major per Gauss point) and the Gauss weights (4)."""
    X, u, _, _ = _symbols()
    Fbs, w, _ = _element_fbar(ca.reshape(X, 2, 4).T, ca.reshape(u, 3, 4).T)
    F = ca.vertcat(*[ca.reshape(Fb.T, 9, 1) for Fb in Fbs])
    return Kernel(ca.Function("contractile_axisym_fbar", [X, u], [ca.densify(F), ca.vertcat(*w)]))


@lru_cache(maxsize=None)
def mid_plane_kernel() -> Kernel:
    """X, u -> F̄ (2 x 9) at the element's mid-plane t = 1/2, s = 1/2 ± 1/(2√3), with the element's J̄."""
    X, u, _, _ = _symbols()
    Xm, U = ca.reshape(X, 2, 4).T, ca.reshape(u, 3, 4).T
    _, _, Jbar = _element_fbar(Xm, U)
    out = []
    for s in ((1 - _G) / 2, (1 + _G) / 2):
        F, J, _ = _point_kinematics(Xm, U, s, 0.5)
        out.append(ca.reshape(((Jbar / J) ** (1 / 3) * F).T, 9, 1))
    return Kernel(ca.Function("contractile_axisym_mid", [X, u], [ca.densify(ca.vertcat(*out))]))


@lru_cache(maxsize=None)
def edge_load_kernel() -> Kernel:
    """Unit follower pressure on a bottom edge: x (4: nodes' r, z) -> f (4: on u_r, u_z), df/dx (16).
    f_a = 2π ∫ N_a r (−z,R, r,R) dR, 2-point Gauss."""
    x = ca.SX.sym("x", 4)
    r0, z0, r1, z1 = x[0], x[1], x[2], x[3]
    f = ca.SX.zeros(4)
    for s in ((1 - _G) / 2, (1 + _G) / 2):
        N = (1 - s, s)
        r = N[0] * r0 + N[1] * r1
        dr, dz = r1 - r0, z1 - z0  # derivatives along the edge parameter (dR cancels)
        for a in range(2):
            f[2 * a] += 0.5 * 2 * np.pi * N[a] * r * (-dz)
            f[2 * a + 1] += 0.5 * 2 * np.pi * N[a] * r * dr
    return Kernel(ca.Function("contractile_axisym_edge", [x], [ca.densify(f), ca.densify(ca.reshape(ca.jacobian(f, x).T, 16, 1))]))


class AxisymmetricSheet:
    """The disc as an axisymmetric solid, with SolidSheet's interface."""

    n_qp = 4
    symmetric_tangent = False  # not used: these systems are small (the 3D sheet's is, fullfield/model.py)

    def __init__(self, scene, sheet: SheetMesh, relaxed: bool):
        if not scene.is_axisymmetric:
            raise ValueError(f"scene {scene.name!r} is not axisymmetric (fibers {scene.fibers.architecture!r}, "
                             f"zones {[z.region for z in scene.zones]}): use a 3D mesh level")
        self.scene, self.sheet, self.relaxed = scene, sheet, relaxed
        self.material = scene.material
        self._params = {flag: self.material.law_vector(scene.load.field_mode, relaxed=flag) for flag in (False, True)}
        alpha = np.radians(polar_angle_deg(scene.fibers.architecture, scene.fibers.angle_deg))
        self.a0 = np.zeros(3) if scene.fibers.architecture == "isotropic" else np.array([np.cos(alpha), np.sin(alpha), 0.0])
        zone = scene.zones[0] if scene.zones else None
        self.matrix_field = zone.matrix_field_V_per_m if zone else 0.0
        self.fiber_field = zone.fiber_field_V_per_m if zone else 0.0
        self.X = sheet.mesh.p.T.copy()  # (R, Z)
        quads = sheet.mesh.t.T
        self.n_el, self.n_nodes = quads.shape[0], self.X.shape[0]
        self.X_e = self.X[quads].reshape(-1, 8)
        self.element_dofs = (3 * quads[:, :, None] + np.arange(3)).reshape(-1, 12)
        self.edges = sheet.bottom_faces
        self.edge_dofs = (3 * self.edges[:, :, None] + np.arange(2)).reshape(-1, 4)
        free = np.ones(3 * self.n_nodes, dtype=bool)
        free[(3 * sheet.pinned_nodes[:, None] + np.arange(3)).ravel()] = False
        free[3 * np.nonzero(self.X[:, 0] == 0.0)[0]] = False  # u_r = 0 on the axis
        self.free = free
        self.assembler = SparseAssembler([self.element_dofs, self.edge_dofs], free)

    @property
    def params(self) -> np.ndarray:
        return self._params[self.relaxed]

    @property
    def n_free(self) -> int:
        return self.assembler.n

    def viscous(self, relaxed: bool) -> bool:
        return self.material.has_viscous_branch and not relaxed

    def full(self, u_free, u_pinned=None) -> np.ndarray:
        u = np.zeros(3 * self.n_nodes) if u_pinned is None else np.array(u_pinned, dtype=float)
        u[self.free] = u_free
        return u

    def fbar(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F̄ (e, 4, 3, 3) and Gauss weights (e, 4) [m³]."""
        F, w = fbar_kernel()(self.X_e, u.reshape(-1)[self.element_dofs])
        return F.reshape(-1, 4, 3, 3), w

    def fiber_invariant(self, u: np.ndarray) -> np.ndarray:
        a = np.einsum("eqiI,I->eqi", self.fbar(u)[0], self.a0)
        return np.einsum("eqi,eqi->eq", a, a)

    def relaxed_log_stretch(self, u: np.ndarray) -> np.ndarray:
        return relaxed_log_viscous_stretch(self.fiber_invariant(u))

    def evaluate(self, u_free, q_n, h, pressure, field_scale, need_tangent=True, u_pinned=None, relaxed=None):
        relaxed = self.relaxed if relaxed is None else relaxed
        u = self.full(u_free, u_pinned)
        F, _ = self.fbar(u)
        with np.errstate(invalid="ignore"):  # an inverted trial state gives NaN: caught just below
            J = np.linalg.det(F)
        if not np.all(np.isfinite(J)) or np.any(J <= 0):
            raise FloatingPointError("an element turned inside out (J <= 0)")
        q = q_n
        if self.viscous(relaxed) and h > 0.0:
            q = update_log_viscous_stretch(self.fiber_invariant(u), q_n, h)
        R_e, K_e, _ = element_kernel()(self.X_e, u[self.element_dofs], self.a0, NORMAL, q, h if self.viscous(relaxed) else 0.0,
                                       field_scale * self.matrix_field, field_scale * self.fiber_field, self._params[relaxed])
        x_edges = (self.X + u.reshape(-1, 3)[:, :2])[self.edges].reshape(-1, 4)
        f, df = edge_load_kernel()(x_edges)
        R = self.assembler.vector([R_e, -pressure * f])
        K = self.assembler.matrix([K_e.reshape(-1, 12, 12), -pressure * df.reshape(-1, 4, 4)]) if need_tangent else None
        return R, K, q

    def pressure_load_norm(self, pressure: float) -> float:
        f, _ = edge_load_kernel()(self.X[self.edges].reshape(-1, 4))
        return float(np.abs(self.assembler.vector([np.zeros((self.n_el, 12)), pressure * f])).max())
