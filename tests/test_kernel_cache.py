"""The compiled-kernel cache under concurrent workers (a sweep's processes, app/sweep.py).

kernels.shared_library compiles into a temporary folder inside the cache and
os.replace-s the library into place, so two processes compiling the same
kernel at once each get a whole library and the cache ends with one.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from contractile.kernels import c_compiler

FUNCTIONS = 1500  # enough C that compiling takes a good part of a second: the two builds overlap
SOURCE = "\n".join(f"double f{i}(double x) {{ return x * {i} + {i % 7}; }}" for i in range(FUNCTIONS)) + \
    "\nint probe_value(void) { return 42; }\n"
BUILDER = """
import ctypes, sys, time
from contractile.kernels import shared_library
source = open(sys.argv[2]).read()
time.sleep(max(0.0, float(sys.argv[1]) - time.time()))  # both start together
start = time.perf_counter()
library = shared_library("probe", {"probe.c": source})
print(ctypes.CDLL(str(library)).probe_value(), time.perf_counter() - start)
"""


@pytest.mark.skipif(c_compiler() is None, reason="no C compiler: nothing is compiled, nothing is cached")
def test_two_processes_compiling_one_kernel_at_once_both_load_it_and_leave_one_library(tmp_path):
    source = tmp_path / "probe.c"
    source.write_text(SOURCE)
    cache = tmp_path / "cache"
    env = {**os.environ, "CONTRACTILE_CACHE": str(cache)}
    at = time.time() + 2.0
    procs = [subprocess.Popen([sys.executable, "-c", BUILDER, str(at), str(source)], env=env, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [proc.communicate(timeout=120) for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0], outputs
    values, walls = zip(*(out.split() for out, _ in outputs))
    assert values == ("42", "42")
    assert all(float(w) > 0.2 for w in walls), f"one of the two did not compile ({walls} s): no race was tested"
    left = list((cache / "kernels").iterdir())
    assert len(left) == 1 and left[0].name.startswith("probe_") and left[0].suffix == ".so", left
