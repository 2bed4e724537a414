"""The sheet rung's steady solve compiled (reduced/native_sheet.py: generated C, the runtime's sparse LU)
beside its Python path (reduced/sheet_steady.py: the compiled element kernel, scipy's SuperLU), one run.

    python benchmarks/sheet_native.py [--cases circle-zones-a:20 circle-zones-a:40 rect-a:24] [--repeats 5]
                                      [--before d4a0986]

For each case, a scene and a resolution (disc rings; rectangle cells along the half-length):
the compiled steady solve's wall time (NativeSheet.steady, the library built and
loaded before the timing), median and max over `repeats`; the Python path's
(solve_steady), median over max(1, repeats // 2); the two peaks and their relative
difference; the runtime's counts (factorizations, Jacobians, residuals, stability
checks) and the sparse LU's fill and multiply-adds per factorization. Goal
(issue 31): a steady solve in ≤ 0.1 s compiled at the resolution that meets 1 %
(docs/data/sheet.json: 20 rings on the discs, 24 cells on the rectangles).
Before and after in one run: the compiled steady solve as the code at --before builds it
(benchmarks/fmu_before.py lays that commit out; its library built before the timing), its
wall and CPU times and counts beside this checkout's ('none': no before).
Writes docs/data/sheet_native.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet import NODE_DOFS
from contractile.reduced.sheet_codegen import generate_sheet
from contractile.reduced.sheet_steady import solve_steady
from contractile.scene import load_scene
from fmu_before import install

# the compiled steady solve of the package on PYTHONPATH (the before), its times and counts as JSON
BEFORE = """
import json, sys, time
from contractile.reduced.native_sheet import NativeSheet
from contractile.scene import load_scene
native = NativeSheet(load_scene(sys.argv[1]), int(sys.argv[2]))
walls, cpus = [], []
for _ in range(int(sys.argv[3])):
    wall, cpu = time.perf_counter(), time.process_time()
    native.steady()
    walls.append(time.perf_counter() - wall)
    cpus.append(time.process_time() - cpu)
print(json.dumps({"walls_s": walls, "cpus_s": cpus, "counts": native.counters(),
                  "peak_m": native.outputs()["peak_deflection"]}))
"""


def measure_before(site: Path, name: str, resolution: int, repeats: int) -> dict:
    paths = [str(site), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}
    out = subprocess.run([sys.executable, "-S", "-c", BEFORE, name, str(resolution), str(repeats)], check=True,
                         env=env, capture_output=True, text=True).stdout
    run = json.loads(out.strip().splitlines()[-1])
    return {"compiled_steady_s": {"median": float(np.median(run["walls_s"])), "max": float(np.max(run["walls_s"])),
                                  "repeats": repeats},
            "compiled_steady_cpu_s": float(np.median(run["cpus_s"])), "counts": run["counts"], "peak_m": run["peak_m"]}


def measure(name: str, resolution: int, repeats: int, site: Path | None) -> dict:
    scene = load_scene(name)
    start = time.perf_counter()
    native = NativeSheet(scene, resolution)
    build_s = time.perf_counter() - start
    compiled, cpus = [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        x = native.steady()
        compiled.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    counts = native.counters()
    python = []
    for _ in range(max(1, repeats // 2)):
        start = time.perf_counter()
        state = solve_steady(scene, resolution)
        python.append(time.perf_counter() - start)
    w = (native.problem.free % NODE_DOFS) == 2
    i = int(np.argmax(np.abs(state.x[w])))
    pattern = generate_sheet(scene, resolution).pattern
    before = measure_before(site, name, resolution, repeats) if site is not None else None
    return {
        "size": native.problem.size,
        "build_or_load_s": build_s,
        "compiled_steady_s": {"median": float(np.median(compiled)), "max": float(np.max(compiled)), "repeats": repeats},
        "compiled_steady_cpu_s": float(np.median(cpus)),
        "before": before,
        "speedup_over_before": before and before["compiled_steady_s"]["median"] / float(np.median(compiled)),
        "speedup_over_before_cpu": before and before["compiled_steady_cpu_s"] / float(np.median(cpus)),
        "peak_relative_difference_before": before and float(abs(native.outputs()["peak_deflection"] / before["peak_m"] - 1)),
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
    parser.add_argument("--before", default="d4a0986", help="the commit whose compiled sheet is the before ('none')")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        site = install(args.before, Path(tmp, "before")) if args.before != "none" else None
        for case in args.cases:
            name, resolution = case.split(":")
            resolution = int(resolution)
            rows.setdefault(name, {})[str(resolution)] = row = measure(name, resolution, args.repeats, site)
            print(f"{name} at {resolution}: {row['size']} unknowns, compiled {row['compiled_steady_s']['median']:.3f} s "
                  f"(max {row['compiled_steady_s']['max']:.3f}, CPU {row['compiled_steady_cpu_s']:.3f}), Python "
                  f"{row['python_steady_s']['median']:.3f} s, ×{row['speedup']:.2f}, peaks differ by "
                  f"{row['peak_relative_difference']:.1e}; {row['counts']}", flush=True)
            if row["before"]:
                b = row["before"]
                print(f"  before ({args.before}): {b['compiled_steady_s']['median']:.3f} s (CPU {b['compiled_steady_cpu_s']:.3f}),"
                      f" ×{row['speedup_over_before']:.1f} (CPU ×{row['speedup_over_before_cpu']:.1f}), peaks differ by "
                      f"{row['peak_relative_difference_before']:.1e}; {b['counts']}", flush=True)
    load_after = os.getloadavg()[0]
    from record import write_record

    path = write_record("sheet_native", {"scenes": rows, "load_average_before": load_before,
                                         "load_average_after": load_after, "before_commit": args.before, "goal_s": 0.1})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
