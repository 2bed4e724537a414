"""The sheet rung's FMU: its default resolution, and its step in a host's C loop.

    python benchmarks/fmu_sheet.py [--repeats 5] [--seconds 3] [--before a468a77]

1. The resolution: the sheet rung's steady peak (reduced/sheet_run.py, the same equations as the
   FMU's C) against the committed 3D references at `paper`, on every catalog scene with a steady
   peak, at a few resolutions per outline; the coarsest within the fmu-sheet tolerance on every
   scene of its outline that the sheet's FMU serves (fmu/build.py default_rung: the scenes that
   are not axisymmetric; the axisymmetric ones get the shell's FMU, and their sheet errors are
   listed beside, not judged), and whose pull-in field is within the tolerance's critical_load on
   every catalog scene of the outline with a committed limit point (its margin and its Discard rest
   on it), is the FMU's default (fmu/build.py: DEFAULT_SHEET_RESOLUTION, which
   tests/test_fmu_sheet.py holds equal to this file's choice).
2. The loop (benchmarks/fmu_driver.c, one C process): inputs set every 1 ms step, every zone's
   fields at their scene's values times 0.5 + 0.5 sin(2π·2t), doStep, all seven outputs read;
   each step timed in C (the wall clock, and the thread's CPU time, which a shared machine's
   preemption does not inflate), its median over the repeats; mean, median, 99th percentile and
   worst, against the 1 ms of real time a step has; the same loop on the FMU that the code at --before
   builds (benchmarks/fmu_before.py; default a468a77, before the element's closed-form load, its
   paired maps and the check's director-weighted drift; "none" leaves it out), measured in the same
   run, right after.
3. The element's CasADi instruction counts (reduced/sheet_codegen.py element_parts).

Writes docs/data/fmu_sheet.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from fmu_before import build_before, install
from fmu_driver import compile_driver, time_loop
from record import write_record

from contractile.fmu.build import DEFAULT_SHEET_RESOLUTION, build, default_rung
from contractile.reduced.sheet_codegen import SHEET_OUTPUT_NAMES, element_parts, sheet_input_names
from contractile.reduced.run import SHEET_RUNG
from contractile.reduced.sheet_run import run_sheet
from contractile.reference import reference_dir
from contractile.results import LimitPointReached
from contractile.scene import load_scene
from contractile.tolerances import tolerance

CANDIDATES = {"circle": (6, 8, 10, 12), "rectangle": (9, 12, 15)}
LOOP_SCENES = ("circle-zones-a", "rect-a")


def steady_scenes() -> list[str]:
    """The catalog scenes whose committed reference holds a steady peak (not a limit point)."""
    names = []
    for path in sorted(reference_dir().glob("*.json")):
        data = json.loads(path.read_text()).get("data", {})
        if not path.stem.endswith("-transient") and "peak_deflection_m" in data:
            names.append(path.stem)
    return names


def limit_scenes() -> list[str]:
    """The catalog scenes whose committed reference is a limit point (its critical load)."""
    return [path.stem for path in sorted(reference_dir().glob("*.json"))
            if "critical_load" in json.loads(path.read_text()).get("data", {})]


def pull_in_errors(shape: str) -> dict:
    """Per scene of `shape` with a committed limit point, per candidate: the sheet's critical load's
    relative error, or None where the sheet reached the scene's load."""
    rows = {}
    for name in limit_scenes():
        scene = load_scene(name)
        if scene.geometry.shape != shape:
            continue
        truth = json.loads((reference_dir() / f"{name}.json").read_text())["data"]["critical_load"]
        rows[name] = {}
        for n in CANDIDATES[shape]:
            try:
                run_sheet(scene, n)
                rows[name][str(n)] = None
            except LimitPointReached as limit_point:
                rows[name][str(n)] = limit_point.critical_load / truth - 1
        print(name, "pull-in", {k: (f"{100 * v:+.2f} %" if v is not None else v) for k, v in rows[name].items()},
              flush=True)
    return rows


def resolution_table() -> dict:
    limit = tolerance("fmu-sheet", "peak_deflection_m")
    pull_in_limit = tolerance("fmu-sheet", "critical_load")
    rows, choice = {}, {}
    pull_in = {shape: pull_in_errors(shape) for shape in CANDIDATES}
    for name in steady_scenes():
        scene = load_scene(name)
        reference = json.loads((reference_dir() / f"{name}.json").read_text())["data"]["peak_deflection_m"]
        row = {}
        for n in CANDIDATES[scene.geometry.shape]:
            try:
                row[str(n)] = run_sheet(scene, n)["peak_deflection_m"] / reference - 1
            except LimitPointReached as limit_point:  # a coarse mesh's spurious limit point: it does not serve
                row[str(n)] = f"{limit_point.kind} at {limit_point.critical_load:.4g}"
        rows[name] = {"shape": scene.geometry.shape, "peak_error": row, "served": default_rung(scene) == SHEET_RUNG}
        print(name, {k: (f"{100 * v:+.2f} %" if isinstance(v, float) else v) for k, v in row.items()}, flush=True)

    def worst(shape, n, served):
        errors = [r["peak_error"][str(n)] for r in rows.values() if r["shape"] == shape and r["served"] == served]
        return max((abs(e) if isinstance(e, float) else float("inf") for e in errors), default=None)

    def pulls_in_where_the_solid_does(shape, n):
        return all(errors[str(n)] is not None and abs(errors[str(n)]) <= pull_in_limit
                   for errors in pull_in[shape].values())

    for shape, candidates in CANDIDATES.items():
        choice[shape] = next((n for n in candidates
                              if worst(shape, n, True) <= limit and pulls_in_where_the_solid_does(shape, n)), None)
    return {"tolerance": limit, "pull_in_tolerance": pull_in_limit, "scenes": rows,
            "pull_in": {name: errors for by_shape in pull_in.values() for name, errors in by_shape.items()},
            "coarsest_within": choice,
            "worst_at_coarsest": {shape: worst(shape, n, True) for shape, n in choice.items() if n is not None},
            "worst_at_coarsest_not_served": {shape: worst(shape, n, False) for shape, n in choice.items()
                                             if n is not None and worst(shape, n, False) is not None}}


def loop(name: str, repeats: int, seconds: float, workdir: Path, site=None) -> dict:
    """The loop on the FMU this checkout builds, or (site) the one the package installed there builds."""
    scene = load_scene(name)
    start = time.perf_counter()
    out = workdir / f"{name}{'-before' if site else ''}.fmu"
    path = (build_before(site, name, out, 2, DEFAULT_SHEET_RESOLUTION[scene.geometry.shape], "sheet") if site
            else build(scene, out, 2, rung="sheet"))
    built = time.perf_counter() - start
    driver, binary, guid = compile_driver(path, workdir / out.stem)
    counts = (len(sheet_input_names(scene)), len(SHEET_OUTPUT_NAMES) + 1)
    timed = time_loop(driver, binary, guid, 1e-3, seconds, repeats, "sine", -1, 0.5, 0.5, counts)
    row = {"resolution": DEFAULT_SHEET_RESOLUTION[scene.geometry.shape], "build_s": built,
           **{f"{clock}{k}": timed[f"{clock}{k}"] * 1e6 for clock in ("", "cpu_")
              for k in ("mean_step_s", "median_step_s", "p99_step_s", "worst_step_s")},
           "state_bytes": timed["state_bytes"],
           "last_outputs": {n: timed[f"y{i}"] for i, n in enumerate((*SHEET_OUTPUT_NAMES, "pullin_margin"))}}
    row = {k.replace("_step_s", "_step_us"): v for k, v in row.items()}
    for clock in ("", "cpu_"):
        print(f"{name}{' before' if site else ''} ({'thread CPU' if clock else 'wall'}): mean {row[clock + 'mean_step_us']:.0f} µs, median "
              f"{row[clock + 'median_step_us']:.0f} µs, p99 {row[clock + 'p99_step_us']:.0f} µs, worst "
              f"{row[clock + 'worst_step_us']:.0f} µs a 1 ms step", flush=True)
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--before", default="a468a77", help="the commit whose FMU is the before ('none': no before)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    table = resolution_table()
    print("coarsest within the tolerance:", table["coarsest_within"], flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        site = install(args.before, Path(tmp, "before")) if args.before != "none" else None
        loops = {}
        for name in LOOP_SCENES:
            loops[name] = loop(name, args.repeats, args.seconds, Path(tmp))
            if site:
                loops[name]["before"] = {"commit": args.before, **loop(name, args.repeats, args.seconds, Path(tmp), site)}
    instructions = {name: f.n_instructions() for name, f in element_parts().items()}
    path = write_record("fmu_sheet", {"resolution": table, "loop": loops, "repeats": args.repeats,
                                      "seconds": args.seconds, "load_average_before": load_before,
                                      "goal_us": 1000.0, "element_instructions": instructions})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
