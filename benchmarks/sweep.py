"""Sweep throughput: the example spec on the Python path and on the compiled path, and the full field.

    python benchmarks/sweep.py [--nodes 80 12] [--workers 1] [--fullfield-cases 0] [--starts REPEATS] [--record]

Each measurement is one `contractile sweep` (contractile.app.sweep.run) into a
fresh folder, on a fresh LocalCluster of processes with one thread each; the
clock runs from submitting the cases to the last one written (cluster start-up
left out; the workers' imports and model builds kept in: a sweep pays them).

The reduced rows run examples/sweeps/spiral_angle_mu_feq.toml (110 cases) at
each --nodes, once with `compiled = false` (every case through `contractile
run`'s Python path: the sweep before the compiled path) and once on the
compiled path. Before the compiled rows the benchmark builds the spec's compiled
model once in this process (the compile, timed and printed apart: it is paid
once per structure and machine, the library then sits in the kernel cache), so
the workers load it from the cache as any later sweep of the spec does.

Printed per row: cases per minute; the per-case cost (the median wall time of a
case inside its task, and the mean CPU time; recorded beside them, the median of
the model's own wall time, result.json's wall_s: the solve and its quantities,
the rest of a case being its scene and its files); the first case's extra (its wall
time over the median: the worker's imports and model build); the dask overhead
(the clock's time not spent inside cases, per case: scheduling, traffic, the
workers' start); and the load average. The ratio compiled / Python is the rate's.
--starts REPEATS also times the example's solves in this process, each from the state the case before
reached (NativeModel.steady(warm=True): the sweep before its numbers were made independent of the
order) and each from the runtime's cold start (the sweep now), alternating, at each --nodes.
--record writes docs/data/sweep.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/record.py

from record import write_record  # noqa: E402

from contractile.app import sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sweeps" / "spiral_angle_mu_feq.toml"
FULLFIELD = """
scene = "circle-spiral45-fiber12"
model = "fullfield"
[options]
mesh = "medium"
[random]
seed = 1
samples = {cases}
ranges = {{"fibers.angle_deg" = [0, 90], "material.mu_feq_ratio" = [0, 5]}}
"""


def spec_text(nodes: int, compiled: bool) -> str:
    """The example spec at `nodes` elements, on the chosen path."""
    lines = []
    for line in EXAMPLE.read_text().splitlines():
        if line.startswith("nodes ="):
            line = f"nodes = {nodes}"
        lines.append(line)
        if line.startswith("model ="):
            lines.append(f"compiled = {'true' if compiled else 'false'}")
    return "\n".join(lines) + "\n"


def compile_once(spec: sweep.Spec) -> float:
    """Build the spec's compiled model as the workers will (from the spec's scene): seconds."""
    from contractile.reduced.native import NativeModel
    from contractile.scene import scene_from_dict

    start = time.perf_counter()
    NativeModel(scene_from_dict(spec.scene_raw), spec.options["nodes"], spec.options["rung"])
    return time.perf_counter() - start


def measure(text: str, workers: int) -> dict:
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "spec.toml")
        path.write_text(text)
        spec = sweep.read_spec(path)
        compile_s = compile_once(spec) if spec.model == "reduced" and spec.compiled else None
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            load = os.getloadavg()[0]
            start = time.perf_counter()
            records = sweep.run(spec, Path(tmp, "out"), client, log=lambda line: None)
            wall = time.perf_counter() - start
        model_walls = [json.loads(path.read_text())["wall_s"] for path in Path(tmp, "out").rglob("result.json")]
    failed = [r for r in records if r["outcome"] not in ("result", "limit")]
    if failed:
        raise RuntimeError(f"{len(failed)} cases failed, e.g. {failed[0]}")
    if not model_walls:
        raise RuntimeError("no case wrote a result.json: the benchmark times results")
    walls = [r["wall_s"] for r in records]
    median = statistics.median(walls)
    return {"cases": len(records), "workers": workers, "wall_s": wall, "per_min": 60 * len(records) / wall,
            "compile_s": compile_s, "case_wall_median_s": median,
            "model_wall_median_s": statistics.median(model_walls),
            "case_cpu_mean_s": sum(r["cpu_s"] for r in records) / len(records),
            "first_cases_extra_s": sum(sorted(walls)[-workers:]) - workers * median,
            "dask_overhead_per_case_s": (wall * workers - sum(walls)) / len(records),
            "python_path_cases": sum(r.get("path") == "python" for r in records),
            "load_before": load, "load_after": os.getloadavg()[0]}


def starts(nodes: int, repeats: int) -> dict:
    """The example's cases solved in this process by one compiled model, in the spec's order: each from
    the state the case before reached (steady(warm=True), the sweep before issue 30, whose numbers
    depended on that order) and each from the runtime's cold start (the sweep now), alternating over
    `repeats`; the median over repeats of the total, and of the per-case medians [s]."""
    import copy

    from contractile.reduced.native import NativeModel
    from contractile.scene import apply_overrides, scene_from_dict

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "spec.toml")
        path.write_text(spec_text(nodes, compiled=True))
        spec = sweep.read_spec(path)
    scenes = [scene_from_dict(apply_overrides(copy.deepcopy(spec.scene_raw), list(c.overrides))) for c in spec.cases]
    model = NativeModel(scene_from_dict(copy.deepcopy(spec.scene_raw)), nodes, spec.options["rung"])
    spec_start = model.relaxed_start()  # the spec's scene's relaxed state, from the cold start
    kinds = {"warm": {"warm": True}, "cold": {}, "spec": {"start": spec_start}}
    totals, medians = {kind: [] for kind in kinds}, {kind: [] for kind in kinds}
    for _ in range(repeats):
        for kind, how in kinds.items():
            walls = []
            model.steady(scenes[0])  # the same first state for each
            for scene in scenes:
                start = time.perf_counter()
                model.steady(scene, **how)
                walls.append(time.perf_counter() - start)
            totals[kind].append(sum(walls))
            medians[kind].append(statistics.median(walls))
    out = {kind: {"cases": len(scenes), "total_s": statistics.median(totals[kind]),
                  "case_median_s": statistics.median(medians[kind])} for kind in totals}
    out["cold_over_warm"] = out["cold"]["total_s"] / out["warm"]["total_s"]
    out["spec_over_warm"] = out["spec"]["total_s"] / out["warm"]["total_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[80, 12], help="the shell's elements (the spec has 80)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1])
    parser.add_argument("--fullfield-cases", type=int, default=0, help="full-field cases at 3D medium (0: none)")
    parser.add_argument("--starts", type=int, default=0, metavar="REPEATS",
                        help="also time the solves in one process, warm-started from the case before and cold (0: not)")
    parser.add_argument("--record", action="store_true", help="write docs/data/sweep.json")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average at the start {os.getloadavg()[0]:.2f}")
    print(f"{'sweep':<34} {'workers':>7} {'cases':>5} {'wall [s]':>8} {'cases/min':>9} {'case [ms]':>9} "
          f"{'CPU [ms]':>8} {'model [ms]':>10} {'first [s]':>9} {'dask [ms]':>9} {'load':>11}")
    rows = {}

    def show(label: str, m: dict) -> None:
        print(f"{label:<34} {m['workers']:>7} {m['cases']:>5} {m['wall_s']:>8.2f} {m['per_min']:>9.0f} "
              f"{1e3 * m['case_wall_median_s']:>9.2f} {1e3 * m['case_cpu_mean_s']:>8.2f} {1e3 * m['model_wall_median_s']:>10.2f} "
              f"{m['first_cases_extra_s']:>9.2f} "
              f"{1e3 * m['dask_overhead_per_case_s']:>9.2f} {m['load_before']:>5.2f}-{m['load_after']:<5.2f}", flush=True)

    for nodes in args.nodes:
        for workers in args.workers:
            python = measure(spec_text(nodes, compiled=False), workers)
            show(f"example, shell N={nodes}, Python", python)
            compiled = measure(spec_text(nodes, compiled=True), workers)
            show(f"example, shell N={nodes}, compiled", compiled)
            ratio = compiled["per_min"] / python["per_min"]
            print(f"{'':<34} compiled / Python {ratio:.1f}x; the compile (once, cache empty or not): "
                  f"{compiled['compile_s']:.1f} s; {compiled['python_path_cases']} case(s) on the Python path", flush=True)
            rows[f"shell_N{nodes}_workers{workers}"] = {"python": python, "compiled": compiled, "ratio": ratio}
    if args.starts:
        for nodes in args.nodes:
            m = starts(nodes, args.starts)
            print(f"solves in one process, shell N={nodes}, {m['cold']['cases']} cases: from the case before "
                  f"{m['warm']['total_s']:.3f} s, from the spec's start {m['spec']['total_s']:.3f} s (x{m['spec_over_warm']:.2f}), "
                  f"cold {m['cold']['total_s']:.3f} s (x{m['cold_over_warm']:.2f}); per case median "
                  f"{1e3 * m['warm']['case_median_s']:.2f}, {1e3 * m['spec']['case_median_s']:.2f}, "
                  f"{1e3 * m['cold']['case_median_s']:.2f} ms", flush=True)
            rows[f"starts_shell_N{nodes}"] = m
    if args.fullfield_cases:
        for workers in args.workers:
            m = measure(FULLFIELD.format(cases=args.fullfield_cases), workers)
            show("full field 3D medium", m)
            rows[f"fullfield_medium_workers{workers}"] = m
    if args.record:
        print(f"written {write_record('sweep', {'spec': str(EXAMPLE.relative_to(ROOT)), 'rows': rows})}")


if __name__ == "__main__":
    main()
