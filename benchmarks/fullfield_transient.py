"""The full field's time protocol: its cost, this code against an earlier checkout in one run.

    python benchmarks/fullfield_transient.py [--scene S] [--level L] [--steps-halved K]
        [--baseline PYTHON] [--repeats N] [--record NAME]

Runs the default time protocol of S (default circle-matrix10) at mesh level L (default fine) with
every time step halved K times (default −1: doubled, the reference build's cheapest time-study
run), each run in its own process with one MKL thread, and prints its wall and CPU seconds, its
peak resident size (VmHWM), its steps and Newton iterations, and its t90 and instant fraction.
`--baseline PYTHON` also runs this script with PYTHON, an interpreter whose `contractile` is an
earlier checkout, alternating with this code, and gives the ratios and the largest relative
difference of the results. `--record NAME` writes the figures to docs/data/NAME.json
(benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

from fullfield import peak_resident_MiB, threads_env  # benchmarks/fullfield.py

RESULTS = ("t90_s", "t63_s", "instant_fraction", "final_relaxed_peak_deflection_m")


def measure(scene_name: str, level: str, steps_halved: int) -> dict:
    """One protocol, in this process."""
    from contractile.fullfield.transient import solve_transient
    from contractile.scene import load_scene

    scene = load_scene(scene_name, ["protocol.steady=false"])
    start = time.perf_counter()
    out = solve_transient(scene, level, refinement=steps_halved)
    wall = time.perf_counter() - start
    return {"wall_s": wall, "peak_MiB": peak_resident_MiB(), "time_steps": out.time_steps, "newton_iterations": out.newton_iterations,
            **{key: out.metrics[key] for key in RESULTS}}


def run_one(python: str, opts) -> dict:
    """One protocol in a child process, with the child's CPU seconds (user + system)."""
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = {**os.environ, **threads_env(1)}
    proc = subprocess.run([python, __file__, "--one", "--scene", opts.scene, "--level", opts.level,
                           "--steps-halved", str(opts.steps_halved)], capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{python}: {proc.stderr.strip().splitlines()[-1]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    result["load_average_1min_at_start"] = load
    return result


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="circle-matrix10")
    parser.add_argument("--level", default="fine")
    parser.add_argument("--steps-halved", type=int, default=-1)
    parser.add_argument("--baseline", metavar="PYTHON", help="an interpreter whose contractile is an earlier checkout")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--record", metavar="NAME", help="write the figures to docs/data/NAME.json")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # internal: one protocol, print JSON
    opts = parser.parse_args(argv)
    if opts.one:
        print(json.dumps(measure(opts.scene, opts.level, opts.steps_halved)))
        return
    codes = {"this": sys.executable, **({"baseline": opts.baseline} if opts.baseline else {})}
    runs = {label: [] for label in codes}
    print(f"{opts.scene} at {opts.level}, steps halved {opts.steps_halved} times, one thread")
    print(f"{'code':<10}{'wall s':>8}{'cpu s':>8}{'peak MiB':>10}{'steps':>7}{'Newton':>8}{'t90 s':>12}{'instant':>10}")
    for _ in range(opts.repeats):
        for label, python in codes.items():
            r = run_one(python, opts)
            runs[label].append(r)
            print(f"{label:<10}{r['wall_s']:>8.1f}{r['cpu_s']:>8.1f}{r['peak_MiB']:>10.0f}{r['time_steps']:>7}"
                  f"{r['newton_iterations']:>8}{r['t90_s'] or 0:>12.7f}{r['instant_fraction'] or 0:>10.6f}", flush=True)
    data = {"scene": opts.scene, "level": opts.level, "steps_halved": opts.steps_halved, "runs": runs}
    if opts.baseline:
        median = {label: {key: statistics.median(r[key] for r in rs) for key in ("wall_s", "cpu_s", "peak_MiB")}
                  for label, rs in runs.items()}
        differences = [abs(a[key] / b[key] - 1) for a, b in zip(runs["this"], runs["baseline"]) for key in RESULTS if b[key]]
        data["ratios"] = {"cpu_speed_up": median["baseline"]["cpu_s"] / median["this"]["cpu_s"],
                          "wall_speed_up": median["baseline"]["wall_s"] / median["this"]["wall_s"],
                          "memory_ratio": median["baseline"]["peak_MiB"] / median["this"]["peak_MiB"],
                          "largest_relative_difference": max(differences, default=0.0)}
        print("medians: {cpu_speed_up:.2f}x faster in CPU time, {wall_speed_up:.2f}x in wall time, {memory_ratio:.2f}x "
              "less memory; results differ by at most {largest_relative_difference:.1e} (relative)".format(**data["ratios"]))
    if opts.record:
        from record import write_record

        write_record(opts.record, data)


if __name__ == "__main__":
    main()
