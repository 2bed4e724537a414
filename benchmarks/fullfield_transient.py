"""The full field's time protocol: its cost, this code against an earlier checkout in one run.

    python benchmarks/fullfield_transient.py [--scene S] [--level L] [--steps-halved K]
        [--baseline PYTHON] [--variants V ...] [--repeats N] [--record NAME]

Runs the default time protocol of S (default circle-matrix10) at mesh level L (default fine) with
every time step halved K times (default −1: doubled, the reference build's cheapest time-study
run), each run in its own process with one MKL thread, and prints its wall and CPU seconds, its
peak resident size (VmHWM), its steps and Newton iterations, and its t90 and instant fraction.
`--baseline PYTHON` also runs this script with PYTHON, an interpreter whose `contractile` is an
earlier checkout, alternating with this code, and gives the ratios and the largest relative
difference of the results. `--variants` runs this code's levers, each alone or together:
`none` (every lever off, the fixed schedule), `adaptive:TOL` (the schedule's capped tail lengthened by
SDIRK2's embedded estimate, solve_transient's tolerance), `keep`, `residual`, `symmetric`, `stall`, `sequenced`
(variant_options), joined by `+`.
Every run prints its time measures (quantities: t90, the viscous τ, the instantaneous fraction)
and its normalized response's largest distance from the first run's. `--record NAME` writes the
figures to docs/data/NAME.json (benchmarks/record.py). `--reference-records DIR` runs this code's
default as the reference build's own solve (app/reference_build.solve) and keeps its record in DIR
(reference/fullfield/.build), which `contractile reference build` of the same commit then takes;
`--earlier baseline=FILE this=FILE` takes runs from earlier child runs' JSON instead of running
them now (the data file says so). `--committed COMMIT` sets this code's run beside the committed
paper reference of COMMIT: each measure's difference against its time study's estimate, and the largest
distance of the normalized responses;
`--snapshot PID` prints a child run's CPU and wall seconds so far, `--unfinished FILE` records such a
snapshot of a baseline stopped before it finished (each a lower bound of its whole run).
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

# A measure whose time study's estimate is 0 (the instantaneous fraction: no step enters it) is the same
# answer to within the solves' own accuracy (Newton's 1e-9 of the load), taken as this relative difference
SOLVE_FLOOR = 1e-8
RESULTS = ("t90_s", "t63_s", "instant_fraction", "final_relaxed_peak_deflection_m")
MEASURES = ("viscous_tau_s",)  # this code's only (the baseline's predates them)


LEVERS = {"keep": "keep_factorization", "residual": "residual_first", "symmetric": "symmetric_part"}


def variant_options(variant: str) -> dict:
    """solve_transient's options of a variant: `default` (the code's own: no options passed), or the
    levers it names joined by `+`, each other lever off: `keep` (the factorization kept across
    stages), `residual` (a converged iterate's tangent not assembled), `symmetric` (the stages' tangents
    preconditioned with the LDLᵀ of their symmetric part), `adaptive:TOL` (steps sized by
    SDIRK2's embedded estimate once the schedule is at its cap; without it, the fixed schedule), `stall`
    (the instant's continuation cuts a stalled Newton early: INSTANT_STALL), `sequenced` (the instant from
    the coarser levels' instants: fullfield/instant.py); `none`: every lever off."""
    if variant == "default":
        return {}
    parts = [] if variant == "none" else variant.split("+")
    options = {option: part in parts for part, option in LEVERS.items()} | {"tolerance": 0.0}
    if "stall" not in parts:
        options["instant_stall"] = None
    options["sequenced_instant"] = "sequenced" in parts
    for part in parts:
        if part.startswith("adaptive:"):
            options["tolerance"] = float(part.split(":", 1)[1])
        elif part not in LEVERS and part not in ("stall", "sequenced"):
            raise SystemExit(f"unknown variant part {part!r}: default, none, keep, residual, symmetric, stall, sequenced, "
                             "adaptive:TOL")
    return options


def measure_as_reference(scene_name: str, level: str, steps_halved: int, records_dir: str) -> dict:
    """One protocol as the reference build solves it (app/reference_build.solve: run_scene, its files
    in a temporary folder), in this process; its record is kept in records_dir, where a later
    `contractile reference build` of this commit takes it instead of solving again."""
    from contractile.app import reference_build

    task = reference_build.Solve(scene_name, "transient", level, steps_halved)
    reference_build.solve(task, records_dir, reference_build.source_commit())
    record = json.loads(open(os.path.join(records_dir, task.record)).read())
    data = record["data"]
    return {"wall_s": record["wall_s"], "peak_MiB": peak_resident_MiB(), "time_steps": data["solver"]["time_steps"],
            "newton_iterations": data["solver"]["newton_iterations"], **{key: data[key] for key in RESULTS},
            "t_s": data["time"]["t_s"], "peak_m": data["time"]["peak_deflection_m"], "reference_record": task.record}


def measure(scene_name: str, level: str, steps_halved: int, variant: str) -> dict:
    """One protocol, in this process."""
    from contractile.fullfield.transient import solve_transient
    from contractile.scene import load_scene

    scene = load_scene(scene_name, ["protocol.steady=false"])
    start = time.perf_counter()
    out = solve_transient(scene, level, refinement=steps_halved, **variant_options(variant))
    wall = time.perf_counter() - start
    extra = {key: out.metrics[key] for key in MEASURES if key in out.metrics}
    extra |= {key: getattr(out, key) for key in ("rejected_steps", "factorizations") if hasattr(out, key)}
    return {"wall_s": wall, "peak_MiB": peak_resident_MiB(), "time_steps": out.time_steps, "newton_iterations": out.newton_iterations,
            **{key: out.metrics[key] for key in RESULTS}, **extra, "t_s": out.t_s, "peak_m": out.peak_m}


def distance(a: dict, b: dict) -> float:
    """The largest distance between two runs' normalized responses, at b's samples after the step."""
    from contractile.quantities import normalized_response, response_at, response_distance

    def curve(r):
        t_on = r["t_s"][1]
        f = normalized_response(r["peak_m"][2:], r["peak_m"][0], r["final_relaxed_peak_deflection_m"])
        return [x - t_on for x in r["t_s"][2:]], list(f)

    (ta, fa), (tb, fb) = curve(a), curve(b)
    return response_distance(fb, response_at(tb, ta, fa))


def curve_measures(r: dict) -> dict:
    """The time measures of a run from its own curve, by this code's quantities (an earlier checkout's
    protocol may predate some of them): t63, t90, the viscous τ, the instantaneous fraction."""
    from contractile.quantities import step_response_quadratic

    out = step_response_quadratic(r["t_s"][2:], r["peak_m"][2:], r["t_s"][1], r["peak_m"][0], r["final_relaxed_peak_deflection_m"])
    return {key: out[key] for key in ("t63_s", "t90_s", "viscous_tau_s", "instant_fraction")}


def against_committed(scene: str, commit: str, this: dict) -> dict:
    """This run's time measures against the committed reference of `commit` (its paper protocol at the
    default schedule: the raw values before the time study's correction, τ from its stored curve), each
    with the time-step study's estimate (the committed file's, or the working tree's rebuilt file's
    where the committed one predates the measure), and the committed build's own wall time."""
    from contractile.reference import reference_dir

    committed = json.loads(subprocess.run(["git", "show", f"{commit}:reference/fullfield/{scene}-transient.json"],
                                          capture_output=True, text=True, check=True, cwd=os.path.dirname(__file__)).stdout)
    data = committed["data"]
    rebuilt = json.loads((reference_dir() / f"{scene}-transient.json").read_text())["data"]["time_study"]
    committed_run = {"t_s": data["time"]["t_s"], "peak_m": data["time"]["peak_deflection_m"],
                     "final_relaxed_peak_deflection_m": data["final_relaxed_peak_deflection_m"]}
    out = {"commit": commit, "wall_s": data["wall_s"], "time_steps": data["solver"]["time_steps"],
           "newton_iterations": data["solver"]["newton_iterations"],
           "response_distance": distance(this, committed_run)}  # at the committed curve's samples
    old = curve_measures(committed_run)
    for key in ("instant_fraction", "viscous_tau_s", "t90_s"):
        study = data["time_study"].get(key) or rebuilt.get(key) or {}
        estimate = study.get("estimated_error")
        a, b = this["measures"][key], old[key]
        difference = None if not b else abs(a / b - 1)
        out[key] = {"committed": b, "this": a, "relative_difference": difference, "time_study_estimate": estimate,
                    "estimate_from": "committed" if key in data["time_study"] else "rebuilt",
                    "within": None if difference is None or estimate is None else difference <= max(estimate, SOLVE_FLOOR)}
    return out


def unfinished(pid: int) -> dict:
    """A run still under way (a baseline child that has not finished): its CPU seconds so far (user +
    system, /proc/PID/stat) and wall seconds since it started, each a lower bound of the whole run's."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    uptime = float(open("/proc/uptime").read().split()[0])
    return {"pid": pid, "command": open(f"/proc/{pid}/cmdline").read().replace("\0", " ").strip(),
            "cpu_s_so_far": (int(fields[11]) + int(fields[12])) / tick, "wall_s_so_far": uptime - int(fields[19]) / tick,
            "finished": False}


def run_one(python: str, opts, variant: str = "default") -> dict:
    """One protocol in a child process, with the child's CPU seconds (user + system)."""
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = {**os.environ, **threads_env(1)}
    as_reference = ["--as-reference", opts.reference_records] if opts.reference_records and python == sys.executable else []
    proc = subprocess.run([python, __file__, "--one", "--scene", opts.scene, "--level", opts.level,
                           "--steps-halved", str(opts.steps_halved), "--variant", variant, *as_reference],
                          capture_output=True, text=True, env=env)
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
    parser.add_argument("--earlier", nargs="+", metavar="LABEL=FILE", default=[],
                        help="runs measured earlier by this script's own child run (run_one's JSON, one a file), "
                             "`baseline=FILE` or `this=FILE`, in place of running them now: the data file says so")
    parser.add_argument("--reference-records", metavar="DIR",
                        help="this code's default run as the reference build's own solve, its record kept in DIR "
                             "(reference/fullfield/.build: the build then takes it)")
    parser.add_argument("--as-reference", metavar="DIR", help=argparse.SUPPRESS)  # internal: the one run, as the build's
    parser.add_argument("--committed", metavar="COMMIT", help="compare this code's run with the committed paper "
                                                           "reference of COMMIT (its measures, its build's wall time)")
    parser.add_argument("--snapshot", type=int, nargs="+", metavar="PID",
                        help="runs under way (their child processes): their CPU and wall seconds so far, printed (and "
                             "with --record written, beside --unfinished's), and exit")
    parser.add_argument("--unfinished", metavar="FILE", help="a baseline run stopped unfinished: its --snapshot, "
                                                            "taken before it was stopped")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--record", metavar="NAME", help="write the figures to docs/data/NAME.json")
    parser.add_argument("--variants", nargs="*", help="this code's levers (see above; default: `default`, none "
                                                      "with --earlier)")
    parser.add_argument("--variant", default="default", help=argparse.SUPPRESS)  # internal: the one run's
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # internal: one protocol, print JSON
    opts = parser.parse_args(argv)
    if opts.snapshot:
        data = {"under_way": [unfinished(pid) for pid in opts.snapshot]}
        if opts.unfinished:
            data["baseline_unfinished"] = json.loads(open(opts.unfinished).read())
        print(json.dumps(data, indent=1))
        if opts.record:
            from record import write_record

            write_record(opts.record, data)
        return
    if opts.one:
        if opts.as_reference:
            if opts.variant != "default":
                raise SystemExit("--reference-records: the default variant only (the reference build's)")
            print(json.dumps(measure_as_reference(opts.scene, opts.level, opts.steps_halved, opts.as_reference)))
        else:
            print(json.dumps(measure(opts.scene, opts.level, opts.steps_halved, opts.variant)))
        return
    variants = opts.variants if opts.variants is not None else ([] if opts.earlier else ["default"])
    codes = {**({"baseline": (opts.baseline, "default")} if opts.baseline else {}),
             **{("this" if v == "default" else f"this:{v}"): (sys.executable, v) for v in variants}}
    earlier = [(label, json.loads(open(path).read())) for label, path in (item.split("=", 1) for item in opts.earlier)]
    runs = {label: [] for label in [label for label, _ in earlier] + list(codes)}
    print(f"{opts.scene} at {opts.level}, steps halved {opts.steps_halved} times, one thread")
    print(f"{'code':<30}{'wall s':>8}{'cpu s':>8}{'peak MiB':>10}{'steps':>7}{'rej':>5}{'Newton':>8}{'LU':>5}"
          f"{'t90 s':>12}{'τ s':>10}{'instant':>10}{'distance':>10}")

    def show(label, r):
        first = runs[next(iter(runs))][0]
        r["distance_from_first"] = distance(r, first)
        r["measures"] = m = curve_measures(r)
        print(f"{label:<30}{r['wall_s']:>8.1f}{r['cpu_s']:>8.1f}{r['peak_MiB']:>10.0f}{r['time_steps']:>7}"
              f"{r.get('rejected_steps', 0):>5}{r['newton_iterations']:>8}{r.get('factorizations', 0):>5}"
              f"{m['t90_s'] or 0:>12.7f}{m['viscous_tau_s'] or 0:>10.6f}{m['instant_fraction'] or 0:>10.6f}"
              f"{r['distance_from_first']:>10.2e}", flush=True)

    for label, r in earlier:
        runs[label].append(r)
        show(f"{label} (earlier)", r)
    for _ in range(opts.repeats):
        for label, (python, variant) in codes.items():
            r = run_one(python, opts, variant)
            runs[label].append(r)
            show(label, r)
    data = {"scene": opts.scene, "level": opts.level, "steps_halved": opts.steps_halved, "runs": runs}
    if earlier:
        data["earlier_runs"] = ("measured before this command by this script's own child run (run_one), one process "
                                "each on one thread, not alternating: " + ", ".join(opts.earlier))
    if opts.unfinished:
        data["baseline_unfinished"] = json.loads(open(opts.unfinished).read())
        print("baseline still running:", data["baseline_unfinished"])
    if opts.committed:
        data["against_committed"] = against_committed(opts.scene, opts.committed, runs["this"][0])
        print(json.dumps(data["against_committed"], indent=1))
    if "baseline" in runs and len(runs) > 1:
        median = {label: {key: statistics.median(r[key] for r in rs) for key in ("wall_s", "cpu_s", "peak_MiB")}
                  for label, rs in runs.items()}
        median["this"] = median[next(label for label in runs if label != "baseline")]
        this = runs[next(label for label in runs if label != "baseline")]
        differences = [abs(a[key] / b[key] - 1) for a, b in zip(this, runs["baseline"]) for key in RESULTS if b[key]]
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
