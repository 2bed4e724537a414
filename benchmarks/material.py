"""Material points per second for stress + consistent tangent, one core.

    python benchmarks/material.py [--points N] [--repeats R]

Goal: >= 1e6 points/s with the compiled kernel. Prints the median
over R repeats for each backend (by wall and by CPU time), measured in one run, and their ratio, and
writes them to docs/data/material.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from contractile.kernels import Kernel
from contractile.law import solid_point_function
from contractile.params import Material


def random_points(n: int, seed: int = 0) -> tuple:
    rng = np.random.default_rng(seed)
    F = np.eye(3).ravel() + 0.2 * rng.standard_normal((n, 9))
    a0 = rng.standard_normal((n, 3))
    a0 /= np.linalg.norm(a0, axis=1, keepdims=True)
    q = 0.05 * rng.standard_normal(n)
    p = Material().law_vector("true")
    return (F, a0, [0.0, 0.0, 1.0], q, 0.04, 1e7, 1.2e7, p)


def points_per_second(kernel: Kernel, args: tuple, repeats: int) -> tuple[float, float, float, float]:
    """Median, slowest and fastest rate over the repeats by wall time, and the median by the
    process's CPU time (the steadier on a shared machine) [points/s]."""
    n = args[0].shape[0]
    times, cpus = [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        kernel(*args)
        times.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return n / statistics.median(times), n / max(times), n / min(times), n / statistics.median(cpus)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=7)
    opts = parser.parse_args(argv)
    function = solid_point_function()
    args = random_points(opts.points)
    print(f"solid point kernel: {function.n_instructions()} instructions, P (9) + dP/dF (81) + Ψ per point")
    compiled = Kernel(function, backend="c")
    rate_c = points_per_second(compiled, args, opts.repeats)
    small = tuple(a[: opts.points // 20] if isinstance(a, np.ndarray) and a.shape[0] == opts.points else a for a in args)
    rate_casadi = points_per_second(Kernel(function, backend="casadi"), small, max(3, opts.repeats // 2))
    print(f"{'backend':<10}{'points/s (median)':>20}{'slowest':>12}{'fastest':>12}")
    for name, (median, slow, fast, cpu) in (("c", rate_c), ("casadi", rate_casadi)):
        print(f"{name:<10}{median:>20.3e}{slow:>12.3e}{fast:>12.3e}   (by CPU time {cpu:.3e})")
    print(f"compiled / casadi map: {rate_c[0] / rate_casadi[0]:.1f}x; goal >= 1e6 points/s: "
          f"{'met' if rate_c[0] >= 1e6 else 'NOT met'} by wall time, {'met' if rate_c[3] >= 1e6 else 'NOT met'} by CPU "
          "time (medians; a shared host's load moves the wall time most)")
    from record import write_record

    print("wrote", write_record("material", {
        "points": opts.points, "repeats": opts.repeats, "instructions": function.n_instructions(),
        "compiled_points_per_s": dict(zip(("median", "slowest", "fastest", "median_by_cpu_time"), rate_c)),
        "casadi_map_points_per_s": dict(zip(("median", "slowest", "fastest", "median_by_cpu_time"), rate_casadi)),
        "ratio_of_medians": rate_c[0] / rate_casadi[0]}))


if __name__ == "__main__":
    main()
