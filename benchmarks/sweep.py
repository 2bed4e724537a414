"""Sweep throughput (cases per minute) on 1 and 2 workers, and the scaling efficiency.

    python benchmarks/sweep.py [--reduced-cases 40] [--fullfield-cases 12] [--only reduced|fullfield]

Each measurement is one `contractile sweep` (contractile.app.sweep.run) into a fresh
folder, on a fresh LocalCluster of processes with one thread each; the clock runs
from submitting the cases to the last one written (cluster start-up left out, the
workers' first imports and model builds kept in: a sweep pays them). The reduced
shell (the Python path, 80 elements) runs one case per task and batched; the
full field runs 3D `medium`. Speed-up = rate on 2 workers / rate on 1;
efficiency = speed-up / 2. The load average is printed beside each: on a shared
machine the other processes take their part of the cores. So is the CPU time per
case (the worker process's, in the task) and the CPU share, the tasks' CPU time
over the workers' wall time: about 1 when each worker has a core to itself; and
the share of the workers' wall time spent in the cases (the rest is start-up,
imports and dask's own traffic: the per-task overhead batching is for).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from contractile.app import sweep

REDUCED = """
scene = "circle-spiral45-fiber12"
model = "reduced"
cases_per_task = {per_task}
[options]
rung = "shell"
nodes = 80
[random]
seed = 1
samples = {cases}
ranges = {{"fibers.angle_deg" = [0, 90], "material.mu_feq_ratio" = [0, 5]}}
"""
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


def measure(text: str, workers: int) -> dict:
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "spec.toml")
        path.write_text(text)
        spec = sweep.read_spec(path)
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            load = os.getloadavg()[0]
            start = time.perf_counter()
            records = sweep.run(spec, Path(tmp, "out"), client, log=lambda line: None)
            wall = time.perf_counter() - start
    failed = [r for r in records if r["outcome"] not in ("result", "limit")]
    if failed:
        raise RuntimeError(f"{len(failed)} cases failed, e.g. {failed[0]}")
    return {"cases": len(records), "wall_s": wall, "per_min": 60 * len(records) / wall, "load_before": load,
            "load_after": os.getloadavg()[0], "cpu_per_case_s": sum(r["cpu_s"] for r in records) / len(records),
            "cpu_share": sum(r["cpu_s"] for r in records) / (wall * workers),
            "in_tasks": sum(r["wall_s"] for r in records) / (wall * workers)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reduced-cases", type=int, default=40)
    parser.add_argument("--fullfield-cases", type=int, default=12)
    parser.add_argument("--only", choices=("reduced", "fullfield"), help="measure one model only")
    args = parser.parse_args()
    rows = [("reduced", "reduced shell N=80, 1 case/task", REDUCED.format(per_task=1, cases=args.reduced_cases)),
            ("reduced", "reduced shell N=80, 10 cases/task", REDUCED.format(per_task=10, cases=args.reduced_cases)),
            ("fullfield", "full field 3D medium, 1 case/task", FULLFIELD.format(cases=args.fullfield_cases))]
    print(f"{os.cpu_count()} cores; load average at the start {os.getloadavg()[0]:.2f}")
    print(f"{'sweep':<36} {'workers':>7} {'cases':>5} {'wall [s]':>9} {'cases/min':>9} {'CPU/case [s]':>12} "
          f"{'CPU share':>9} {'in cases':>8} {'load':>11}")
    for model, label, text in rows:
        if args.only not in (None, model):
            continue
        rates = {}
        for workers in (1, 2):
            m = measure(text, workers)
            rates[workers] = m["per_min"]
            print(f"{label:<36} {workers:>7} {m['cases']:>5} {m['wall_s']:>9.1f} {m['per_min']:>9.1f} "
                  f"{m['cpu_per_case_s']:>12.2f} {m['cpu_share']:>9.2f} {m['in_tasks']:>8.2f} "
                  f"{m['load_before']:>5.2f}-{m['load_after']:<5.2f}",
                  flush=True)
        speedup = rates[2] / rates[1]
        print(f"{'':<36} speed-up {speedup:.2f}x, efficiency {100 * speedup / 2:.0f} %", flush=True)


if __name__ == "__main__":
    main()
