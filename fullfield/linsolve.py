"""Sparse direct solvers for the nonsymmetric tangent, chosen by measurement.

One tangent solve of `circle-passive`, one thread (`python -m benchmarks.fullfield`
repeats this at every level):

| level (free dofs) | PARDISO (pypardiso, MKL) | SuperLU MMD_ATA | SuperLU COLAMD | SuperLU MMD_AT_PLUS_A |
|---|---|---|---|---|
| medium (4,812)  | —      | 0.33 s | 0.62 s | 5.1 s |
| fine (19,692)   | 0.41 s | 2.5 s  | 16 s   | 295 s |

PARDISO is the default where it is installed (it ships as wheels for x86_64);
elsewhere SuperLU with the MMD ordering of AᵀA, the best SuperLU ordering
measured. CONTRACTILE_SOLVER=superlu|pardiso forces one.
"""

from __future__ import annotations

import importlib.util
import os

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
        import pypardiso

        return pypardiso.spsolve(K, b)
    return spla.splu(K.tocsc(), permc_spec="MMD_ATA").solve(b)
