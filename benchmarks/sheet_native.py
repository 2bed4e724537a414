"""The sheet rung's steady solve compiled (reduced/native_sheet.py: generated C, the runtime's sparse LU)
beside its Python path (reduced/sheet_steady.py: the compiled element kernel, scipy's SuperLU), one run.

    python benchmarks/sheet_native.py [--cases circle-zones-a:20 circle-zones-a:40 rect-a:24] [--repeats 5]

For each case, a scene and a resolution (disc rings; rectangle cells along the half-length):
the compiled steady solve's wall time (NativeSheet.steady, the library built and
loaded before the timing), median and max over `repeats`; the Python path's
(solve_steady), median over max(1, repeats // 2); the two peaks and their relative
difference; the runtime's counts (factorizations, Jacobians, residuals, stability
checks) and the sparse LU's fill and multiply-adds per factorization. Goal
(issue 31): a steady solve in ≤ 0.1 s compiled at the resolution that meets 1 %
(docs/data/sheet.json: 20 rings on the discs, 24 cells on the rectangles).
Writes docs/data/sheet_native.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet import NODE_DOFS
from contractile.reduced.sheet_codegen import generate_sheet
from contractile.reduced.sheet_steady import solve_steady
from contractile.scene import load_scene


def measure(name: str, resolution: int, repeats: int) -> dict:
    scene = load_scene(name)
    start = time.perf_counter()
    native = NativeSheet(scene, resolution)
    build_s = time.perf_counter() - start
    compiled = []
    for _ in range(repeats):
        start = time.perf_counter()
        x = native.steady()
        compiled.append(time.perf_counter() - start)
    counts = native.counters()
    python = []
    for _ in range(max(1, repeats // 2)):
        start = time.perf_counter()
        state = solve_steady(scene, resolution)
        python.append(time.perf_counter() - start)
    w = (native.problem.free % NODE_DOFS) == 2
    i = int(np.argmax(np.abs(state.x[w])))
    pattern = generate_sheet(scene, resolution).pattern
    return {
        "size": native.problem.size,
        "build_or_load_s": build_s,
        "compiled_steady_s": {"median": float(np.median(compiled)), "max": float(np.max(compiled)), "repeats": repeats},
        "python_steady_s": {"median": float(np.median(python)), "repeats": len(python)},
        "speedup": float(np.median(python) / np.median(compiled)),
        "peak_compiled_m": float(x[w][i]), "peak_python_m": float(state.x[w][i]),
        "peak_relative_difference": float(abs(x[w][i] / state.x[w][i] - 1)),
        "counts": counts,
        "lu": {"fill": pattern.fill, "multiply_adds": pattern.flops},
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["circle-zones-a:20", "rect-a:24", "circle-zones-a:40"])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    rows = {}
    for case in args.cases:
        name, resolution = case.split(":")
        resolution = int(resolution)
        rows.setdefault(name, {})[str(resolution)] = row = measure(name, resolution, args.repeats)
        print(f"{name} at {resolution}: {row['size']} unknowns, compiled {row['compiled_steady_s']['median']:.3f} s "
              f"(max {row['compiled_steady_s']['max']:.3f}), Python {row['python_steady_s']['median']:.3f} s, "
              f"×{row['speedup']:.2f}, peaks differ by {row['peak_relative_difference']:.1e}; {row['counts']}",
              flush=True)
    from record import write_record

    path = write_record("sheet_native", {"scenes": rows, "load_average_before": load_before, "goal_s": 0.1})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
