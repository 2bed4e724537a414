"""The sheet rung: the 1D shell's Reissner–Mindlin kinematics on a triangle mesh of the mid-plane.

Each node carries its displacement u (3) and a director d = (a, b, 1)/√(1 + a² + b²)
(two unknowns a, b; a = b = 0 is the reference normal). Linear triangles (P1),
one point per element (the centroid), as the 1D shell has one point per
element along ρ. At the centroid, with G = ∂x/∂X (3×2) and D = ∂d/∂X (3×2)
constant over the element, the layer at reference height ζ ∈ [−H/2, H/2] sits
at x + ζ λ3 d and has

    F = [G + ζ λ3 D,  d / det(G + ζ λ3 D, d)],   det F = 1,   λ3 = 1/det(G, d),

the law's solid energy of such a point (contractile.law.isochoric_energy) is
stretching, bending (D) and transverse shear (Gᵀd ≠ 0) in one formula, two
Gauss points through the thickness: the 1D shell's element, written in
Cartesian reference coordinates. The director field is the nodal d_i
interpolated linearly and normalized: at the centroid d = v/|v| with v the mean
of the d_i, and D = (I − d dᵀ) ∂v/∂X / |v|. The linear triangle locks in shear (its centroid's Gᵀd
cannot vanish under a quadratic deflection), so G's component along d is
replaced by MITC3's tied shear (_tied_shear), which leaves λ3 and the in-plane
part of G as they are. The centroid does not see the tied field's rotational
part c, so the energy the three-point rule gives it at small strain is added
(_rotational_shear_energy); docs/theory.md §9.3 says why this element.

The follower pressure acts on the bottom face, the triangle through the nodes
x_i − λ3 H/2 d_i: its force p n a / 3 on each corner (exact for a flat
triangle), carried to the element's unknowns by the Jacobian of those corners.
The load has no potential where the sheet has a free edge (the rectangle's
long sides), so the residual is written as forces and its Jacobian, by CasADi
AD, is the exact (slightly unsymmetric) tangent.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.sparse import coo_matrix

from contractile import law
from contractile.fibers import scene_fiber_directions
from contractile.kernels import Kernel
from contractile.reduced.membrane import smallest_principal
from contractile.reduced.sheet_mesh import SheetMesh, circle_mesh, rectangle_mesh
from contractile.regions import region_mask

THROUGH = np.polynomial.legendre.leggauss(2)  # the 1D shell's two layers through the thickness
LAYERS = len(THROUGH[0])
PLANE_POINTS = ((1 / 6, 1 / 6), (2 / 3, 1 / 6), (1 / 6, 2 / 3))  # (ξ, η) of the three-point rule
NODE_DOFS = 5  # u_x, u_y, u_z, a, b
SYMMETRY_DOFS = {"x_axis": (1, 4), "y_axis": (0, 3)}  # held on y = 0: u_y and b; on x = 0: u_x and a


def _director(a, b):
    return ca.vertcat(a, b, 1) / ca.sqrt(1 + a**2 + b**2)


def _tied_shear(x, ab):
    """The covariant transverse shears (e_ξ, e_η) at the centroid, and the field's rotational part c,
    from MITC3's tying: each edge's
    e = (x_j − x_i)·d at its midpoint, the field e_ξ = e_12 + c η, e_η = e_13 − c ξ with
    c = e_13 − e_12 − e_23 (Lee & Bathe 2004). Exact for the chord of a quadratic deflection,
    which the centroid's own G·d is not: the linear triangle's shear locking."""
    def edge(i, j):  # the director field at the edge's midpoint
        v = _director(ab[i][0], ab[i][1]) + _director(ab[j][0], ab[j][1])
        return ca.dot(x[j] - x[i], v / ca.norm_2(v))

    e12, e13, e23 = edge(0, 1), edge(0, 2), edge(1, 2)
    c = e13 - e12 - e23
    return ca.vertcat(e12 + c / 3, e13 - c / 3), c


def _element_kinematics(loc, X, H):
    """Current corners x_i, nodal directors d_i, centroid G, d, D, the mid-surface λ3, each layer's F
    and the tied shear's rotational part c."""
    u = [loc[5 * i:5 * i + 3] for i in range(3)]
    ab = [loc[5 * i + 3:5 * i + 5] for i in range(3)]
    ref = [ca.vertcat(X[2 * i], X[2 * i + 1], 0) for i in range(3)]
    x = [ref[i] + u[i] for i in range(3)]
    Dm = ca.horzcat(ref[1][:2] - ref[0][:2], ref[2][:2] - ref[0][:2])
    inverse = ca.inv(Dm)
    G = ca.horzcat(x[1] - x[0], x[2] - x[0]) @ inverse
    d_nodes = [_director(v[0], v[1]) for v in ab]
    mean = (d_nodes[0] + d_nodes[1] + d_nodes[2]) / 3
    length = ca.norm_2(mean)
    d = mean / length  # the director field: the nodal d_i interpolated linearly, normalized
    D = (ca.SX.eye(3) - d @ d.T) @ ca.horzcat(d_nodes[1] - d_nodes[0], d_nodes[2] - d_nodes[0]) @ inverse / length
    covariant, rotational = _tied_shear(x, ab)
    G = G + d @ (ca.solve(Dm.T, covariant) - G.T @ d).T  # the transverse shear of MITC3's tying
    stretch3 = 1 / ca.det(ca.horzcat(G, d))
    F = []
    for t_hat in THROUGH[0]:
        Gt = G + stretch3 * H * t_hat / 2 * D
        F.append(ca.horzcat(Gt, d / ca.det(ca.horzcat(Gt, d))))
    area = ca.det(Dm) / 2
    return {"x": x, "d_nodes": d_nodes, "G": G, "d": d, "stretch3": stretch3, "F": F, "area": area,
            "Dm": Dm, "rotational": rotational}


def _rotational_shear_energy(k, H, mu):
    """What the three-point rule adds to the centroid's energy through MITC3's rotational part c at
    small strain: (A H μ / 2) · ⅓ Σ_k |Dm⁻ᵀ c (η_k − ⅓, ⅓ − ξ_k)|² over PLANE_POINTS. The centroid
    sees the tied field's mean only, so without it one motion of the three directors is free."""
    offsets = [ca.solve(k["Dm"].T, ca.vertcat(eta - 1 / 3, 1 / 3 - xi)) for xi, eta in PLANE_POINTS]
    spread = sum(ca.dot(o, o) for o in offsets) / len(PLANE_POINTS)
    return k["area"] * H * mu / 2 * spread * k["rotational"] ** 2


def element_symbols() -> list:
    """element_function's inputs: loc (15), X (6), H, a0 (2), Em, Ef, q (one per layer), p (7), pressure."""
    return [ca.SX.sym("loc", 15), ca.SX.sym("X", 6), ca.SX.sym("H"), ca.SX.sym("a0", 2), ca.SX.sym("Em"),
            ca.SX.sym("Ef"), ca.SX.sym("q", LAYERS), ca.SX.sym("p", len(law.PARAMETER_NAMES)), ca.SX.sym("pressure")]


def energy_and_load(loc, X, H, a0, Em, Ef, q, p, pressure):
    """The element's energy E (the layers' law energy) and the follower pressure's generalized force
    on loc (its residual is ∂E/∂loc − load), and its kinematics with the bottom face's corners (9)."""
    k = _element_kinematics(loc, X, H)
    a0_3d, normal = ca.vertcat(a0, 0), ca.DM([0, 0, 1])
    energy = k["area"] * H * sum(w / 2 * law.isochoric_energy(F, a0_3d, normal, q[t], Em, Ef, p)
                                 for t, (F, w) in enumerate(zip(k["F"], THROUGH[1])))
    energy = energy + _rotational_shear_energy(k, H, p[0])
    half = k["stretch3"] * H / 2
    bottom = [k["x"][i] - half * k["d_nodes"][i] for i in range(3)]
    force = pressure * ca.cross(bottom[1] - bottom[0], bottom[2] - bottom[0]) / 6  # p n a / 3 per corner
    load = ca.jacobian(ca.vertcat(*bottom), loc).T @ ca.vertcat(force, force, force)
    return energy, load, {**k, "bottom": ca.vertcat(*bottom)}


@lru_cache(maxsize=1)
def element_function() -> ca.Function:
    """One element from its local unknowns loc (15: u, a, b per corner), reference corners X (6), H,
    a0 (2), Em, Ef, q (one per layer), p (7) and the pressure: energy, residual r = ∂E/∂loc − f_p,
    its Jacobian ∂r/∂loc (225, column-major), the volume under its mid-surface, the mid-surface
    C2 and S2 (3 each), the layers' I4 and the centroid's λ3."""
    loc, X, H, a0, Em, Ef, q, p, pressure = element_symbols()
    energy, load, k = energy_and_load(loc, X, H, a0, Em, Ef, q, p, pressure)
    a0_3d = ca.vertcat(a0, 0)
    residual = ca.gradient(energy, loc) - load
    x = k["x"]
    projected = ((x[1][0] - x[0][0]) * (x[2][1] - x[0][1]) - (x[1][1] - x[0][1]) * (x[2][0] - x[0][0])) / 2
    volume = (x[0][2] + x[1][2] + x[2][2]) / 3 * projected
    g1, g2 = k["G"][:, 0], k["G"][:, 1]
    C = ca.vertcat(ca.dot(g1, g1), ca.dot(g2, g2), ca.dot(g1, g2))
    S = law.membrane_point_function()(C, a0, ca.sum1(q) / LAYERS, Em, Ef, p)[1]
    I4 = ca.vertcat(*[ca.dot(a0_3d, F.T @ F @ a0_3d) for F in k["F"]])
    jacobian = ca.reshape(ca.densify(ca.jacobian(residual, loc)), 225, 1)
    return ca.Function("sheet_element", [loc, X, H, a0, Em, Ef, q, p, pressure],
                       [energy, residual, jacobian, volume, C, S, I4, k["stretch3"]],
                       ["loc", "X", "H", "a0", "Em", "Ef", "q", "p", "pressure"],
                       ["energy", "residual", "jacobian", "volume", "C2", "S2", "I4", "stretch3"])


@lru_cache(maxsize=1)
def element_kernel() -> Kernel:
    """element_function compiled and looped over the elements (contractile.kernels)."""
    return Kernel(element_function())


VISCOUS_ITERATIONS = 8  # Newton on each layer's backward-Euler update, unrolled: converged to round-off for h ≤ 1


@lru_cache(maxsize=1)
def step_function() -> ca.Function:
    """One backward-Euler step of the viscous branch, condensed per element: each layer's q solves
    q − q_n − h·rate(I4(loc), q) = 0 (contractile.law.viscous_rate, h = Δt/η̄; Newton unrolled
    from q_n), and the element's residual ∂E/∂loc − f_p is taken at that q, so that its Jacobian
    in loc is the consistent tangent (docs/theory.md §3). Inputs as element_function's with q_n for
    q, and h; outputs the residual (15), its Jacobian (225, column-major) and the updated q."""
    f = element_function()
    loc, X, H, a0, Em, Ef, q_n, p, pressure, h = (ca.SX.sym("loc", 15), ca.SX.sym("X", 6), ca.SX.sym("H"),
                                                  ca.SX.sym("a0", 2), ca.SX.sym("Em"), ca.SX.sym("Ef"),
                                                  ca.SX.sym("q_n", LAYERS), ca.SX.sym("p", len(law.PARAMETER_NAMES)),
                                                  ca.SX.sym("pressure"), ca.SX.sym("h"))
    I4 = f(loc, X, H, a0, Em, Ef, q_n, p, pressure)[6]  # kinematic: q does not enter it
    q = q_n
    for _ in range(VISCOUS_ITERATIONS):  # d(update)/dq = 1 + h x (2 x − 1), x = I4 e^(−2q)
        elastic = I4 * ca.exp(-2 * q)
        q = q - (q - q_n - h * law.viscous_rate(I4, q)) / (1 + h * elastic * (2 * elastic - 1))
    residual = f(loc, X, H, a0, Em, Ef, q, p, pressure)[1]
    jacobian = ca.reshape(ca.densify(ca.jacobian(residual, loc)), 225, 1)
    return ca.Function("sheet_step", [loc, X, H, a0, Em, Ef, q_n, p, pressure, h], [residual, jacobian, q],
                       ["loc", "X", "H", "a0", "Em", "Ef", "q_n", "p", "pressure", "h"], ["residual", "jacobian", "q"])


@lru_cache(maxsize=1)
def step_kernel() -> Kernel:
    return Kernel(step_function())


def _part(scene) -> str:
    """The smallest cut of the mesh the scene's symmetry allows (mirror about y = 0 and/or x = 0)."""
    geometry = scene.geometry
    X, Y = np.random.default_rng(0).uniform(-1, 1, (2, 400))
    X, Y = X * geometry.half_length_m, Y * geometry.half_width_m

    def invariant(sx, sy):
        a = scene_fiber_directions(scene, X, Y)
        b = scene_fiber_directions(scene, sx * X, sy * Y) * (sx, sy, 1)
        same_fibers = np.allclose(np.abs(np.sum(a * b, axis=1)), np.sum(a * a, axis=1)) and np.allclose(
            np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1))
        same_zones = all(np.array_equal(region_mask(z.region, X, Y, geometry.half_length_m, geometry.half_width_m),
                                        region_mask(z.region, sx * X, sy * Y, geometry.half_length_m, geometry.half_width_m))
                         for z in scene.zones)
        return same_fibers and same_zones

    about_x, about_y = invariant(1, -1), invariant(-1, 1)
    return "quarter" if about_x and about_y else ("half" if about_x else "full")


@dataclass
class SheetProblem:
    """A scene on a mesh: per element a0, Em, Ef; the law's parameters; the free unknowns."""

    mesh: SheetMesh
    thickness: float
    pressure: float
    a0: np.ndarray  # (m, 2)
    matrix_field: np.ndarray  # (m,) [V/m]
    fiber_field: np.ndarray  # (m,)
    params: np.ndarray
    free: np.ndarray  # indices of the free unknowns among NODE_DOFS per node

    @classmethod
    def from_scene(cls, scene, resolution: int, relaxed: bool = True, symmetry: bool = True) -> "SheetProblem":
        """resolution: rings of the disc, or cells along the rectangle's half-length (3/4 of it across)."""
        g = scene.geometry
        part = _part(scene) if symmetry else "full"
        if g.shape == "circle":
            mesh = circle_mesh(g.radius_m, resolution, part)
        else:
            cells_y = 2 * max(1, round(resolution * g.width_mm / g.length_mm / 2))
            mesh = rectangle_mesh(2 * g.half_length_m, 2 * g.half_width_m, 3 * max(1, round(resolution / 3)), cells_y, part)
        c = mesh.centroids
        a0 = scene_fiber_directions(scene, c[:, 0], c[:, 1])[:, :2]
        Em, Ef = np.zeros(len(c)), np.zeros(len(c))
        for zone in scene.zones:
            inside = region_mask(zone.region, c[:, 0], c[:, 1], g.half_length_m, g.half_width_m)
            Em[inside], Ef[inside] = zone.matrix_field_V_per_m, zone.fiber_field_V_per_m
        held = np.zeros((len(mesh.nodes), NODE_DOFS), dtype=bool)
        held[mesh.pinned] = True
        held[mesh.on_x_axis, SYMMETRY_DOFS["x_axis"][0]] = held[mesh.on_x_axis, SYMMETRY_DOFS["x_axis"][1]] = True
        held[mesh.on_y_axis, SYMMETRY_DOFS["y_axis"][0]] = held[mesh.on_y_axis, SYMMETRY_DOFS["y_axis"][1]] = True
        return cls(mesh, g.thickness_m, scene.load.pressure_Pa, a0, Em, Ef,
                   scene.material.law_vector(scene.load.field_mode, relaxed=relaxed), np.nonzero(~held.ravel())[0])

    @property
    def size(self) -> int:
        return len(self.free)

    @property
    def viscous_states(self) -> int:
        return LAYERS * len(self.mesh.triangles)


class SheetRung:
    """Residual, tangent and outputs of a SheetProblem, assembled from the compiled element kernel."""

    def __init__(self, problem: SheetProblem):
        self.problem = problem
        m = problem.mesh
        self.element_dofs = (NODE_DOFS * m.triangles[:, :, None] + np.arange(NODE_DOFS)).reshape(len(m.triangles), 15)
        self._X = m.nodes[m.triangles].reshape(len(m.triangles), 6)
        self._rows = np.tile(self.element_dofs, (1, 15)).ravel()  # entry k of the column-major 15×15: row k % 15,
        self._cols = np.repeat(self.element_dofs, 15, axis=1).ravel()  # column k // 15
        n = NODE_DOFS * len(m.nodes)
        self._n = n
        self.free_index = np.full(n, -1)
        self.free_index[problem.free] = np.arange(problem.size)

    def full(self, x) -> np.ndarray:
        """All nodal unknowns (n, 5) from the free ones."""
        v = np.zeros(self._n)
        v[self.problem.free] = x
        return v.reshape(-1, NODE_DOFS)

    def _evaluate(self, x, pressure_scale, field_scale, q):
        P = self.problem
        loc = self.full(x).ravel()[self.element_dofs]
        q = np.zeros((len(self._X), LAYERS)) if q is None else np.asarray(q).reshape(-1, LAYERS)
        return element_kernel()(loc, self._X, P.thickness, P.a0, field_scale * P.matrix_field, field_scale * P.fiber_field,
                                q, P.params, pressure_scale * P.pressure)

    def residual_and_jacobian(self, x, pressure_scale=1.0, field_scale=1.0, q=None):
        out = self._evaluate(x, pressure_scale, field_scale, q)
        return self._assemble(out[1], out[2])

    def _assemble(self, residuals, jacobians):
        r = np.zeros(self._n)
        np.add.at(r, self.element_dofs.ravel(), residuals.ravel())
        keep = (self.free_index[self._rows] >= 0) & (self.free_index[self._cols] >= 0)
        K = coo_matrix((jacobians.ravel()[keep], (self.free_index[self._rows[keep]], self.free_index[self._cols[keep]])),
                       shape=(self.problem.size,) * 2).tocsc()
        return r[self.problem.free], K

    def step_residual_and_jacobian(self, x, q_n, h, pressure_scale=1.0, field_scale=1.0):
        """The backward-Euler step's condensed residual and consistent Jacobian (step_function), and the
        updated viscous states (elements × LAYERS)."""
        P = self.problem
        loc = self.full(x).ravel()[self.element_dofs]
        out = step_kernel()(loc, self._X, P.thickness, P.a0, field_scale * P.matrix_field, field_scale * P.fiber_field,
                            np.asarray(q_n).reshape(-1, LAYERS), P.params, pressure_scale * P.pressure, h)
        r, K = self._assemble(out[0], out[1])
        return r, K, out[2]

    def outputs(self, x, pressure_scale=1.0, field_scale=1.0, q=None) -> dict:
        """Per node the displacement; per element the volume under the mid-surface, C2, S2, I4, λ3."""
        out = self._evaluate(x, pressure_scale, field_scale, q)
        C, S = out[4], out[5]
        smallest = np.array(smallest_principal(ca.DM(C), ca.DM(S))).ravel()
        return {"u": self.full(x)[:, :3], "energy": float(out[0].sum()), "volume": float(out[3].sum()),
                "min_principal_stress": smallest, "I4": out[6], "stretch3": out[7].ravel()}
