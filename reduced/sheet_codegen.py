"""The sheet rung (reduced/sheet.py) as C: its element mapped over the mesh and scattered into G and J.

The same stage residual as the 1D rungs' (reduced/codegen.py), without viscous
states (the steady, fully relaxed sheet: μ̄_fneq = 0, q = 0), lengths scaled by
L (the disc's radius or the rectangle's half-length, θ's `half_length`):

    G(w; u, θ) = s ∘ r(x) / (μ H L²),   x = s ∘ w,   s = L for displacements, 1 for the director's a, b

with r the assembled residual ∂E/∂x − f_p of SheetRung over the free unknowns
and J = ∂G/∂w = diag(s) K diag(s) / (μ H L²) on K's sparsity. u = (pressure,
then each zone's matrix and fiber field, zones in the scene's order); an element
takes the fields of the last zone that holds its centroid (SheetProblem's rule),
0 outside every zone. The element Functions stay functions of their own in the
generated C, called in a loop (CasADi's map), and the scatter is a constant
sparse product: the C grows with the mesh's tables, not with its elements'
algebra. The Jacobian's sparsity is not narrow-banded (a 2D mesh), so the
runtime factors it by the fixed-pattern sparse LU of reduced/runtime/sparse.c,
whose ordering and fill are computed here (sparse_pattern).
"""

from __future__ import annotations

import dataclasses
import hashlib
import heapq
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.sparse import coo_matrix, csc_matrix
from scipy.sparse.linalg import splu

from contractile import law
from contractile.csource import c_array, generate_c
from contractile.reduced.codegen import PARAMETERS, Parameter, law_vector_of
from contractile.reduced.membrane import smallest_principal
from contractile.reduced.sheet_pairs import pair_maps
from contractile.reduced.sheet_outputs import FIT_RADIUS, element_size, fit_neighbours, slope_center_weights
from contractile.reduced.sheet import (
    LAYERS,
    NODE_DOFS,
    SheetProblem,
    SheetRung,
    element_function,
    element_symbols,
    energy_and_load,
)
from contractile.regions import region_mask
from contractile.viscous import relaxed_log_viscous_stretch

HALF_LENGTH = Parameter("half_length", "m", "mm", "the disc's radius or the rectangle's half-length (the mesh scales "
                        "with it)", 1e-6, 10.0)
SHEET_PARAMETERS = tuple(HALF_LENGTH if p.name == "radius" else p for p in PARAMETERS)  # same positions as PARAMETERS
SHEET_OUTPUT_NAMES = ("peak_deflection", "peak_x", "peak_y", "volume", "slope_center", "min_principal_stress")
SHEET_OUTPUT_UNITS = ("m", "m", "m", "m3", "1", "Pa")


def zone_name(region: str) -> str:
    """A zone's name for C and FMI from its region (contractile/regions.py): `x<0` → `x_lt_0`."""
    return region.replace("<", "_lt_").replace(">", "_gt_").replace("-", "_").replace("__", "_")


def sheet_input_names(scene) -> tuple[str, ...]:
    """u's names: the pressure, then per zone its matrix and fiber field (`<zone>_matrix_field`, ...)."""
    return ("pressure", *[f"{zone_name(z.region)}_{f}" for z in scene.zones for f in ("matrix_field", "fiber_field")])


def sheet_inputs_of(scene) -> np.ndarray:
    return np.array([scene.load.pressure_Pa, *[v for z in scene.zones
                                                for v in (z.matrix_field_V_per_m, z.fiber_field_V_per_m)]])


def sheet_theta_of(scene) -> np.ndarray:
    """θ of SHEET_PARAMETERS: the material's, the half-length L and the thickness H."""
    m, g = scene.material, scene.geometry
    return np.array([m.mu_Pa, m.mu_feq_ratio, m.mu_fneq_ratio, m.eta_bar_s, m.eps_mr, m.eps_fr, g.half_length_m,
                     g.thickness_m])


def element_zones(scene, problem: SheetProblem) -> np.ndarray:
    """Per element the index of the zone whose fields it takes (the last holding its centroid), −1 for none."""
    g, c = scene.geometry, problem.mesh.centroids
    zone = np.full(len(c), -1)
    for k, z in enumerate(scene.zones):
        zone[region_mask(z.region, c[:, 0], c[:, 1], g.half_length_m, g.half_width_m)] = k
    return zone


GROUP_MAX = NODE_DOFS  # rows factored together (reduced/runtime/sparse.c)


@dataclass
class SparsePattern:
    """The fixed-pattern LU of an n × n matrix whose sparsity is structurally symmetric: order[k] is
    the original index of permuted row/column k; the filled pattern in CSR of the permuted matrix
    (rows' columns ascending, the diagonal at diag[i]); where each of the matrix's nonzeros
    (row, col) and its transpose (col, row) sit in it."""

    order: np.ndarray
    row_ptr: np.ndarray
    columns: np.ndarray
    diag: np.ndarray
    position: np.ndarray
    position_t: np.ndarray

    @cached_property
    def groups(self) -> np.ndarray:
        """The first row of each run of consecutive rows with the same pattern (at most GROUP_MAX rows; a
        node's unknowns, which the minimum degree numbers together), and n at the end. Each row's columns
        before its diagonal are whole groups (the pattern is symmetric: reduced/runtime/sparse.c updates a
        group by each earlier one as a block)."""
        starts = [0]
        for i in range(1, len(self.diag)):
            same = np.array_equal(self.columns[self.row_ptr[i - 1]:self.row_ptr[i]],
                                  self.columns[self.row_ptr[i]:self.row_ptr[i + 1]])
            if not same or i - starts[-1] >= GROUP_MAX:
                starts.append(i)
        groups = np.array(starts + [len(self.diag)])
        sizes, group_of = np.diff(groups), np.repeat(np.arange(len(groups) - 1), np.diff(groups))
        for first in groups[:-1]:
            lower = self.columns[self.row_ptr[first]:self.diag[first]]
            if sizes[np.unique(group_of[lower])].sum() != len(lower):
                raise RuntimeError(f"row {first}'s columns before its diagonal are not whole groups")
        return groups

    @property
    def group_of(self) -> np.ndarray:
        """Each row's group (an index into groups)."""
        return np.repeat(np.arange(len(self.groups) - 1), np.diff(self.groups))

    @property
    def fill(self) -> int:
        return len(self.columns)

    @property
    def flops(self) -> int:
        """Multiply-adds of a factorization: Σ over L's entries (i, k) of U's row k beyond its diagonal."""
        upper = self.row_ptr[1:] - self.diag - 1
        total = 0
        for i in range(len(self.diag)):
            total += int(upper[self.columns[self.row_ptr[i]:self.diag[i]]].sum())
        return total


def sparse_pattern(rows, cols, n: int) -> SparsePattern:
    """Ordering by SuperLU's minimum degree on AᵀA + A (scipy.sparse.linalg.splu, MMD_AT_PLUS_A), on a
    matrix of the pattern made diagonally dominant so that it pivots on the diagonal; the fill of the
    permuted pattern by the symbolic elimination: row i of L ∪ U is A's row i with, for each k < i in it
    (ascending), U's row k beyond the diagonal (the rule the numeric factorization follows)."""
    pattern = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsc()
    pattern = ((pattern + pattern.T) != 0).astype(float)
    rng = np.random.default_rng(0)
    A = pattern.multiply(rng.uniform(0.1, 0.2, pattern.shape[0])[:, None]).tocsc()  # positive entries
    A = (A + A.T + csc_matrix((np.full(n, float(n)), (np.arange(n), np.arange(n))), shape=(n, n))).tocsc()
    lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    order = np.argsort(lu.perm_c)  # scipy's Pr A Pc = L U: perm_c[j] is original j's new index
    if not np.array_equal(np.asarray(lu.perm_r), np.asarray(lu.perm_c)):
        raise RuntimeError("SuperLU pivoted off the diagonal of a diagonally dominant matrix")
    new_of_old = np.empty(n, dtype=int)
    new_of_old[order] = np.arange(n)
    permuted = pattern.tocoo()
    P = coo_matrix((np.ones(permuted.nnz), (new_of_old[permuted.row], new_of_old[permuted.col])), shape=(n, n)).tocsr()
    P.sort_indices()
    upper_rows: list[np.ndarray] = []
    row_cols = []
    for i in range(n):
        cols_i = set(P.indices[P.indptr[i]:P.indptr[i + 1]].tolist())
        pending = sorted(c for c in cols_i if c < i)
        # the k < i in row i grow as the fill enters: take them in ascending order, each adding U's row k
        heap = list(pending)
        heapq.heapify(heap)
        seen = set(pending)
        while heap:
            k = heapq.heappop(heap)
            for j in upper_rows[k]:
                if j not in cols_i:
                    cols_i.add(j)
                    if j < i and j not in seen:
                        seen.add(j)
                        heapq.heappush(heap, j)
        filled = np.array(sorted(cols_i), dtype=int)
        row_cols.append(filled)
        upper_rows.append(filled[filled > i])
    row_ptr = np.concatenate([[0], np.cumsum([len(c) for c in row_cols])])
    columns = np.concatenate(row_cols)
    diag = np.array([row_ptr[i] + int(np.searchsorted(row_cols[i], i)) for i in range(n)])
    lookup = csc_matrix((np.arange(len(columns)) + 1, (np.repeat(np.arange(n), np.diff(row_ptr)), columns)),
                        shape=(n, n)).tocsr()
    i, j = new_of_old[np.asarray(rows)], new_of_old[np.asarray(cols)]
    position = np.asarray(lookup[i, j]).ravel() - 1
    position_t = np.asarray(lookup[j, i]).ravel() - 1
    return SparsePattern(order, row_ptr, columns, diag, position, position_t)


@dataclass
class SheetModel:
    """What the C runtime needs for the sheet: the CasADi Functions, the sparse pattern and the tables."""

    scene_name: str
    problem: SheetProblem
    functions: list[ca.Function]
    input_names: tuple
    jac_row: np.ndarray
    jac_col: np.ndarray
    weights: np.ndarray
    theta_default: np.ndarray
    input_start: np.ndarray
    start_pressure: float
    true_mode: bool
    parameters: tuple = SHEET_PARAMETERS
    n_w: int = 0  # the free unknowns, then the viscous states
    n_q: int = 0  # the viscous states (LAYERS per element, element by element), or none
    regions: tuple = ()  # the zones' regions, in u's order
    resolution: int = 0
    rung: str = "sheet"
    entry_target: np.ndarray = None  # gen_jacobian_entries' nonzero each (its values summed there)

    @property
    def n_z(self) -> int:
        return self.n_w - self.n_q

    @property
    def q_index(self) -> np.ndarray:
        return np.arange(self.n_z, self.n_w)

    @property
    def viscous(self) -> bool:
        return self.n_q > 0

    @cached_property
    def guid(self) -> str:
        """A digest of everything that defines the model: the FMU's GUID / instantiation token."""
        digest = hashlib.sha256()
        for f in self.functions:
            digest.update(f.serialize().encode())
        for a in (self.theta_default, self.input_start, self.jac_row, self.jac_col, self.pattern.order):
            digest.update(np.ascontiguousarray(a).tobytes())
        digest.update(repr(self.input_names).encode())
        h = digest.hexdigest()
        return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"

    def function(self, name: str) -> ca.Function:
        return next(f for f in self.functions if f.name() == name)

    @cached_property
    def pattern(self) -> SparsePattern:
        return sparse_pattern(self.jac_row, self.jac_col, self.n_w)


START_FRACTION = 1e-3  # the load path's start: the flat sheet at 1e-3 of the pressure (the plate regime)


@lru_cache(maxsize=1)
def element_parts() -> dict[str, ca.Function]:
    """reduced/sheet.py's element as the Functions the C calls, each with only what it needs and its
    common subexpressions shared: the residual ∂E/∂loc − f_p with the layers' viscous rate (per η̄,
    contractile.law.viscous_rate); its Jacobian in loc as E's Hessian (CasADi's symmetric
    forward-over-reverse, fewer instructions than the residual's Jacobian: docs/reduced.md) minus
    the load's closed-form tangent (reduced/sheet.py: _follower_load), column-major (alone: the
    steady sheet's), and with the residual's in q and the rate's in loc (both column-major) and in
    q (its diagonal: a layer's rate depends on its own q); the rate alone; the layers' I4; the
    outputs (volume, C2, S2)."""
    symbols = element_symbols()
    energy, load, kinematics = energy_and_load(*symbols)
    loc, a0, q = symbols[0], symbols[3], symbols[6]
    residual = ca.gradient(energy, loc) - load
    stiffness = ca.reshape(ca.densify(ca.hessian(energy, loc)[0] - kinematics["load_tangent"]), 225, 1)
    a0_3d = ca.vertcat(a0, 0)
    I4 = ca.vertcat(*[ca.dot(a0_3d, F.T @ F @ a0_3d) for F in kinematics["F"]])
    rate = law.viscous_rate(I4, q)
    element = element_function()
    outputs = element.call(symbols)
    names, inputs = element.name_out(), element.name_in()

    def function(name, expressions, out_names):
        return ca.Function(name, symbols, ca.cse(expressions), inputs, out_names)

    def flat(expression):
        return ca.reshape(ca.densify(expression), expression.numel(), 1)

    return {"residual": function("sheet_element_residual", [residual, rate], ["residual", "rate"]),
            "stiffness": function("sheet_element_stiffness", [stiffness], ["jacobian"]),
            "jacobian": function("sheet_element_jacobian", [stiffness, flat(ca.jacobian(residual, q)),
                                                            flat(ca.jacobian(rate, loc)), ca.diag(ca.jacobian(rate, q))],
                                 ["jacobian", "coupling", "rate_loc", "rate_q"]),
            "rate": function("sheet_element_rate", [rate, I4], ["rate", "I4"]),
            "outputs": function("sheet_element_outputs", [outputs[names.index(k)] for k in ("volume", "C2", "S2")],
                                ["volume", "C2", "S2"])}


def _scatter(index_rows, index_cols, shape) -> ca.DM:
    """The 0/1 matrix of `shape` with ones at (index_rows[k], index_cols[k]): a gather or a summing scatter."""
    return ca.DM(ca.Sparsity.triplet(shape[0], shape[1], [int(v) for v in index_rows], [int(v) for v in index_cols]),
                 1.0)


def is_viscous(scene) -> bool:
    """The scene's sheet has viscous states: a viscous fiber branch and fibers (as reduced/codegen.py)."""
    return scene.material.has_viscous_branch and scene.fibers.architecture != "isotropic"


class _Blocks:
    """The stage Jacobian's nonzeros gathered from element blocks: each block's entries k of element e
    at global (row, col), summed where they meet, in the CSC order of their union."""

    def __init__(self, n: int):
        self.n, self.parts = n, []

    def add(self, rows, cols, values):
        """rows, cols: (entries, m) global indices, −1 where held; values: an MX of the same shape."""
        self.parts.append((np.asarray(rows), np.asarray(cols), values))

    def sparsity(self):
        rows = np.concatenate([r.T.ravel() for r, _, _ in self.parts])
        cols = np.concatenate([c.T.ravel() for _, c, _ in self.parts])
        keep = (rows >= 0) & (cols >= 0)
        K = coo_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(self.n, self.n)).tocsc()
        K.sum_duplicates()
        K.sort_indices()
        return K

    def entries(self):
        """The blocks' entries that land in the matrix, element-major within each block, blocks in turn,
        and for each the index of its nonzero (in assemble's order): the nonzeros are their sums."""
        K = self.sparsity()
        lookup = K.copy()
        lookup.data = np.arange(K.nnz, dtype=float) + 1
        values, targets = [], []
        for rows, cols, block in self.parts:
            r, c = rows.T.ravel(), cols.T.ravel()
            keep = np.nonzero((r >= 0) & (c >= 0))[0]
            values.append(ca.vec(block)[[int(k) for k in keep]])
            targets.append(np.asarray(lookup[r[keep], c[keep]]).ravel().astype(int) - 1)
        return ca.vertcat(*values), np.concatenate(targets)

    def assemble(self, scaled=None):
        """The nonzeros (K.nnz) and the sparsity; `scaled`: per block, the values to use instead."""
        K = self.sparsity()
        lookup = K.copy()
        lookup.data = np.arange(K.nnz, dtype=float) + 1
        total = 0
        for k, (rows, cols, values) in enumerate(self.parts):
            values = values if scaled is None else scaled[k]
            if values is None:
                continue
            r, c = rows.T.ravel(), cols.T.ravel()  # element-major, as ca.vec of (entries, m)
            keep = np.nonzero((r >= 0) & (c >= 0))[0]
            position = np.asarray(lookup[r[keep], c[keep]]).ravel().astype(int) - 1
            total = total + ca.mtimes(_scatter(position, keep, (K.nnz, r.size)), ca.vec(values))
        sp = ca.Sparsity(self.n, self.n, K.indptr.tolist(), K.indices.tolist())
        return total, sp


def generate_sheet(scene, resolution: int, viscous: bool = False) -> SheetModel:
    """The sheet rung of `scene` at `resolution` (SheetProblem.from_scene) as the runtime's Functions;
    `viscous`: with each element's viscous states (q per layer, after the free unknowns in w: the
    FMU's model), else the relaxed steady state alone (CX_NQ = 0: reduced/native_sheet.py)."""
    problem = SheetProblem.from_scene(scene, resolution, relaxed=True)
    rung = SheetRung(problem)
    mesh, m, n = problem.mesh, len(problem.mesh.triangles), problem.size
    n_q = LAYERS * m if viscous else 0
    zones = element_zones(scene, problem)
    names = sheet_input_names(scene)
    true_mode = law.field_mode_flag(scene.load.field_mode)

    w, u, theta = ca.MX.sym("w", n + n_q), ca.MX.sym("u", len(names)), ca.MX.sym("theta", len(SHEET_PARAMETERS))
    b, c = ca.MX.sym("b", n_q), ca.MX.sym("c")
    named = {p.name: theta[i] for i, p in enumerate(SHEET_PARAMETERS)}
    mu, eta, L, H = named["mu"], named["eta_bar"], named["half_length"], named["thickness"]
    p_law = law_vector_of({**named, "radius": L}, scene.material, true_mode)
    is_position = (problem.free % NODE_DOFS) < 3
    scale = ca.DM(is_position.astype(float)) * L + ca.DM((~is_position).astype(float))
    x = w[:n] * scale
    q_all = ca.reshape(w[n:], LAYERS, m) if viscous else ca.DM.zeros(LAYERS, m)
    # the element unknowns: their free unknown's x, 0 where held
    select = rung.free_index  # global -> free index, −1 held
    dofs = select[rung.element_dofs]  # (m, 15) free index of each element unknown, −1 held
    flat = dofs.ravel()
    kept = np.nonzero(flat >= 0)[0]
    loc = ca.reshape(ca.mtimes(_scatter(kept, flat[kept], (15 * m, n)), x), 15, m)
    X = ca.DM((mesh.nodes[mesh.triangles].reshape(m, 6) / mesh.half_length).T) * L
    inside = zones >= 0
    Em = ca.mtimes(_scatter(np.nonzero(inside)[0], 1 + 2 * zones[inside], (m, len(names))), u).T
    Ef = ca.mtimes(_scatter(np.nonzero(inside)[0], 2 + 2 * zones[inside], (m, len(names))), u).T

    parts = element_parts()
    args = [loc, X, H, ca.DM(problem.a0.T), Em, Ef, q_all, p_law, u[0]]
    residual_all, rate_all = parts["residual"].map(m)(*args)
    if viscous:
        stiffness_all, coupling_all, rate_loc_all, rate_q_all = parts["jacobian"].map(m)(*args)
    else:
        stiffness_all = parts["stiffness"].map(m)(*args)
    volume_all, C_all, S_all = parts["outputs"].map(m)(*args)

    # G: the equilibrium rows, summed over the element entries into the free unknowns, scaled; then
    # each q's row q − b − c·rate/η̄
    G = ca.mtimes(_scatter(flat[kept], kept, (n, 15 * m)), ca.vec(residual_all)) * scale / (mu * H * L * L)
    rate = ca.vec(rate_all) / eta if viscous else ca.MX(0, 1)
    if viscous:
        G = ca.vertcat(G, w[n:] - b - c * rate)

    # J: element blocks at their global (row, col); the q of element e, layer t is unknown n + LAYERS e + t
    entry = np.arange(225)
    blocks = _Blocks(n + n_q)
    blocks.add(dofs[:, entry % 15].T, dofs[:, entry // 15].T, stiffness_all)
    if viscous:
        q_of = n + LAYERS * np.arange(m)[:, None] + np.arange(LAYERS)  # (m, LAYERS)
        entry = np.arange(15 * LAYERS)
        blocks.add(dofs[:, entry % 15].T, q_of[:, entry // 15].T, coupling_all)  # ∂residual/∂q, column-major
        blocks.add(q_of[:, entry % LAYERS].T, dofs[:, entry // LAYERS].T, -c / eta * rate_loc_all)  # −c ∂rate/∂loc
        blocks.add(q_of.T, q_of.T, 1 - c / eta * rate_q_all)
    nonzeros, sp = blocks.assemble()
    jac_row, jac_col = (np.array(v) for v in sp.get_triplet())
    length_of = np.concatenate([is_position, np.zeros(n_q, dtype=bool)])

    def factor(rows, cols):
        """Per nonzero at (rows, cols): the scales of its row and column (L for a length, 1 otherwise), and
        the equilibrium rows' 1/(μ H L²)."""
        row_length, col_length = length_of[rows].astype(float), length_of[cols].astype(float)
        equilibrium_row = (rows < n).astype(float)
        return ((ca.DM(1 - row_length) + ca.DM(row_length) * L) * (ca.DM(1 - col_length) + ca.DM(col_length) * L)
                * (ca.DM(equilibrium_row) / (mu * H * L * L) + ca.DM(1 - equilibrium_row)))

    J = ca.MX(sp, nonzeros * factor(jac_row, jac_col))
    # the same nonzeros as the scaled entries the C sums into them (solver.c: jacobian), without
    # CasADi's sparse products
    entries, entry_target = blocks.entries()
    entries = entries * factor(jac_row[entry_target], jac_col[entry_target])
    if viscous:  # ∂J/∂c: the q rows' −∂rate/∂w (solver.c moves a kept Jacobian to another c with it)
        J_c = ca.MX(sp, blocks.assemble([None, None, -rate_loc_all / eta, -rate_q_all / eta])[0]
                    * factor(jac_row, jac_col))
    else:
        J_c = ca.MX(sp, 0)

    y = _outputs(problem, x, L, volume_all, C_all, S_all)
    dw, db, du = ca.MX.sym("dw", n + n_q), ca.MX.sym("db", n_q), ca.MX.sym("du", len(names))
    kinematic = [loc, X, H, args[3], ca.DM.zeros(1, m), ca.DM.zeros(1, m), ca.DM.zeros(LAYERS, m), p_law, 0]  # I4's
    q_relaxed = relaxed_log_viscous_stretch(ca.vec(parts["rate"].map(m)(*kinematic)[1])) if viscous else ca.MX(0, 1)
    sig, sig_names = [w, b, c, u, theta], ["w", "b", "c", "u", theta.name()]
    functions = [
        ca.Function("gen_residual", sig, [G, rate], sig_names, ["g", "rate"]),
        ca.Function("gen_jacobian", sig, [J], sig_names, ["J"]),
        ca.Function("gen_jacobian_entries", sig, [entries], sig_names, ["entries"]),
        ca.Function("gen_jacobian_c", [w, u, theta], [J_c], ["w", "u", "theta"], ["J_c"]),
        ca.Function("gen_rate", [w, u, theta], [rate], ["w", "u", "theta"], ["rate"]),
        ca.Function("gen_outputs", [w, u, theta], [y], ["w", "u", "theta"], ["y"]),
        ca.Function("gen_relaxed_q", [w, theta], [q_relaxed], ["w", "theta"], ["q"]),
        ca.Function("gen_residual_fwd", sig + [db, du], [ca.jtimes(G, ca.vertcat(b, u), ca.vertcat(db, du))],
                    sig_names + ["db", "du"], ["dg"]),
        ca.Function("gen_outputs_fwd", [w, u, theta, dw, du],
                    [ca.jtimes(y, ca.vertcat(w, u), ca.vertcat(dw, du))], ["w", "u", "theta", "dw", "du"], ["dy"]),
        ca.Function("gen_rate_fwd", [w, u, theta, dw, du], [ca.jtimes(rate, ca.vertcat(w, u), ca.vertcat(dw, du))],
                    ["w", "u", "theta", "dw", "du"], ["drate"]),
    ]
    area = np.zeros(len(mesh.nodes))
    np.add.at(area, mesh.triangles.ravel(), np.repeat(np.abs(mesh.reference_areas) / 3, 3))
    node_of = problem.free // NODE_DOFS
    weights = np.concatenate([np.where(is_position, area[node_of] / area.sum(), 0.0), np.zeros(n_q)])
    return SheetModel(scene.name, problem, functions, names, jac_row, jac_col, weights,
                      sheet_theta_of(scene), sheet_inputs_of(scene), START_FRACTION * scene.load.pressure_Pa,
                      bool(true_mode), n_w=n + n_q, n_q=n_q, regions=tuple(z.region for z in scene.zones),
                      resolution=resolution, entry_target=entry_target)


def _outputs(problem: SheetProblem, x, L, volume_all, C_all, S_all):
    """SHEET_OUTPUT_NAMES from the free unknowns x [m, 1] (reduced/sheet_outputs.py's definitions, on
    the mesh in units of L): the signed nodal peak of w; the peak's position, the fit's stationary
    point at the node of the largest |w| (ties averaged); the volume (the whole sheet); the centre's
    slope; the smallest principal stress over the elements."""
    mesh, free = problem.mesh, problem.free
    unit = dataclasses.replace(mesh, nodes=mesh.nodes / mesh.half_length, half_length=1.0,
                               half_width=mesh.half_width / mesh.half_length)
    on_w = np.nonzero(free % NODE_DOFS == 2)[0]
    nodes = len(mesh.nodes)
    w_nodes = ca.mtimes(_scatter(free[on_w] // NODE_DOFS, on_w, (nodes, problem.size)), x)  # held nodes: 0
    top, bottom = ca.mmax(w_nodes), ca.mmin(w_nodes)
    peak = ca.if_else(top >= -bottom, top, bottom)
    rows, cols, values = [], [], []
    for i in range(nodes):
        neighbours, inverse = fit_neighbours(unit, i)
        for k in range(6):
            rows += [6 * i + k] * len(neighbours)
            cols += neighbours.tolist()
            values += inverse[k].tolist()
    fit = coo_matrix((values, (rows, cols)), shape=(6 * nodes, nodes)).tocsc()  # repeated neighbours summed
    coefficients = ca.reshape(ca.mtimes(ca.DM(fit), w_nodes), 6, nodes)
    c = [coefficients[k, :].T for k in range(6)]
    det = 4 * c[3] * c[5] - c[4] ** 2
    safe = ca.if_else(det == 0, 1, det)
    shift_x, shift_y = -(2 * c[5] * c[1] - c[4] * c[2]) / safe, -(2 * c[3] * c[2] - c[4] * c[1]) / safe
    kept = (det != 0) * (ca.sqrt(shift_x**2 + shift_y**2) <= FIT_RADIUS * element_size(unit))
    at_peak = ca.fabs(w_nodes) == ca.mmax(ca.fabs(w_nodes))
    position = [L * ca.sum1(at_peak * (ca.DM(unit.nodes[:, k]) + kept * shift)) / ca.sum1(at_peak)
                for k, shift in enumerate((shift_x, shift_y))]
    slope = ca.dot(ca.DM(slope_center_weights(unit)), w_nodes) / L
    volume = ca.sum2(volume_all) * mesh.copies
    stress = ca.mmin(smallest_principal(C_all.T, S_all.T))
    return ca.vertcat(peak, position[0], position[1], volume, slope, stress)


def write_sheet_sources(model: SheetModel, directory) -> list[str]:
    """model.c / model.h and model_data.h for the runtime built with CX_SPARSE (reduced/runtime/sparse.h);
    returns the file names."""
    directory = Path(directory)
    # the runtime sums gen_jacobian_entries into the nonzeros itself; gen_jacobian serves Python
    sizes = generate_c([f for f in model.functions if f.name() != "gen_jacobian"], directory)
    source = directory / "model.c"
    source.write_text(pair_maps(source.read_text()))
    names = [p.name for p in model.parameters]
    sp = model.pattern
    n = model.n_w
    header = [
        "/* Generated by contractile (reduced/sheet_codegen.py) from the sheet rung; do not edit. */",
        "#ifndef CONTRACTILE_MODEL_DATA_H", "#define CONTRACTILE_MODEL_DATA_H",
        "#define CX_SPARSE 1",
        f"#define CX_SCENE \"{model.scene_name}\"",
        f"#define CX_NODES {len(model.problem.mesh.nodes)}",
        f"#define CX_NW {n}", f"#define CX_NQ {model.n_q}", f"#define CX_NU {len(model.input_names)}",
        f"#define CX_NP {len(model.parameters)}", f"#define CX_NY {len(SHEET_OUTPUT_NAMES)}",
        "#define CX_KL 0", "#define CX_KU 0", f"#define CX_NNZ {len(model.jac_row)}",
        f"#define CX_THETA_FNEQ {names.index('mu_fneq_ratio')}", f"#define CX_THETA_ETA {names.index('eta_bar')}",
        f"#define CX_TRUE_MODE {int(model.true_mode)}",
        # the stability check's drift weighs a director's a, b by H / (2 L) (reduced/runtime/solver.c: drift)
        "#define CX_DIRECTORS 1", f"#define CX_THETA_HALF_LENGTH {names.index('half_length')}",
        f"#define CX_THETA_THICKNESS {names.index('thickness')}",
        c_array("int", "CX_DIRECTOR", np.concatenate([model.problem.free % NODE_DOFS >= 3, np.zeros(model.n_q, dtype=bool)])
                .astype(int)),
        "#define CX_PARAMETER_NAMES {" + ", ".join(f'"{v}"' for v in names) + "}",
        "#define CX_INPUT_NAMES {" + ", ".join(f'"{v}"' for v in model.input_names) + "}",
        # the runtime's messages name the pressure and the first zone's fields (u[1], u[2])
        "#define CX_IN_PRESSURE 0", f"#define CX_IN_MATRIX_FIELD {min(1, len(model.input_names) - 1)}",
        f"#define CX_IN_FIBER_FIELD {min(2, len(model.input_names) - 1)}",
        *(f"#define CX_OUT_{v.upper()} {k}" for k, v in enumerate(SHEET_OUTPUT_NAMES)),
        *(f"#define CX_{k.upper()} {v}" for k, v in sizes.items()),
        c_array("int", "CX_JAC_ROW", model.jac_row), c_array("int", "CX_JAC_COL", model.jac_col),
        f"#define CX_JAC_ENTRIES {len(model.entry_target)}", c_array("int", "CX_JAC_TARGET", model.entry_target),
        c_array("int", "CX_Q_INDEX", model.q_index), c_array("double", "CX_WEIGHT", model.weights),
        f"#define CX_NZ {model.n_z}", "#define CX_KB 0",
        c_array("int", "CX_Z_OF", np.where(np.arange(n) < model.n_z, np.arange(n), -1)),
        c_array("int", "CX_Z_ROWS", np.arange(model.n_z)),
        f"#define CX_SP_NNZ {sp.fill}",
        c_array("int", "CX_SP_ORDER", sp.order), c_array("int", "CX_SP_ROW_PTR", sp.row_ptr),
        c_array("int", "CX_SP_COLUMN", sp.columns), c_array("int", "CX_SP_DIAG", sp.diag),
        c_array("int", "CX_SP_POSITION", sp.position), c_array("int", "CX_SP_POSITION_T", sp.position_t),
        # the stability check factors the stiffness alone: the nonzeros of K (an equilibrium row and an
        # unknown other than q), and 1 on the q diagonals (reduced/runtime/sparse.c)
        c_array("int", "CX_SP_STIFFNESS", ((model.jac_row < model.n_z) & (model.jac_col < model.n_z)).astype(int)),
        c_array("int", "CX_SP_Q_DIAG", sp.diag[np.argsort(sp.order)[model.q_index]]),
        f"#define CX_SP_GROUPS {len(sp.groups) - 1}", f"#define CX_SP_GROUP_MAX {GROUP_MAX}",
        c_array("int", "CX_SP_GROUP", sp.groups), c_array("int", "CX_SP_GROUP_OF", sp.group_of),
        c_array("double", "CX_THETA_DEFAULT", model.theta_default),
        c_array("double", "CX_THETA_MIN", [p.minimum for p in model.parameters]),
        c_array("double", "CX_THETA_MAX", [p.maximum for p in model.parameters]),
        c_array("double", "CX_INPUT_START", model.input_start), c_array("double", "CX_W_START", np.zeros(n)),
        f"#define CX_W_START_PRESSURE {model.start_pressure!r}",
        "#endif", ""]
    (directory / "model_data.h").write_text("\n".join(header))
    return ["model.c", "model.h", "model_data.h"]
