"""The FMU in a host's loop, timed from C, per rung and element count, at communication steps of 1 ms and 10 ms.

    python benchmarks/fmu.py [--configs cap shell:12 shell:20 membrane:40] [--repeats 5] [--steps 1e-3 1e-2]
                             [--before ed09ff5] [--record fmu_loop] [--rounds 3] [--core N]

Writes docs/data/RECORD.json (benchmarks/record.py; default fmu_loop): every protocol's row under
"protocols", and per configuration ("shell:12", "cap", ...) the fiber sine at 1 ms under "summary",
and under "before" the same loop on the FMU that the code at --before builds (benchmarks/fmu_before.py;
default ed09ff5, the filing of issue 33; "none" leaves it out), measured in the same run: --rounds
rounds, before and after one after the other in each, so that a change of the machine's load falls on
both alike, each figure the median over the rounds (every round's figures and load average kept).
Each step is timed in C, and a step's cost is its median over the repeats (the host's noise out): per
build the mean, the median, the 99th percentile and the worst of the steps' costs, and the wall time
per step of a whole run (its median over the repeats, the noise in). --core N runs the benchmark, and
the drivers it starts, on core N alone.

Every protocol is a host's loop (benchmarks/fmu_driver.c `loop`): each step sets the input,
calls doStep and reads all six outputs, the margin among them.

- held: the inputs stay at their start values (nothing is set);
- step: at t = 0.5 s, pressure 100 -> 120 Pa, matrix field 0 -> 5 MV/m, or fiber field 12 -> 6 MV/m;
- sine, set every step at 2 Hz: pressure 100 + 20 sin, matrix field 3 + 3 sin, fiber field 6 + 6 sin [MV/m];
- ramp: the pressure from 100 Pa to 1,200 Pa at 3 s, 90 % of the default shell's pressure
  maximum (1,327 Pa, benchmarks/extremes.py).

Per configuration, the wall time of building its FMU (generating and compiling it). Per protocol:
the median step, the worst step (each step's median over the repeats, so that the host's noise is
left out) and the median cost of reading the outputs alone. Beside the FMU,
contractile.reduced.native's `follow` runs the fiber sine from Python. Each configuration's
error against the full field on the default scene: the steady peak (the held run at 3 s,
12 eta_bar after the field) and t90 of the step response (reduced.native, the same N).

Goals (the fiber sine at 1 ms, every output read; issue 33): for the default build (the shell at
12 elements, within 1 % on the peak and 2 % on t90) a mean step <= 8 µs, a median <= 6 µs, the 99th
percentile <= 3x the median and the worst step <= 5x the median; <= 1 µs for the cap; reading the
outputs <= 10 % of a step.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_before import build_before, install
from fmu_driver import compile_driver, time_loop
from record import write_record
from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.fmu.build import build
from contractile.app.accuracy import compiled_errors, reference_values
from contractile.reduced.native import NativeModel


T_END = 3.0
PROTOCOLS = [  # name, shape, input (0 pressure, 1 matrix, 2 fiber field), base, amplitude
    ("held", "held", 2, 12e6, 0.0),
    ("step pressure", "step", 0, 100.0, 20.0), ("step matrix", "step", 1, 0.0, 5e6), ("step fiber", "step", 2, 12e6, -6e6),
    ("sine pressure", "sine", 0, 100.0, 20.0), ("sine matrix", "sine", 1, 3e6, 3e6), ("sine fiber", "sine", 2, 6e6, 6e6),
    ("ramp pressure", "ramp", 0, 100.0, 1100.0),
]


def errors_against_the_full_field(rung: str, nodes: int, peak_m: float) -> tuple[float, float | None]:
    """[%] of the FMU's held peak and of t90 (contractile.app.accuracy: the FMU's code, at the same N)."""
    truth = reference_values(DEFAULT_SCENE)
    t90 = compiled_errors(DEFAULT_SCENE, rung, nodes)["t90_s"]
    return 100 * (peak_m / truth["peak_deflection_m"] - 1), None if t90 is None else 100 * t90


def native_sine(rung: str, nodes: int, h: float, repeats: int) -> float:
    """Median wall time per step of reduced.native's follow on the fiber sine (inputs sampled beforehand)."""
    model = NativeModel(load_scene(DEFAULT_SCENE), nodes=nodes, rung=rung)
    t = np.arange(round(T_END / h) + 1) * h
    u = np.column_stack([np.full_like(t, 100.0), np.zeros_like(t), 6e6 + 6e6 * np.sin(2 * np.pi * 2 * t)])
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        model.follow(t, u)
        walls.append((time.perf_counter() - start) / (len(t) - 1))
    return statistics.median(walls)


def sine_at_1ms(driver, binary, guid, repeats: int) -> dict:
    """The fiber sine at 1 ms on a compiled driver and FMU binary: its loop's figures [µs] (fmu_driver.c),
    and the load average when it ran."""
    load = os.getloadavg()[0]
    r = time_loop(driver, binary, guid, 1e-3, T_END, repeats, "sine", 2, 6e6, 6e6)
    keys = ("mean_step_s", "median_step_s", "p99_step_s", "worst_step_s", "wall_step_s", "median_read_s")
    figures = {key[:-2] + "_us": r[key] * 1e6 for key in keys}
    return {**figures, "p99_over_median": r["p99_step_s"] / r["median_step_s"],
            "worst_over_median": r["worst_step_s"] / r["median_step_s"], "worst_at_s": r["worst_at_s"],
            "state_bytes": int(r["state_bytes"]), "load_average_1min": load}


def sine_rounds(builds: dict, workdir, repeats: int, rounds: int) -> dict:
    """The fiber sine at 1 ms on each build ({name: FMU path}), in `rounds` rounds, the builds one after
    the other in each, so that a change of the machine's load falls on all of them alike. Per build: each
    figure the median over the rounds, and every round's figures under "rounds"."""
    drivers = {name: compile_driver(path, Path(workdir, name)) for name, path in builds.items()}
    runs = {name: [] for name in builds}
    for _ in range(rounds):
        for name, (driver, binary, guid) in drivers.items():
            runs[name].append(sine_at_1ms(driver, binary, guid, repeats))
    result = {}
    for name, figures in runs.items():
        median = {key: statistics.median(f[key] for f in figures) for key in figures[0] if key != "worst_at_s"}
        median["state_bytes"] = figures[-1]["state_bytes"]
        middle = min(figures, key=lambda f: abs(f["worst_step_us"] - median["worst_step_us"]))  # when it came
        result[name] = {**median, "worst_at_s": middle["worst_at_s"], "rounds": figures}
    return result


def loop_table(before: dict, after: dict) -> None:
    """Before and after, build by build: the fiber sine at 1 ms, every step timed in C."""
    print("\n| rung | N | build | mean step | median | p99 | worst | p99/median | worst/median | wall per step | "
          "FMU state |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for config in after:
        rung, _, n = config.partition(":")
        for name, figures in (("before", before.get(config)), ("after", after[config])):
            if figures is None:
                continue
            f = figures
            print(f"| {rung} | {n} | {name} | {f['mean_step_us']:.2f} µs | {f['median_step_us']:.2f} µs | "
                  f"{f['p99_step_us']:.2f} µs | {f['worst_step_us']:.1f} µs | {f['p99_step_us'] / f['median_step_us']:.1f} | "
                  f"{f['worst_step_us'] / f['median_step_us']:.1f} | {f['wall_step_us']:.2f} µs | "
                  f"{f['state_bytes']:,} bytes |", flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=["cap", "shell:12", "shell:20", "membrane:40"],
                        help="rung[:elements]")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=float, nargs="+", default=[1e-3, 1e-2], help="communication steps [s]")
    parser.add_argument("--before", default="ed09ff5", help="the commit whose FMU is the before ('none': no before)")
    parser.add_argument("--record", default="fmu_loop", help="the data file's name in docs/data/")
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds of the fiber sine at 1 ms, before and after one after the other in each")
    parser.add_argument("--core", type=int, default=None, help="run on this CPU core alone (sched_setaffinity)")
    opts = parser.parse_args(argv)
    if opts.core is not None:  # the drivers, started from here, run on it too
        os.sched_setaffinity(0, {opts.core})
    scene = load_scene(DEFAULT_SCENE)
    load_at_start = os.getloadavg()[0]
    print(f"scene {DEFAULT_SCENE}; {T_END:g} s per run, {opts.repeats} repeats, the fiber sine at 1 ms in {opts.rounds} "
          f"rounds; times from C (fmu_driver.c); load average {load_at_start:.1f}\n")
    print("| rung | N | step | protocol | median step | worst step (at) | worst/median | worst after the first step | "
          "reading the outputs | read/step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    summary, rows, records, loops, loops_before = [], [], {}, {}, {}
    with tempfile.TemporaryDirectory() as before_tmp:
        site = install(opts.before, before_tmp) if opts.before != "none" else None
        for config in opts.configs:
            rung, _, n = config.partition(":")
            nodes = int(n) if n else 1
            with tempfile.TemporaryDirectory() as tmp:
                start = time.perf_counter()
                path = build(scene, Path(tmp, "m.fmu"), 2, nodes, rung)
                build_s = time.perf_counter() - start
                builds = {"after": path}
                if site is not None:  # the same loop on the code before, in the same rounds as this build's
                    builds["before"] = build_before(site, DEFAULT_SCENE, Path(tmp, "before.fmu"), 2, nodes, rung)
                measured = sine_rounds(builds, tmp, opts.repeats, opts.rounds)
                loops[config] = measured["after"]
                if site is not None:
                    loops_before[config] = measured["before"]
                driver, binary, guid = compile_driver(path, tmp)
                for h in opts.steps:
                    for name, shape, k, base, amplitude in PROTOCOLS:
                        r = time_loop(driver, binary, guid, h, T_END, opts.repeats, shape, k, base, amplitude)
                        median, worst, read = r["median_step_s"] * 1e6, r["worst_step_s"] * 1e6, r["median_read_s"] * 1e6
                        later = r["worst_after_first_s"] * 1e6
                        print(f"| {rung} | {n or ''} | {h * 1e3:g} ms | {name} | {median:.2f} µs | {worst:.1f} µs "
                              f"({r['worst_at_s']:g} s) | {worst / median:.1f} | {later / median:.1f} | {read:.2f} µs | "
                              f"{100 * read / median:.0f} % |", flush=True)
                        rows.append({"config": config, "step_s": h, "protocol": name, "mean_step_us": r["mean_step_s"] * 1e6,
                                     "median_step_us": median, "p99_step_us": r["p99_step_s"] * 1e6,
                                     "worst_step_us": worst, "worst_at_s": r["worst_at_s"],
                                     "worst_over_median": worst / median,
                                     "worst_after_first_over_median": later / median, "read_us": read,
                                     "read_fraction": read / median})
                        if name == "held" and h == opts.steps[0]:
                            peak = r["peak_deflection_m"]
                        if name == "sine fiber" and h == 1e-3:
                            summary.append((rung, n, median, worst / median, later / median, 100 * read / median))
                            worst_us = worst
            peak_error, t90_error = errors_against_the_full_field(rung, nodes, peak) if rung != "cap" else \
                (errors_against_the_full_field(rung, 1, peak)[0], None)
            native = native_sine(rung, nodes, 1e-3, opts.repeats) * 1e6
            summary[-1] += (peak_error, t90_error, native)
            records[config] = {"median_step_us": summary[-1][2], "worst_step_us": worst_us,
                               "worst_over_median": summary[-1][3], "worst_after_first_over_median": summary[-1][4],
                               "read_fraction": summary[-1][5] / 100, "peak_vs_full_field_percent": peak_error,
                               "t90_vs_full_field_percent": t90_error, "native_follow_us": native, "build_s": build_s,
                               "loop": loops[config]}
    print("\n| rung | N | sine at 1 ms: median step | worst/median | after the first step | read/step | "
          "reduced.native follow | peak vs full field | t90 vs full field |")
    print("|---|---|---|---|---|---|---|---|---|")
    for rung, n, median, ratio, later, read, peak_error, t90_error, native in summary:
        t90 = "—" if t90_error is None else f"{t90_error:+.2f} %"
        print(f"| {rung} | {n or ''} | {median:.2f} µs | {ratio:.1f} | {later:.1f} | {read:.0f} % | {native:.2f} µs | "
              f"{peak_error:+.2f} % | {t90} |")
    loop_table(loops_before, loops)
    print("\ngoals (sine at 1 ms, issue 33): the default build (shell:12) mean <= 8 µs, median <= 6 µs, p99 <= 3x "
          "median, worst <= 5x median; <= 1 µs for the cap; reading <= 10 % of a step")
    path = write_record(opts.record, {"scene": DEFAULT_SCENE, "t_end_s": T_END, "repeats": opts.repeats,
                                      "rounds": opts.rounds, "core": opts.core,
                                      "load_average_1min_at_start": load_at_start,
                                      "before_commit": None if opts.before == "none" else opts.before,
                                      "summary": records, "before": loops_before, "protocols": rows})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
