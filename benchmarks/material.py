"""Material points per second for stress + consistent tangent, one core.

    python benchmarks/material.py [--points N] [--repeats R] [--record NAME]

Goal (issue 25): >= 1.5e6 points/s on one core with the compiled kernel. Prints the median
over R repeats for each backend, measured in one run, and their ratio, in wall time and in
the process's CPU time (the cost on one core when a shared host is oversubscribed, where wall
time also counts the waiting). `--record NAME` writes docs/data/NAME.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from contractile.kernels import NATIVE_FLAGS, Kernel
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


def points_per_second(kernel: Kernel, args: tuple, repeats: int, clock=time.perf_counter) -> tuple[float, float, float]:
    """Median, slowest and fastest rate over the repeats [points/s], by `clock`."""
    n = args[0].shape[0]
    times = []
    for _ in range(repeats):
        start = clock()
        kernel(*args)
        times.append(clock() - start)
    return n / statistics.median(times), n / max(times), n / min(times)


def compare_flags(function, args: tuple, repeats: int) -> dict:
    """Median CPU-time rates of the one-point loop compiled with -O3 alone and with NATIVE_FLAGS,
    and of the kernel in use (`default`: the four-point loop where it builds), timed alternately
    so that all see the same host."""
    import ctypes

    from contractile.kernels import shared_library
    from contractile.pointloop import one_point_source

    kernels = {"default": Kernel(function, backend="c")}
    for key, flags in (("O3", ("-O3",)), ("native", NATIVE_FLAGS)):
        kernel = Kernel(function, backend="c")
        library = ctypes.CDLL(str(shared_library(function.name(), {"kernel.c": one_point_source(function)}, flags)))
        kernel._eval_many, kernel._library = library.contractile_eval_many, library
        kernel._eval_many.restype = ctypes.c_int
        kernels[key] = kernel
    times = {key: [] for key in kernels}
    for _ in range(repeats):
        for key, kernel in kernels.items():
            start = time.process_time()
            kernel(*args)
            times[key].append(time.process_time() - start)
    return {key: args[0].shape[0] / statistics.median(t) for key, t in times.items()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--record", metavar="NAME", help="write the figures to docs/data/NAME.json")
    parser.add_argument("--flags", action="store_true",
                        help="also time the kernel compiled with -O3 alone against the default flags, alternating (CPU time)")
    opts = parser.parse_args(argv)
    function = solid_point_function()
    args = random_points(opts.points)
    print(f"solid point kernel: {function.n_instructions()} instructions, P (9) + dP/dF (81) + Ψ per point")
    compiled = Kernel(function, backend="c")
    rate_c = points_per_second(compiled, args, opts.repeats)
    cpu_c = points_per_second(compiled, args, opts.repeats, time.process_time)
    small = tuple(a[: opts.points // 20] if isinstance(a, np.ndarray) and a.shape[0] == opts.points else a for a in args)
    rate_casadi = points_per_second(Kernel(function, backend="casadi"), small, max(3, opts.repeats // 2))
    print(f"{'backend':<10}{'points/s (median)':>20}{'slowest':>12}{'fastest':>12}")
    for name, (median, slow, fast) in (("c", rate_c), ("casadi", rate_casadi)):
        print(f"{name:<10}{median:>20.3e}{slow:>12.3e}{fast:>12.3e}")
    print(f"{'c (CPU)':<10}{cpu_c[0]:>20.3e}{cpu_c[1]:>12.3e}{cpu_c[2]:>12.3e}")
    print(f"compiled / casadi map: {rate_c[0] / rate_casadi[0]:.1f}x; goal >= 1.5e6 points/s: "
          f"{'met' if max(rate_c[0], cpu_c[0]) >= 1.5e6 else 'NOT met'} (median; a shared host's load moves single runs by up to 2x)")
    flags = compare_flags(function, args, opts.repeats) if opts.flags else None
    if flags:
        print(f"CPU-time rate, one point at a time, -O3: {flags['O3']:.3e}, {' '.join(NATIVE_FLAGS)}: {flags['native']:.3e} "
              f"({flags['native'] / flags['O3']:.2f}x); the kernel in use ({compiled.lanes} points at once): "
              f"{flags['default']:.3e} ({flags['default'] / flags['native']:.2f}x)")
    if opts.record:
        from record import write_record
        write_record(opts.record, {"instructions": function.n_instructions(), "points": opts.points, "flags": flags,
                                   "lanes": compiled.lanes,
                                   "compiled_points_per_s": dict(zip(("median", "slowest", "fastest"), rate_c)),
                                   "compiled_points_per_cpu_s": dict(zip(("median", "slowest", "fastest"), cpu_c)),
                                   "casadi_points_per_s": dict(zip(("median", "slowest", "fastest"), rate_casadi))})


if __name__ == "__main__":
    main()
