"""PARDISO's memory is released with the Factorization that holds it."""

import gc

import numpy as np
import pytest
import scipy.sparse as sp

from contractile.fullfield.linsolve import Factorization, available_solver

pytestmark = pytest.mark.skipif(available_solver() != "pardiso", reason="PARDISO is not installed")


def resident_MiB() -> float:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) / 1024 for line in status if line.startswith("VmRSS:"))


def test_a_discarded_factorization_gives_back_all_of_pardisos_memory():
    """Ten LU factorizations of a nonsymmetric 3D stencil (24,000 unknowns), each discarded: the
    resident size grows by under 50 MiB in all. With only the factors released (phase 0) it grew
    by about 21 MiB per instance, 210 MiB in all; with everything released, by about 1 MiB each."""
    n = 20
    line = sp.diags([-1.0, 2.2, -1.1], [-1, 0, 1], shape=(n, n))
    eye = sp.eye(n)
    K = (sp.kron(sp.kron(line, eye), eye) + sp.kron(sp.kron(eye, line), eye) + sp.kron(sp.kron(eye, eye), line))
    K = sp.kron(K, sp.eye(3) + 0.1 * sp.eye(3, k=1)).tocsr()
    b = np.ones(K.shape[0])

    def factor_and_discard():
        factorization = Factorization("general").factor(K)
        assert np.allclose(K @ factorization.solve(b), b)
        del factorization
        gc.collect()

    factor_and_discard()  # MKL's own pools and the analysis's first allocations
    before = resident_MiB()
    for _ in range(10):
        factor_and_discard()
    assert resident_MiB() - before < 50
