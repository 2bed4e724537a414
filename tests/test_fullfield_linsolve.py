"""The sparse solvers agree; the choice can be forced and is checked."""

import numpy as np
import pytest
import scipy.sparse as sp

from fullfield import linsolve


def test_solvers_agree_on_a_nonsymmetric_system():
    rng = np.random.default_rng(0)
    n = 200
    K = sp.random(n, n, density=0.05, random_state=1, format="csr") + sp.eye(n, format="csr") * 5
    b = rng.standard_normal(n)
    x = linsolve.solve(K, b, "superlu")
    assert np.allclose(K @ x, b, atol=1e-10)
    if linsolve.available_solver() == "pardiso":
        assert np.allclose(linsolve.solve(K, b, "pardiso"), x, atol=1e-10)


def test_forced_solver_is_checked(monkeypatch):
    monkeypatch.setenv("CONTRACTILE_SOLVER", "mumps")
    with pytest.raises(ValueError, match="CONTRACTILE_SOLVER"):
        linsolve.available_solver()
    monkeypatch.setenv("CONTRACTILE_SOLVER", "superlu")
    assert linsolve.available_solver() == "superlu"
