"""Cost of the reduced model, per rung and node count, against the full field, one run.

    python -m benchmarks.reduced [--scene circle-spiral45-fiber12] [--nodes 20 40 80] [--shell-nodes 10 20 40]

Prints the median wall time of one steady solve and of the default transient
protocol (build of the DAE, instant solve and IDAS, as `contractile run` does),
the peak against the committed full-field reference, and the speed-up against
the full-field axisymmetric solid (axi-fine) on the same scene, measured here.
The compiled kernels are built (and cached) before the timing. Goals
(issue 4): membrane steady < 5 ms at the N converged to 0.1 %, transient
< 50 ms; shell steady < 20 ms at the N that meets 1 %, transient < 200 ms.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from contractile.scene import load_scene
from fullfield.reference import REFERENCE_DIR
from reduced.steady import solve_steady
from reduced.dae import step_response


def median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="circle-spiral45-fiber12")
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80], help="membrane elements")
    parser.add_argument("--shell-nodes", type=int, nargs="+", default=[10, 20, 40], help="shell elements")
    parser.add_argument("--repeats", type=int, default=5)
    opts = parser.parse_args(argv)
    scene = load_scene(opts.scene)
    transient = load_scene(opts.scene, ["protocol.steady=false"])
    reference = json.loads((REFERENCE_DIR / f"{opts.scene}.json").read_text())["data"]["peak_deflection_m"]
    from fullfield.steady import solve_steady as fullfield_steady

    ff_steady, ff_state = median_time(lambda: fullfield_steady(scene, "axi-fine"), 1)
    print(f"scene {opts.scene}; full field axi-fine steady: {ff_steady:.2f} s, peak {ff_state.peak_deflection_m * 1e3:.4f} mm")
    print(f"{'rung':<10}{'N':>5}{'steady ms':>11}{'transient ms':>14}{'peak mm':>10}{'vs ref':>9}{'speed-up':>10}")
    rows = [("cap", 1)] + [("membrane", n) for n in opts.nodes] + [("shell", n) for n in opts.shell_nodes]
    for rung, n in rows:
        solve_steady(scene, n, rung=rung)  # compile (or load) the kernels outside the timing
        steady_s, state = median_time(lambda: solve_steady(scene, n, rung=rung), opts.repeats)
        transient_s, _ = median_time(lambda: step_response(transient, n, rung=rung), max(1, opts.repeats // 2))
        peak = state.profile()["z"][0]
        print(f"{rung:<10}{n if rung != 'cap' else '':>5}{1e3 * steady_s:>11.1f}{1e3 * transient_s:>14.1f}"
              f"{peak * 1e3:>10.4f}{100 * (peak / reference - 1):>+8.2f}%{ff_steady / steady_s:>10.0f}x", flush=True)
    print("goals: membrane steady < 5 ms, transient < 50 ms; shell steady < 20 ms, transient < 200 ms")


if __name__ == "__main__":
    main()
