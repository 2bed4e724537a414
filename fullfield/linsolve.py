"""Sparse direct solvers for the nonsymmetric tangent.

PARDISO is the default where it is installed (it ships as wheels for x86_64);
elsewhere SuperLU with the MMD ordering of AᵀA, the fastest SuperLU ordering
on these tangents (docs/fullfield.md compares them). CONTRACTILE_SOLVER=superlu|pardiso
forces one.
"""

from __future__ import annotations

import importlib.util
import os

from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SOLVERS = ("pardiso", "superlu")


def available_solver() -> str:
    wanted = os.environ.get("CONTRACTILE_SOLVER")
    if wanted is not None and wanted not in SOLVERS:
        raise ValueError(f"CONTRACTILE_SOLVER must be one of {SOLVERS}, got {wanted!r}")
    has_pardiso = importlib.util.find_spec("pypardiso") is not None
    if wanted == "pardiso" and not has_pardiso:
        raise ValueError("CONTRACTILE_SOLVER=pardiso, but pypardiso is not installed")
    return "pardiso" if has_pardiso and wanted != "superlu" else "superlu"


def solve(K, b, solver: str | None = None):
    """x with K x = b for a CSR matrix K."""
    solver = solver or available_solver()
    if solver == "pardiso":
        return _pardiso_solve(K, b)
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


@lru_cache(maxsize=1)
def _symmetric_pardiso():
    """A PARDISO instance for real symmetric indefinite matrices (mtype −2, Bunch–Kaufman)."""
    from pypardiso import PyPardisoSolver

    return PyPardisoSolver(mtype=-2)


def pardiso_inertia(Ks) -> int:
    """Negative eigenvalues of a sparse symmetric matrix: PARDISO's LDLᵀ reports them
    (iparm 23) with the factorisation. Raises RuntimeError when pivots had to be
    perturbed (iparm 14 > 0): the count is then not certain, the matrix nearly singular."""
    pardiso = _symmetric_pardiso()
    upper = sp.triu(Ks, format="csr")
    upper.sort_indices()
    pardiso.set_phase(12)
    pardiso._call_pardiso(upper, np.zeros((Ks.shape[0], 1)))
    perturbed, negative = int(pardiso.get_iparm(14)), int(pardiso.get_iparm(23))
    pardiso.free_memory()
    if perturbed:
        raise RuntimeError(f"{perturbed} perturbed pivots: nearly singular")
    return negative