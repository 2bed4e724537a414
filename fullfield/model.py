"""The discrete sheet: quadrature data, loads per point, residual and tangent.

Unknowns are the nodal displacements; the pinned nodes are removed. The
viscous variables q = ln λv live at the quadrature points and are updated
implicitly inside every residual evaluation (so the tangent is consistent).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp
from skfem import Basis, ElementHex1

from contractile.fibers import scene_fiber_directions
from contractile.regions import region_mask
from contractile.viscous import relaxed_log_viscous_stretch, update_log_viscous_stretch
from contractile.fullfield.element import (POINT_OUTPUTS, RESIDUAL_OUTPUTS, deformation_gradients, element_residual_and_stiffness,
                                           fbar_kernel, fbar_residual_kernel, scatter_add)
from contractile.fullfield.isochoric import MeanDilatation
from contractile.fullfield.mesh import SheetMesh
from contractile.fullfield.pressure import face_loads

NORMAL = np.array([0.0, 0.0, 1.0])
CHUNK = 4096  # elements per pass of the point kernel and the element loop (SolidSheet._element_sums)


def determinant(F: np.ndarray) -> np.ndarray:
    """det F of (..., 3, 3) by its cofactor expansion (np.linalg.det factors each matrix, which is slower)."""
    return (F[..., 0, 0] * (F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1])
            - F[..., 0, 1] * (F[..., 1, 0] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 0])
            + F[..., 0, 2] * (F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]))


def point_loads(scene, x, y):
    """Fiber direction a0 (..., 3), matrix and fiber fields [V/m] (...) at reference points."""
    g = scene.geometry
    matrix_field, fiber_field = np.zeros(np.shape(x)), np.zeros(np.shape(x))
    for zone in scene.zones:
        inside = region_mask(zone.region, x, y, g.half_length_m, g.half_width_m)
        matrix_field[inside] = zone.matrix_field_V_per_m
        fiber_field[inside] = zone.fiber_field_V_per_m
    return scene_fiber_directions(scene, x, y), matrix_field, fiber_field


class SparseAssembler:
    """Sums element blocks into a CSR matrix over the free dofs, with the
    sparsity pattern and the CSR slot of every block entry (int32, −1 where a dof
    is pinned) computed once; the slots let element blocks be summed into the
    matrix chunk by chunk (SolidSheet._element_sums).

    A block lists its dofs node by node (dof 3n + i, the same components for every
    node). The pattern is made from the node pairs (64 per hexahedron, not 576 dof
    pairs) as full 3 × 3 blocks, every element coupling all three dofs of its nodes:
    node row m with neighbours c_0 < … < c_{k−1} (node-pair slots p_m … p_m + k − 1)
    gives dof rows 3m + i with columns 3c_j + l, entry (3m + i, 3c_j + l) at
    9 p_m + 3k i + 3j + l; the pinned dofs' rows and columns are then dropped. The
    same CSR as sorting the dof pairs."""

    def __init__(self, blocks: list[np.ndarray], free: np.ndarray):
        self.n = int(free.sum())
        index = np.full(free.size, -1)
        index[free] = np.arange(self.n)
        self.index = index
        node_has_free = free.reshape(-1, 3).any(axis=1)
        node_index = np.full(node_has_free.size, -1)
        node_index[node_has_free] = np.arange(int(node_has_free.sum()))
        n_nodes = int(node_has_free.sum())
        layouts = [_node_layout(dofs) for dofs in blocks]  # (nodes of each block, components per node)
        keys = []
        for nodes, _ in layouts:
            rows, cols = node_index[np.repeat(nodes, nodes.shape[1], axis=1)], node_index[np.tile(nodes, nodes.shape[1])]
            keep = (rows >= 0) & (cols >= 0)
            keys.append(rows[keep].astype(np.int64) * n_nodes + cols[keep])
        pairs = np.sort(np.concatenate(keys))
        pairs = pairs[np.concatenate([[True], pairs[1:] != pairs[:-1]])]  # unique (np.unique's hashing is slower here)
        pair_rows, pair_cols = pairs // n_nodes, pairs % n_nodes
        degree = np.bincount(pair_rows, minlength=n_nodes)
        pair_ptr = np.concatenate([[0], np.cumsum(degree)])
        # the full 3 × 3 blocks in CSR order (node row m, dof row i, neighbour j, component l)
        start = np.repeat(3 * pair_ptr[:-1], 3 * degree)
        span = np.repeat(degree, 3 * degree)
        local = np.arange(3 * pairs.size) - start  # (m, i, j) -> i k_m + j
        pair_of = (start // 3 + local % span).astype(np.int32)
        nodes_free = np.nonzero(node_has_free)[0].astype(np.int32)
        row_dof = 3 * nodes_free[pair_rows[pair_of]] + (local // span).astype(np.int32)
        col_dof = (3 * nodes_free[pair_cols[pair_of]])[:, None] + np.arange(3, dtype=np.int32)
        kept = (free[row_dof][:, None] & free[col_dof]).ravel()
        renumber = np.cumsum(kept, dtype=np.int32) - 1  # full slot -> slot among the free entries
        renumber[~kept] = -1
        self.nnz = int(renumber[-1]) + 1
        self.cols = index[col_dof.ravel()[kept]].astype(np.int32)
        free_row = free[row_dof]
        per_row = np.bincount(index[row_dof[free_row]], weights=kept.reshape(-1, 3)[free_row].sum(axis=1), minlength=self.n)
        self.indptr = np.concatenate([[0], np.cumsum(per_row)]).astype(np.int32)
        self.block_slots = []
        for nodes, components in layouts:
            k = nodes.shape[1]
            rows, cols = node_index[np.repeat(nodes, k, axis=1)], node_index[np.tile(nodes, k)]  # (n_blocks, k·k)
            keep = (rows >= 0) & (cols >= 0)
            pair = np.zeros(rows.shape, dtype=np.int64)
            pair[keep] = np.searchsorted(pairs, rows[keep].astype(np.int64) * n_nodes + cols[keep])
            m = np.where(keep, rows, 0)
            base = (9 * pair_ptr[m] + 3 * (pair - pair_ptr[m])).astype(np.int32).reshape(-1, k, 1, k, 1)  # (3m, 3c)
            step = (3 * degree[m]).astype(np.int32).reshape(-1, k, 1, k, 1)
            c = components.astype(np.int32)
            slot = renumber[base + step * c[:, None, None] + c]  # (n_blocks, a, i, b, l)
            slot[~np.broadcast_to(keep.reshape(-1, k, 1, k, 1), slot.shape)] = -1
            self.block_slots.append(slot.reshape(nodes.shape[0], -1))
        self.vector_slots = [index[dofs].ravel() for dofs in blocks]

    def matrix(self, values: list, data: np.ndarray | None = None) -> sp.csr_matrix:
        """The CSR matrix of the blocks `values` (a None block adds nothing), added to `data`
        (CSR data already summed, SolidSheet._element_sums) if given."""
        summed = np.zeros(self.nnz) if data is None else data
        for v, slots in zip(values, self.block_slots):
            if v is not None:
                keep = slots.ravel() >= 0
                summed += np.bincount(slots.ravel()[keep], weights=v.reshape(-1)[keep], minlength=self.nnz)
        return sp.csr_matrix((summed, self.cols, self.indptr), shape=(self.n, self.n))

    def vector(self, values: list[np.ndarray]) -> np.ndarray:
        out = np.zeros(self.n)
        for v, slots in zip(values, self.vector_slots):
            if v is None:
                continue
            keep = slots >= 0
            out += np.bincount(slots[keep], weights=v.ravel()[keep], minlength=self.n)
        return out


def _node_layout(dofs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nodes (n_blocks, k), components (c,)) of blocks whose dofs are listed node by node,
    dof 3 node + component, the same components for every node."""
    c = int(np.sum(dofs[0] // 3 == dofs[0, 0] // 3))
    components, nodes = dofs[0, :c] % 3, dofs[:, ::c] // 3
    expected = (3 * nodes[:, :, None] + components).reshape(dofs.shape)
    if not np.array_equal(expected, dofs):
        raise ValueError("a block must list its dofs node by node, with the same components for every node")
    return nodes, components


def _boundary_pinned(faces: np.ndarray, pinned: np.ndarray) -> bool:
    """Whether every boundary edge of the loaded faces is pinned: then the follower pressure is
    conservative (its work is p times the enclosed volume) and the tangent of the relaxed or
    instantaneous state (no viscous update) is symmetric to round-off (tests/test_fullfield_linsolve.py).
    The rectangles' free edges make it nonsymmetric."""
    edges = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return bool(np.isin(unique[count == 1], pinned).all())


class SolidSheet:
    """Residual R(u) = R_int(u) − p f_p(u) and its exact tangent, on the free dofs."""

    def __init__(self, scene, sheet: SheetMesh, relaxed: bool):
        self.scene, self.sheet = scene, sheet
        mesh = sheet.mesh
        basis = Basis(mesh, ElementHex1(), intorder=3)
        self.G = np.stack([basis.basis[a][0].grad for a in range(8)], axis=0).transpose(2, 3, 0, 1)  # (e, q, a, I)
        self.w = np.asarray(basis.dx)
        self.n_el, self.n_qp = self.w.shape
        xq = basis.mapping.F(basis.quadrature[0])  # (3, e, q) reference quadrature points
        self.a0, self.matrix_field, self.fiber_field = point_loads(scene, xq[0], xq[1])
        self.material = scene.material
        self.relaxed = relaxed
        self._params = {flag: self.material.law_vector(scene.load.field_mode, relaxed=flag) for flag in (False, True)}
        self.n_nodes = mesh.p.shape[1]
        self.X = mesh.p.T.copy()
        self.element_dofs = (3 * mesh.t.T[:, :, None] + np.arange(3)).reshape(self.n_el, 24)
        self.faces = sheet.bottom_faces
        self.face_dofs = (3 * self.faces[:, :, None] + np.arange(3)).reshape(-1, 12)
        free = np.ones(3 * self.n_nodes, dtype=bool)
        free[(3 * sheet.pinned_nodes[:, None] + np.arange(3)).ravel()] = False
        self.free = free
        self.assembler = SparseAssembler([self.element_dofs, self.face_dofs], free)
        self.symmetric_tangent = _boundary_pinned(self.faces, sheet.pinned_nodes)
        self._kinematics = None  # (u, (F, J, J̄)) of the last kinematics call

    @property
    def n_free(self) -> int:
        return self.assembler.n

    @cached_property
    def dilatation(self) -> MeanDilatation:
        """The volume constraint's J̄(u) and ∂J̄/∂u, one per model (its factorization is kept)."""
        return MeanDilatation(self)

    def full(self, u_free: np.ndarray, u_pinned: np.ndarray | None = None) -> np.ndarray:
        """All nodal displacements; the pinned dofs take u_pinned (default 0)."""
        u = np.zeros(3 * self.n_nodes) if u_pinned is None else np.array(u_pinned, dtype=float)
        u[self.free] = u_free
        return u

    def kinematics(self, u: np.ndarray):
        """F, J and J̄ per quadrature point / element (all nodal displacements u). The last answer
        is kept: a Newton iteration asks at the same u for the residual and for the volume
        constraint's Jacobian (fullfield/isochoric.py)."""
        if self._kinematics is not None and np.array_equal(self._kinematics[0], u):
            return self._kinematics[1]
        F = deformation_gradients(self.G, u[self.element_dofs].reshape(self.n_el, 8, 3))
        J = determinant(F)
        Jbar = np.einsum("eq,eq->e", self.w, J) / self.w.sum(axis=1)
        self._kinematics = (np.array(u, dtype=float), (F, J, Jbar))
        return F, J, Jbar

    @property
    def params(self) -> np.ndarray:
        """The law's parameter vector in this model's default (relaxed or viscous) state."""
        return self._params[self.relaxed]

    def viscous(self, relaxed: bool) -> bool:
        return self.material.has_viscous_branch and not relaxed

    def fiber_invariant(self, u: np.ndarray, kinematics=None) -> np.ndarray:
        """I4 = a0·C̄ a0 of F̄ at every point (0 where there is no fiber); kinematics: (F, J, J̄) if known."""
        F, J, Jbar = kinematics or self.kinematics(u.reshape(-1))
        Fb = (Jbar[:, None] / J)[..., None, None] ** (1 / 3) * F
        a = np.einsum("eqiI,eqI->eqi", Fb, self.a0)
        return np.einsum("eqi,eqi->eq", a, a)

    def relaxed_log_stretch(self, u: np.ndarray) -> np.ndarray:
        """q = ln λv of the fully relaxed branch at displacement u: λv² = I4(F̄)."""
        return relaxed_log_viscous_stretch(self.fiber_invariant(u))

    def update_viscous(self, F, J, Jbar, q_n, h, relaxed: bool):
        """q = q_n + h r(F̄, q), one implicit update of h = Δt/η̄ at the current F̄ (q_n: the
        known part: a stage's base, fullfield/sdirk2.py)."""
        if not self.viscous(relaxed) or h == 0.0:
            return q_n
        return update_log_viscous_stretch(self.fiber_invariant(None, (F, J, Jbar)), q_n, h)

    def evaluate(self, u_free, q_n, h, pressure, field_scale, need_tangent=True, u_pinned=None, relaxed=None):
        """(R, K, q): residual and tangent on the free dofs at loads (pressure [Pa],
        field_scale × the scene's zone fields), and the updated viscous variables.
        relaxed (default: the model's) drops the viscous branch (the steady state)."""
        relaxed = self.relaxed if relaxed is None else relaxed
        u = self.full(u_free, u_pinned)
        F, J, Jbar = self.kinematics(u)
        if np.any(J <= 0) or np.any(Jbar <= 0):
            raise FloatingPointError("an element turned inside out (J <= 0)")
        q = self.update_viscous(F, J, Jbar, q_n, h, relaxed)
        R, data = self._element_sums(F, Jbar, q, h if self.viscous(relaxed) else 0.0, field_scale, self._params[relaxed],
                                     need_tangent)
        x_faces = (self.X + u.reshape(-1, 3))[self.faces]
        f, df = face_loads(x_faces)
        R += self.assembler.vector([None, -pressure * f])
        K = self.assembler.matrix([None, -pressure * df], data) if need_tangent else None
        return R, K, q

    def _element_sums(self, F, Jbar, q, h, field_scale, params, need_tangent):
        """Σ_e R_e on the free dofs and, with the tangent, Σ_e K_e as CSR data, CHUNK elements at
        a time (the point kernel, the compiled element pass and the scatter into the CSR data), so
        that the point outputs and element blocks of all elements never exist at once."""
        R = np.zeros(self.n_free)
        data = np.zeros(self.assembler.nnz) if need_tangent else None
        n_qp, slots = self.n_qp, self.assembler.vector_slots[0].reshape(self.n_el, 24)
        kernel, names = (fbar_kernel(), POINT_OUTPUTS) if need_tangent else (fbar_residual_kernel(), RESIDUAL_OUTPUTS)
        for start in range(0, self.n_el, CHUNK):
            e = slice(start, min(start + CHUNK, self.n_el))
            n = (e.stop - e.start) * n_qp
            raw = kernel(F[e].reshape(n, 9), np.repeat(Jbar[e], n_qp), self.a0[e].reshape(n, 3), NORMAL, q[e].reshape(n), h,
                         (field_scale * self.matrix_field[e]).reshape(n), (field_scale * self.fiber_field[e]).reshape(n), params)
            out = {name: value.reshape(e.stop - e.start, n_qp, -1) for name, value in zip(names, raw)}
            R_e, K_e = element_residual_and_stiffness(self.G[e], self.w[e], out, need_tangent)
            keep = slots[e] >= 0
            R += np.bincount(slots[e][keep], weights=R_e[keep], minlength=self.n_free)
            if need_tangent:
                scatter_add(self.assembler.block_slots[0][e], K_e, data)
        return R, data

    def pressure_load_norm(self, pressure: float) -> float:
        """|p f_p| at the reference configuration: the force scale of the residual."""
        f, _ = face_loads(self.X[self.faces])
        return float(np.abs(self.assembler.vector([np.zeros((self.n_el, 24)), pressure * f])).max())
