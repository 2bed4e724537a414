"""The vectorised kernel: compiled C and CasADi's map give the same numbers."""

import numpy as np
import pytest

from contractile.kernels import Kernel
from contractile.law import solid_point_function
from sources import load_script

random_points = load_script("benchmarks/material.py").random_points


@pytest.mark.parametrize("n", [1, 3, 6, 50])
def test_compiled_and_casadi_backends_agree(n):
    """Also where the point count leaves the four-point loop's last pass part empty."""
    args = random_points(n, seed=3)
    compiled = Kernel(solid_point_function(), backend="c")
    mapped = Kernel(solid_point_function(), backend="casadi")
    assert compiled.backend == "c" and mapped.backend == "casadi"
    for a, b in zip(compiled(*args), mapped(*args)):
        assert np.allclose(a, b, rtol=1e-13, atol=1e-9)


def test_single_row_inputs_broadcast_to_every_point():
    args = random_points(7, seed=4)
    P, A, psi = Kernel(solid_point_function())(*args)
    assert P.shape == (7, 9) and A.shape == (7, 81) and psi.shape == (7, 1)
    one = Kernel(solid_point_function())(args[0][2], args[1][2], *args[2:3], args[3][2], *args[4:])
    assert np.allclose(one[0][0], P[2], rtol=1e-14)


def test_wrong_shapes_are_named():
    kernel = Kernel(solid_point_function())
    args = list(random_points(5))
    args[1] = np.ones((5, 2))
    with pytest.raises(ValueError, match="a0"):
        kernel(*args)
    args = list(random_points(5))
    args[3] = np.zeros(4)
    with pytest.raises(ValueError, match="q"):
        kernel(*args)


def test_the_four_point_loop_serves_the_law_where_the_cpu_has_avx2():
    """contractile/kernels.py rewrites the law's statements on four points at once (GCC's vector
    types, glibc's libmvec); on x86_64 Linux with AVX2 that is the loop in use, elsewhere the one-point loop."""
    import platform
    from pathlib import Path

    cpuinfo = Path("/proc/cpuinfo")
    has_avx2 = cpuinfo.exists() and " avx2" in cpuinfo.read_text()
    lanes = Kernel(solid_point_function(), backend="c").lanes
    assert lanes == (4 if has_avx2 and platform.machine() == "x86_64" else 1)  # without AVX2, the one-point loop
