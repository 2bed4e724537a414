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

HALF_LENGTH = Parameter("half_length", "m", "mm", "the disc's radius or the rectangle's half-length (the mesh scales "
                        "with it)", 1e-6, 10.0)
SHEET_PARAMETERS = tuple(HALF_LENGTH if p.name == "radius" else p for p in PARAMETERS)  # same positions as PARAMETERS
SHEET_OUTPUT_NAMES = ("peak_deflection", "volume", "min_principal_stress")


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
    n_w: int = 0  # the free unknowns

    def function(self, name: str) -> ca.Function:
        return next(f for f in self.functions if f.name() == name)

    @cached_property
    def pattern(self) -> SparsePattern:
        return sparse_pattern(self.jac_row, self.jac_col, self.n_w)


START_FRACTION = 1e-3  # the load path's start: the flat sheet at 1e-3 of the pressure (the plate regime)


def _load_jacobian(bottom, loc, pressure):
    """∂f/∂loc of the pressure's force f = Bᵀ F(b), b = bottom(loc) the bottom face's corners, B = ∂b/∂loc,
    F(b) = p n a / 3 per corner: the Hessian of b·F̄ with F̄ held, then F̄ = F(b), plus Bᵀ (∂F/∂b) B
    (the same as CasADi's Jacobian of f to round-off, in fewer instructions)."""
    b, held = ca.SX.sym("b", 9), ca.SX.sym("F", 9)
    corner = pressure * ca.cross(b[3:6] - b[0:3], b[6:9] - b[0:3]) / 6
    F = ca.vertcat(corner, corner, corner)
    B = ca.jacobian(bottom, loc)
    curvature = ca.substitute(ca.hessian(ca.dot(bottom, held), loc)[0], held, ca.substitute(F, b, bottom))
    return curvature + B.T @ ca.substitute(ca.jacobian(F, b), b, bottom) @ B


@lru_cache(maxsize=1)
def element_parts() -> dict[str, ca.Function]:
    """reduced/sheet.py's element as the three Functions the C calls, each with only what it needs and
    its common subexpressions shared: the residual ∂E/∂loc − f_p; its Jacobian as E's Hessian (CasADi's
    symmetric forward-over-reverse, fewer instructions than the residual's Jacobian: docs/reduced.md)
    minus the load's Jacobian, column-major; and the outputs (volume, C2, S2)."""
    symbols = element_symbols()
    energy, load, kinematics = energy_and_load(*symbols)
    loc = symbols[0]
    jacobian = ca.reshape(ca.densify(ca.hessian(energy, loc)[0] - _load_jacobian(kinematics["bottom"], loc,
                                                                                 symbols[8])), 225, 1)
    element = element_function()
    outputs = element.call(symbols)
    names, inputs = element.name_out(), element.name_in()

    def function(name, expressions, out_names):
        return ca.Function(name, symbols, ca.cse(expressions), inputs, out_names)

    return {"residual": function("sheet_element_residual", [ca.gradient(energy, loc) - load], ["residual"]),
            "jacobian": function("sheet_element_jacobian", [jacobian], ["jacobian"]),
            "outputs": function("sheet_element_outputs", [outputs[names.index(k)] for k in ("volume", "C2", "S2")],
                                ["volume", "C2", "S2"])}


def _scatter(index_rows, index_cols, shape) -> ca.DM:
    """The 0/1 matrix of `shape` with ones at (index_rows[k], index_cols[k]): a gather or a summing scatter."""
    return ca.DM(ca.Sparsity.triplet(shape[0], shape[1], [int(v) for v in index_rows], [int(v) for v in index_cols]),
                 1.0)


def generate_sheet(scene, resolution: int) -> SheetModel:
    """The sheet rung of `scene` at `resolution` (SheetProblem.from_scene) as the runtime's Functions."""
    problem = SheetProblem.from_scene(scene, resolution, relaxed=True)
    rung = SheetRung(problem)
    mesh, m, n = problem.mesh, len(problem.mesh.triangles), problem.size
    zones = element_zones(scene, problem)
    names = sheet_input_names(scene)
    true_mode = law.field_mode_flag(scene.load.field_mode)

    w, u, theta = ca.MX.sym("w", n), ca.MX.sym("u", len(names)), ca.MX.sym("theta", len(SHEET_PARAMETERS))
    b, c = ca.MX.sym("b", 0), ca.MX.sym("c")
    named = {p.name: theta[i] for i, p in enumerate(SHEET_PARAMETERS)}
    mu, L, H = named["mu"], named["half_length"], named["thickness"]
    p_law = law_vector_of({**named, "radius": L}, scene.material, true_mode)
    is_position = (problem.free % NODE_DOFS) < 3
    scale = ca.DM(is_position.astype(float)) * L + ca.DM((~is_position).astype(float))
    x = w * scale
    # the element unknowns: their free unknown's x, 0 where held
    dofs = rung.element_dofs  # (m, 15) global unknowns of each element
    select = rung.free_index  # global -> free index, −1 held
    flat = select[dofs.ravel()]
    kept = np.nonzero(flat >= 0)[0]
    gather = _scatter(kept, flat[kept], (15 * m, n))
    loc = ca.reshape(ca.mtimes(gather, x), 15, m)
    X = ca.DM((mesh.nodes[mesh.triangles].reshape(m, 6) / mesh.half_length).T) * L
    a0 = ca.DM(problem.a0.T)
    inside = zones >= 0
    Em_sel = _scatter(np.nonzero(inside)[0], 1 + 2 * zones[inside], (m, len(names)))
    Ef_sel = _scatter(np.nonzero(inside)[0], 2 + 2 * zones[inside], (m, len(names)))
    Em, Ef = ca.mtimes(Em_sel, u).T, ca.mtimes(Ef_sel, u).T
    q = ca.DM.zeros(LAYERS)

    parts = element_parts()
    args = [loc, X, H, a0, Em, Ef, q, p_law, u[0]]
    residual_all = parts["residual"].map(m)(*args)
    jacobian_all = parts["jacobian"].map(m)(*args)
    volume_all, C_all, S_all = parts["outputs"].map(m)(*args)

    # residual: sum over element entries into the free unknowns
    sum_r = _scatter(flat[kept], kept, (n, 15 * m))
    G = ca.mtimes(sum_r, ca.vec(residual_all)) * scale / (mu * H * L * L)
    # Jacobian: element entry k of the column-major 15×15 is (k % 15, k // 15)
    e_idx = np.repeat(np.arange(m), 225)
    k_idx = np.tile(np.arange(225), m)
    r_free, c_free = select[dofs[e_idx, k_idx % 15]], select[dofs[e_idx, k_idx // 15]]
    keep = np.nonzero((r_free >= 0) & (c_free >= 0))[0]
    K = coo_matrix((np.ones(len(keep)), (r_free[keep], c_free[keep])), shape=(n, n)).tocsc()
    K.sum_duplicates()
    K.sort_indices()
    sp = ca.Sparsity(n, n, K.indptr.tolist(), K.indices.tolist())
    K.data = np.arange(K.nnz, dtype=float) + 1
    position = np.asarray(K[r_free[keep], c_free[keep]]).ravel().astype(int) - 1
    sum_j = _scatter(position, keep, (K.nnz, 225 * m))
    jac_row, jac_col = (np.array(v) for v in sp.get_triplet())
    pos_row, pos_col = is_position[jac_row].astype(float), is_position[jac_col].astype(float)
    factor = (ca.DM(1 - pos_row) + ca.DM(pos_row) * L) * (ca.DM(1 - pos_col) + ca.DM(pos_col) * L) / (mu * H * L * L)
    J = ca.MX(sp, ca.mtimes(sum_j, ca.vec(jacobian_all)) * factor)

    # outputs: the signed nodal peak of w, the volume (the whole sheet), the smallest principal stress
    w_nodes = x[np.nonzero(problem.free % NODE_DOFS == 2)[0].tolist()]
    top, bottom = ca.mmax(w_nodes), ca.mmin(w_nodes)
    peak = ca.if_else(top >= -bottom, top, bottom)
    volume = ca.sum2(volume_all) * mesh.copies
    stress = ca.mmin(smallest_principal(C_all.T, S_all.T))
    y = ca.vertcat(peak, volume, stress)

    rate = ca.MX(0, 1)
    dw, db, du = ca.MX.sym("dw", n), ca.MX.sym("db", 0), ca.MX.sym("du", len(names))
    sig, sig_names = [w, b, c, u, theta], ["w", "b", "c", "u", theta.name()]
    functions = [
        ca.Function("gen_residual", sig, [G, rate], sig_names, ["g", "rate"]),
        ca.Function("gen_jacobian", sig, [J], sig_names, ["J"]),
        ca.Function("gen_jacobian_c", [w, u, theta], [ca.MX(sp, 0)], ["w", "u", "theta"], ["J_c"]),
        ca.Function("gen_rate", [w, u, theta], [rate], ["w", "u", "theta"], ["rate"]),
        ca.Function("gen_outputs", [w, u, theta], [y], ["w", "u", "theta"], ["y"]),
        ca.Function("gen_relaxed_q", [w, theta], [rate], ["w", "theta"], ["q"]),
        ca.Function("gen_residual_fwd", sig + [db, du], [ca.jtimes(G, u, du)], sig_names + ["db", "du"], ["dg"]),
        ca.Function("gen_outputs_fwd", [w, u, theta, dw, du],
                    [ca.jtimes(y, ca.vertcat(w, u), ca.vertcat(dw, du))], ["w", "u", "theta", "dw", "du"], ["dy"]),
        ca.Function("gen_rate_fwd", [w, u, theta, dw, du], [rate], ["w", "u", "theta", "dw", "du"], ["drate"]),
    ]
    area = np.zeros(len(mesh.nodes))
    np.add.at(area, mesh.triangles.ravel(), np.repeat(np.abs(mesh.reference_areas) / 3, 3))
    node_of = problem.free // NODE_DOFS
    weights = np.where(is_position, area[node_of] / area.sum(), 0.0)
    return SheetModel(scene.name, problem, functions, names, jac_row, jac_col, weights,
                      sheet_theta_of(scene), sheet_inputs_of(scene), START_FRACTION * scene.load.pressure_Pa,
                      bool(true_mode), n_w=n)


def write_sheet_sources(model: SheetModel, directory) -> list[str]:
    """model.c / model.h and model_data.h for the runtime built with CX_SPARSE (reduced/runtime/sparse.h)."""
    directory = Path(directory)
    sizes = generate_c(model.functions, directory)
    names = [p.name for p in model.parameters]
    sp = model.pattern
    n = model.n_w
    header = [
        "/* Generated by contractile (reduced/sheet_codegen.py) from the sheet rung; do not edit. */",
        "#ifndef CONTRACTILE_MODEL_DATA_H", "#define CONTRACTILE_MODEL_DATA_H",
        "#define CX_SPARSE 1",
        f"#define CX_SCENE \"{model.scene_name}\"",
        f"#define CX_NODES {len(model.problem.mesh.nodes)}",
        f"#define CX_NW {n}", "#define CX_NQ 0", f"#define CX_NU {len(model.input_names)}",
        f"#define CX_NP {len(model.parameters)}", f"#define CX_NY {len(SHEET_OUTPUT_NAMES)}",
        "#define CX_KL 0", "#define CX_KU 0", f"#define CX_NNZ {len(model.jac_row)}",
        f"#define CX_THETA_FNEQ {names.index('mu_fneq_ratio')}", f"#define CX_THETA_ETA {names.index('eta_bar')}",
        f"#define CX_TRUE_MODE {int(model.true_mode)}",
        "#define CX_PARAMETER_NAMES {" + ", ".join(f'"{v}"' for v in names) + "}",
        "#define CX_INPUT_NAMES {" + ", ".join(f'"{v}"' for v in model.input_names) + "}",
        # the runtime's messages name the pressure and the first zone's fields (u[1], u[2])
        "#define CX_IN_PRESSURE 0", f"#define CX_IN_MATRIX_FIELD {min(1, len(model.input_names) - 1)}",
        f"#define CX_IN_FIBER_FIELD {min(2, len(model.input_names) - 1)}",
        *(f"#define CX_OUT_{v.upper()} {k}" for k, v in enumerate(SHEET_OUTPUT_NAMES)),
        *(f"#define CX_{k.upper()} {v}" for k, v in sizes.items()),
        c_array("int", "CX_JAC_ROW", model.jac_row), c_array("int", "CX_JAC_COL", model.jac_col),
        c_array("int", "CX_Q_INDEX", []), c_array("double", "CX_WEIGHT", model.weights),
        f"#define CX_NZ {n}", "#define CX_KB 0",
        c_array("int", "CX_Z_OF", np.arange(n)), c_array("int", "CX_Z_ROWS", np.arange(n)),
        f"#define CX_SP_NNZ {sp.fill}",
        c_array("int", "CX_SP_ORDER", sp.order), c_array("int", "CX_SP_ROW_PTR", sp.row_ptr),
        c_array("int", "CX_SP_COLUMN", sp.columns), c_array("int", "CX_SP_DIAG", sp.diag),
        c_array("int", "CX_SP_POSITION", sp.position), c_array("int", "CX_SP_POSITION_T", sp.position_t),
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
