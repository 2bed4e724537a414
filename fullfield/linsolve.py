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

from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SOLVERS = ("pardiso", "superlu")


def _point_pypardiso_at_mkl() -> None:
    """Tell pypardiso where MKL's runtime is when it sits where the mkl wheel puts it
    (sys.prefix/lib): otherwise each PARDISO instance searches the whole environment for it
    (a recursive glob of site-packages, 1.7 s per instance, measured). A path the user set wins."""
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


def solve(K, b, solver: str | None = None, symmetric: bool = False):
    """x with K x = b for a CSR matrix K. symmetric=True (K = Kᵀ, to round-off): PARDISO's
    symmetric indefinite LDLᵀ of the upper triangle, half the memory and time of its LU
    (docs/fullfield.md); SuperLU ignores it."""
    solver = solver or available_solver()
    if solver == "pardiso":
        return _pardiso_symmetric_solve(K, b) if symmetric else _pardiso_solve(K, b)
    return spla.splu(K.tocsc(), permc_spec="MMD_ATA").solve(b)


_analysed_pattern = None  # (indptr, indices) whose symbolic analysis pypardiso's shared instance holds


def _pardiso_solve(K, b):
    """PARDISO through pypardiso's shared instance (pypardiso keeps one: several crash on some
    platforms). A Newton loop's tangents share one sparsity pattern, so the symbolic analysis
    (phase 11) is redone only when the pattern changes, otherwise PARDISO refactors and solves
    (phase 23); pypardiso.spsolve analyses every time (docs/fullfield.md has the saving).
    Uses pypardiso's _check_A, _check_b and
    _call_pardiso (tests/test_fullfield_linsolve.py holds the answers to SuperLU's)."""
    global _analysed_pattern
    from pypardiso.scipy_aliases import pypardiso_solver as pardiso

    K = K.tocsr()
    pardiso._check_A(K)  # sorts the indices, sets CSR mode
    rhs = pardiso._check_b(K, np.asarray(b, dtype=float))
    same = (_analysed_pattern is not None and np.array_equal(_analysed_pattern[0], K.indptr)
            and np.array_equal(_analysed_pattern[1], K.indices))
    pardiso.remove_stored_factorization()  # pypardiso's own record no longer describes what PARDISO holds
    pardiso.set_phase(23 if same else 13)
    x = pardiso._call_pardiso(K, rhs)
    _analysed_pattern = (K.indptr.copy(), K.indices.copy())
    return x.reshape(np.shape(b))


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


_symmetric_analysed = None  # the upper triangle's pattern whose analysis the symmetric instance holds


def _pardiso_symmetric_solve(K, b):
    """PARDISO mtype −2 (Bunch–Kaufman LDLᵀ) on K's upper triangle; the analysis kept as in
    _pardiso_solve."""
    global _symmetric_analysed
    pardiso = _symmetric_pardiso()
    K = K.tocsr()
    K.sort_indices()
    upper = _upper_triangle(K)
    pardiso._check_A(upper)  # CSR mode
    rhs = pardiso._check_b(upper, np.asarray(b, dtype=float))
    same = _symmetric_analysed is not None and _symmetric_analysed is _upper
    pardiso.set_phase(23 if same else 13)
    x = pardiso._call_pardiso(upper, rhs)
    _symmetric_analysed = _upper
    return x.reshape(np.shape(b))


@lru_cache(maxsize=1)
def _symmetric_pardiso():
    """A PARDISO instance for real symmetric indefinite matrices (mtype −2, Bunch–Kaufman)."""
    from pypardiso import PyPardisoSolver

    return PyPardisoSolver(mtype=-2)


def pardiso_inertia(Ks) -> int:
    """Negative eigenvalues of a sparse symmetric matrix: PARDISO's LDLᵀ reports them
    (iparm 23) with the factorisation. Raises RuntimeError when pivots had to be
    perturbed (iparm 14 > 0): the count is then not certain, the matrix nearly singular."""
    global _symmetric_analysed
    pardiso = _symmetric_pardiso()
    _symmetric_analysed = None  # its analysis is replaced here, then freed
    upper = sp.triu(Ks, format="csr")
    upper.sort_indices()
    pardiso.set_phase(12)
    pardiso._call_pardiso(upper, np.zeros((Ks.shape[0], 1)))
    perturbed, negative = int(pardiso.get_iparm(14)), int(pardiso.get_iparm(23))
    pardiso.free_memory()
    if perturbed:
        raise RuntimeError(f"{perturbed} perturbed pivots: nearly singular")
    return negative