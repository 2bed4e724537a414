"""Sparse direct solvers for the nonsymmetric tangent.

PARDISO is the default where it is installed (it ships as wheels for x86_64);
elsewhere SuperLU with the MMD ordering of AᵀA, the fastest SuperLU ordering
on these tangents (docs/fullfield.md compares them). CONTRACTILE_SOLVER=superlu|pardiso
forces one.
"""

from __future__ import annotations

import ctypes
import glob
import importlib.util
import os
import sys
import weakref

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SOLVERS = ("pardiso", "superlu")


def _point_pypardiso_at_mkl() -> None:
    """Tell pypardiso where MKL's runtime is when it sits where the mkl wheel puts it
    (sys.prefix/lib): otherwise each PARDISO instance searches the whole environment for it
    (a recursive glob of site-packages, 0.22 CPU s per instance, measured), and there is one per
    Newton solve and per model (Factorization). A path the user set wins."""
    if "PYPARDISO_MKL_RT" not in os.environ:
        found = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
        if found:
            os.environ["PYPARDISO_MKL_RT"] = found[0]


_point_pypardiso_at_mkl()


def use_threads(n: int) -> None:
    """Let PARDISO (MKL) use n threads: the factorization and solve, most of a large 3D
    iteration (docs/fullfield.md gives the speed-up). The element loops stay serial."""
    if n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    os.environ["MKL_NUM_THREADS"] = str(n)  # read when MKL loads
    if "pypardiso" in sys.modules:  # already loaded: tell it
        from pypardiso.scipy_aliases import pypardiso_solver

        pypardiso_solver.libmkl.MKL_Set_Num_Threads(ctypes.c_int(n))


def available_solver() -> str:
    wanted = os.environ.get("CONTRACTILE_SOLVER")
    if wanted is not None and wanted not in SOLVERS:
        raise ValueError(f"CONTRACTILE_SOLVER must be one of {SOLVERS}, got {wanted!r}")
    has_pardiso = importlib.util.find_spec("pypardiso") is not None
    if wanted == "pardiso" and not has_pardiso:
        raise ValueError("CONTRACTILE_SOLVER=pardiso, but pypardiso is not installed")
    return "pardiso" if has_pardiso and wanted != "superlu" else "superlu"


KINDS = {"general": 11, "symmetric": -2, "positive": 2}  # PARDISO's matrix types: LU, Bunch–Kaufman LDLᵀ, Cholesky


class Factorization:
    """One sparse matrix factored once and solved with many right-hand sides.

    kind: `general` (LU), `symmetric` (K = Kᵀ to round-off: PARDISO's Bunch–Kaufman LDLᵀ of
    the upper triangle, half the memory and time of its LU, docs/fullfield.md) or `positive`
    (symmetric positive definite: Cholesky). PARDISO, its own instance, keeps its symbolic
    analysis while the sparsity pattern repeats (a Newton loop's tangents) and refactors only
    (phase 22); it holds the matrix it factored, which its solves (phase 33) read for their
    iterative refinement. SuperLU (MMD_ATA, MMD_AT_PLUS_A for the symmetric kinds) where
    PARDISO is not installed."""

    def __init__(self, kind: str = "general", solver: str | None = None):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {tuple(KINDS)}, got {kind!r}")
        self.kind, self.solver = kind, solver or available_solver()
        self._matrix = None  # what PARDISO factored (its upper triangle for the symmetric kinds)
        self._pattern = None  # (indptr, indices) of the analysed matrix
        self._superlu = None
        self._pardiso = None
        self.negative_pivots = None  # PARDISO's inertia of the last symmetric factorization (iparm 23)
        self.perturbed_pivots = 0  # iparm 14

    def factor(self, K) -> "Factorization":
        K = sp.csr_matrix(K)
        if self.solver != "pardiso":
            self._superlu = spla.splu(K.tocsc(), permc_spec="MMD_ATA" if self.kind == "general" else "MMD_AT_PLUS_A")
            return self
        pardiso = self._instance()
        K.sort_indices()
        matrix = K if self.kind == "general" else _upper_triangle(K)
        pardiso._check_A(matrix)  # CSR mode, sorted indices, no empty row
        same = (self._pattern is not None and np.array_equal(self._pattern[0], matrix.indptr)
                and np.array_equal(self._pattern[1], matrix.indices))
        pardiso.set_phase(22 if same else 12)
        if self._matrix is None:  # PARDISO's memory goes with this object (an instance never factored has none):
            # all of it (phase −1); free_memory's default, phase 0, keeps all but the factors, which
            # grew a time protocol, one instance per stage, by gigabytes at paper (docs/fullfield.md)
            weakref.finalize(self, pardiso.free_memory, True)
        pardiso._call_pardiso(matrix, np.zeros((matrix.shape[0], 1)))
        self._matrix = matrix
        if not same:
            self._pattern = (matrix.indptr.copy(), matrix.indices.copy())
        self.perturbed_pivots = int(pardiso.get_iparm(14))
        self.negative_pivots = int(pardiso.get_iparm(23)) if self.kind == "symmetric" else None
        return self

    def solve(self, b) -> np.ndarray:
        """x with K x = b for the factored K (b: one vector or columns)."""
        if self.solver != "pardiso":
            if self._superlu is None:
                raise RuntimeError("solve before factor")
            return self._superlu.solve(np.asarray(b, dtype=float))
        if self._matrix is None:
            raise RuntimeError("solve before factor")
        pardiso = self._instance()
        rhs = pardiso._check_b(self._matrix, np.asarray(b, dtype=float))
        pardiso.set_phase(33)
        return pardiso._call_pardiso(self._matrix, rhs).reshape(np.shape(b))

    def _instance(self):
        if self._pardiso is None:
            from pypardiso import PyPardisoSolver

            pardiso = PyPardisoSolver(mtype=KINDS[self.kind])
            # PARDISO's default iparm for the type (pardisoinit), but two steps of iterative
            # refinement after every solve tripled a solve's cost at paper without lowering its
            # residual (1.2e-11 either way, measured): refine only where pivots were perturbed
            # (iparm 8 = 0). The two-level factorization (iparm 24 = 1) was measured and not
            # kept: no faster on one core, more memory at paper (docs/fullfield.md)
            pardiso.libmkl.pardisoinit(pardiso.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                                       ctypes.byref(ctypes.c_int32(pardiso.mtype)),
                                       pardiso.iparm.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)))
            pardiso.set_iparm(8, 0)
            self._pardiso = pardiso
        return self._pardiso


# Preconditioned Krylov iterations a reused factorization may take before the tangent is factored
# anew: about a quarter of a factorization's cost at paper (an apply's and a factorization's
# costs: docs/fullfield.md)
KRYLOV_BUDGET = 10
# The relative residual of a correction asked for as exact (rtol None) where the preconditioner is
# not K's own factorization (TangentSolver symmetric_part): a direct solve's, about
KRYLOV_EXACT = 1e-10


class TangentSolver:
    """Newton's corrections K_k du = b with a factorization reused across iterations.

    A new tangent is first solved by a Krylov method preconditioned with the last
    factorization, to the relative residual `rtol` within KRYLOV_BUDGET iterations: CG when
    the tangent is symmetric and that factorization positive definite (its inertia), GMRES
    otherwise. Only when that fails, or when no rtol is given, is K_k factored anew and solved
    directly. The preconditioned iteration converges fast only when K_k is near the factored
    tangent (late Newton iterations: docs/fullfield.md has the measured rates)."""

    def __init__(self, symmetric: bool, solver: str | None = None, across_solves: bool = False,
                 symmetric_part: bool = False):
        """across_solves: a new Newton solve (the next stage of a time protocol) starts from the last
        factorization too, not from a new one (solver.first_forcing).
        symmetric_part: a nonsymmetric tangent's preconditioner is the LDLᵀ of its symmetric part
        (K + Kᵀ)/2, not its LU (PARDISO only): half the factor's size, so each Krylov iteration's
        solve and each factorization cost about half (docs/fullfield.md); K itself is factored only
        where GMRES with that preconditioner does not converge."""
        solver = solver or available_solver()
        self.across_solves = across_solves
        self.symmetric_part = symmetric_part and not symmetric and solver == "pardiso"
        self.factorization = Factorization("symmetric" if (symmetric or self.symmetric_part) and solver == "pardiso"
                                           else "general", solver)
        self._lu = Factorization("general", solver) if self.symmetric_part else None  # the fallback, factored rarely
        self.symmetric = symmetric
        self.factorizations = 0
        self.krylov_iterations: list[int] = []  # per Krylov solve; negative: abandoned after that many

    def solve(self, K, b, rtol: float | None = None) -> np.ndarray:
        if rtol is not None and self.factorizations:
            x = self._krylov(K, b, rtol)
            if x is not None:
                return x
        if self.symmetric_part:
            self.factorization.factor((K + K.T) * 0.5)
            self.factorizations += 1
            x = self._krylov(K, b, rtol if rtol is not None else KRYLOV_EXACT)
            if x is not None:
                return x
            self.factorizations += 1
            return self._lu.factor(K).solve(b)
        self.factorization.factor(K)
        self.factorizations += 1
        return self.factorization.solve(b)

    def _krylov(self, K, b, rtol: float) -> np.ndarray | None:
        """The preconditioned Krylov solve, or None where it does not converge within the budget;
        it stops early once its rate so far (relative residual^(1/iterations), from the third
        iteration on) would need more than the budget."""
        f = self.factorization
        preconditioner = spla.LinearOperator(K.shape, matvec=f.solve, dtype=float)
        cg = self.symmetric and f.negative_pivots == 0
        b_norm = np.linalg.norm(b)
        count = [0]

        def watch(progress):  # CG passes the iterate, GMRES its relative residual
            count[0] += 1
            residual = np.linalg.norm(b - K @ progress) / b_norm if cg else float(progress)
            if count[0] >= 3 and residual > 0 and np.log(rtol) / np.log(min(residual, 0.999) ** (1 / count[0])) > KRYLOV_BUDGET:
                raise _TooSlow

        try:
            if cg:
                x, info = spla.cg(K, b, rtol=rtol, maxiter=KRYLOV_BUDGET, M=preconditioner, callback=watch)
            else:  # right-preconditioned, K M⁻¹ y = b, x = M⁻¹ y: its residual is K x − b's (scipy's M= gave up on the
                # badly scaled tangents of the solid, its iterates' residual of the order of b's: docs/fullfield.md)
                right = spla.LinearOperator(K.shape, matvec=lambda v: K @ f.solve(v), dtype=float)
                y, info = spla.gmres(right, b, rtol=rtol, restart=KRYLOV_BUDGET, maxiter=1, callback=watch,
                                     callback_type="pr_norm")
                x = f.solve(y)
            if info == 0 and np.linalg.norm(b - K @ x) > 2 * rtol * b_norm:  # held to the true residual
                info = 1
        except _TooSlow:
            info = 1
        self.krylov_iterations.append(count[0] if info == 0 else -count[0])
        return x if info == 0 else None


class _TooSlow(Exception):
    """A Krylov solve whose rate would not reach its tolerance within the budget."""


_shared: dict = {}  # (solver, kind) -> the Factorization that solve() reuses (its analysis kept)


def solve(K, b, solver: str | None = None, symmetric: bool = False):
    """x with K x = b for a CSR matrix K. symmetric=True (K = Kᵀ, to round-off): PARDISO's
    symmetric indefinite LDLᵀ of the upper triangle (Factorization); SuperLU ignores it."""
    solver = solver or available_solver()
    kind = "symmetric" if symmetric and solver == "pardiso" else "general"
    factorization = _shared.setdefault((solver, kind), Factorization(kind, solver))
    return factorization.factor(K).solve(b)


_upper = None  # (indptr, indices, mask of the upper entries, the upper triangle's indptr and indices)


def _upper_triangle(K) -> sp.csr_matrix:
    """K's upper triangle, CSR, with the mask of its pattern kept while the pattern repeats."""
    global _upper
    if _upper is None or not (np.array_equal(_upper[0], K.indptr) and np.array_equal(_upper[1], K.indices)):
        rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
        mask = K.indices >= rows
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[mask], minlength=K.shape[0]))])
        _upper = (K.indptr.copy(), K.indices.copy(), mask, indptr, K.indices[mask])
    return sp.csr_matrix((K.data[_upper[2]], _upper[4], _upper[3]), shape=K.shape)


def pardiso_inertia(Ks) -> int:
    """Negative eigenvalues of a sparse symmetric matrix: PARDISO's LDLᵀ reports them
    (iparm 23) with the factorisation. Raises RuntimeError when pivots had to be
    perturbed (iparm 14 > 0): the count is then not certain, the matrix nearly singular."""
    factorization = Factorization("symmetric", "pardiso").factor(Ks)
    if factorization.perturbed_pivots:
        raise RuntimeError(f"{factorization.perturbed_pivots} perturbed pivots: nearly singular")
    return factorization.negative_pivots
