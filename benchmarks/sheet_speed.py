"""The sheet rung's steady solve, compiled and on its Python path, against the 3D solid at `paper`, side by side in one run.

    python benchmarks/sheet_speed.py [--scenes circle-zones-a rect-a] [--resolutions 20 40] [--repeats 5]

For each scene, the rows are what `contractile run SCENE` and the sweeps run: the compiled sheet
(reduced/native_sheet.py, NativeSheet.steady, its library built or loaded before the timing) at each of
`--resolutions` (disc rings or rectangle cells; default: the coarsest within 1 % of the 3D peak,
docs/data/sheet.json, and the rung's default: 20 and 40 rings, 24 cells), `--model reduced` on its Python
path (reduced/sheet_run.py at its default resolution, its element kernels compiled before the timing) and
`--model fullfield --mesh paper` (its mesh sequence and load path included). Each runs in its own fresh
process, so its peak resident memory (VmHWM) is its own; the sheet's wall time is the median and the max
of `--repeats` solves, the 3D solid's one solve (about 2 min and 2 GB on the disc, longer on the
rectangle). Printed side by side with their peaks against the committed 3D reference and the ratio of
the 3D solid's wall time to each sheet row's. Issue 31's speed goal: a steady solve in <= 0.1 s compiled
at the resolution that meets 1 %, >= 300x the 3D solid. Writes docs/data/sheet_speed.json
(benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from contractile.fullfield import run as fullfield_run
from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet_run import DEFAULT_RESOLUTION, run_sheet
from contractile.reference import reference_dir
from contractile.results import LimitPointReached
from contractile.scene import load_scene


def peak_memory_MB() -> float | None:
    status = Path("/proc/self/status")
    if not status.is_file():
        return None
    line = next(line for line in status.read_text().splitlines() if line.startswith("VmHWM:"))
    return int(line.split()[1]) / 1024


def sheet(name: str, repeats: int) -> dict:
    scene = load_scene(name)
    try:  # the element kernel compiled (or loaded) outside the timing, whether or not so coarse a mesh solves
        run_sheet(scene, 4)
    except LimitPointReached:
        pass
    walls, cpus, result = [], [], None
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        result = run_sheet(scene)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    unit = "rings" if scene.geometry.shape == "circle" else "cells"
    return {"model": f"sheet rung, Python path, {DEFAULT_RESOLUTION[scene.geometry.shape]} {unit}", "wall_s": statistics.median(walls), "wall_max_s": max(walls), "walls_s": walls,
            "cpu_s": statistics.median(cpus), "size": result["size"]["count"],
            "peak_deflection_m": result["peak_deflection_m"], "memory_MB": peak_memory_MB()}


def compiled(name: str, resolution: int, repeats: int) -> dict:
    scene = load_scene(name)
    native = NativeSheet(scene, resolution)  # built, or loaded from the cache, outside the timing
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        native.steady()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    unit = "rings" if scene.geometry.shape == "circle" else "cells"
    return {"model": f"sheet rung, compiled, {resolution} {unit}", "resolution": resolution,
            "wall_s": statistics.median(walls), "wall_max_s": max(walls), "walls_s": walls,
            "cpu_s": statistics.median(cpus), "size": native.problem.size,
            "peak_deflection_m": native.outputs()["peak_deflection"], "memory_MB": peak_memory_MB(),
            "counts": native.counters()}


def solid(name: str) -> dict:
    scene = load_scene(name)
    wall, cpu = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory() as out:
        result = fullfield_run.run_scene(scene, out, mesh="paper")
    return {"model": "3D solid, paper", "wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu,
            "reported_wall_s": result["wall_s"], "size": result["size"]["count"],
            "peak_deflection_m": result["peak_deflection_m"], "memory_MB": peak_memory_MB()}


def fresh(job, *args) -> dict:
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(job, *args).result()


def scene_rows(name: str, resolutions, repeats: int) -> dict:
    """One scene's rows, side by side: the compiled sheet at each resolution, its Python path, the 3D solid."""
    reference = json.loads((reference_dir() / f"{name}.json").read_text())["data"]
    shape = load_scene(name).geometry.shape
    resolutions = resolutions or ([20, DEFAULT_RESOLUTION[shape]] if shape == "circle" else [DEFAULT_RESOLUTION[shape]])
    rows = {f"compiled_{n}": fresh(compiled, name, n, repeats) for n in resolutions}
    try:
        rows["sheet"] = fresh(sheet, name, repeats)
    except Exception as error:  # the Python path's own stop (a limit point it meets), recorded in its place
        rows["sheet"] = {"model": "sheet rung, Python path", "error": f"{type(error).__name__}: {error}"}
    rows["solid"] = fresh(solid, name)
    print(f"{name}: {'model':<44}{'wall [s]':>10}{'max [s]':>9}{'cpu [s]':>10}{'memory [MB]':>13}{'size':>9}"
          f"{'peak err':>10}{'3D / it':>9}")
    for row in (row for row in rows.values() if "error" not in row):
        row["peak_error"] = row["peak_deflection_m"] / reference["peak_deflection_m"] - 1
        row["solid_over_this_wall"] = rows["solid"]["wall_s"] / row["wall_s"]
        print(f"{'':<{len(name) + 2}}{row['model']:<44}{row['wall_s']:>10.3f}{row.get('wall_max_s', row['wall_s']):>9.3f}"
              f"{row['cpu_s']:>10.3f}{row['memory_MB'] or 0:>13.0f}{row['size']:>9}{100 * row['peak_error']:>+9.3f}%"
              f"{row['solid_over_this_wall']:>8.0f}x")
    first = rows[f"compiled_{resolutions[0]}"]
    print(f"{name}: 3D paper / compiled sheet at {resolutions[0]} (median): {first['solid_over_this_wall']:.0f}x in wall "
          f"time (goal >= 300x, and <= 0.1 s: {first['wall_s']:.3f} s, max {first['wall_max_s']:.3f} s)", flush=True)
    return {"rows": rows, "speedup_wall": first["solid_over_this_wall"],
            "speedup_wall_python": rows["sheet"].get("solid_over_this_wall"), "compiled_resolution": resolutions[0],
            "reference_wall_s": reference["wall_s"]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["circle-zones-a", "rect-a"])
    parser.add_argument("--resolutions", type=int, nargs="+", default=None,
                        help="the compiled rows' resolutions (default: 20 rings and 40 on a disc, 24 cells on a rectangle)")
    parser.add_argument("--repeats", type=int, default=5)
    opts = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    scenes = {name: scene_rows(name, opts.resolutions, opts.repeats) for name in opts.scenes}
    load_after = os.getloadavg()[0]
    print(f"load {load_before:.2f} before, {load_after:.2f} after")
    from record import write_record

    path = write_record("sheet_speed", {"scenes": scenes, "repeats": opts.repeats, "goal_s": 0.1, "goal_ratio": 300,
                                        "load_average_before": load_before, "load_average_after": load_after})
    print("wrote", path)


if __name__ == "__main__":
    main()
