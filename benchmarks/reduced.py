"""Cost of the reduced model, per rung and node count, against the full field, one run.

    python -m benchmarks.reduced [--scene circle-spiral45-fiber12] [--nodes 20 40 80] [--repeats 5]

Prints the median wall time of one steady solve and of the default transient
protocol (build of the DAE, instant solve and IDAS, as `contractile run` does), and the speed-up against the full-field axisymmetric reference level
(axi-fine) on the same scene, measured here. Goals (issue 4): steady < 5 ms
for the membrane rung at the N converged to 0.1 %, transient < 50 ms.
"""

from __future__ import annotations

import argparse
import statistics
import time

from contractile.scene import load_scene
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
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--repeats", type=int, default=5)
    opts = parser.parse_args(argv)
    scene = load_scene(opts.scene)
    transient = load_scene(opts.scene, ["protocol.steady=false"])
    from fullfield.steady import solve_steady as fullfield_steady

    ff_steady, ff_state = median_time(lambda: fullfield_steady(scene, "axi-fine"), 1)
    print(f"scene {opts.scene}; full field axi-fine steady: {ff_steady:.2f} s, peak {ff_state.peak_deflection_m * 1e3:.4f} mm")
    print(f"{'rung':<10}{'N':>5}{'steady ms':>11}{'transient ms':>14}{'peak mm':>10}{'speed-up':>10}")
    for n in opts.nodes:
        steady_s, state = median_time(lambda: solve_steady(scene, n), opts.repeats)
        transient_s, _ = median_time(lambda: step_response(transient, n), max(1, opts.repeats // 2))
        print(f"{'membrane':<10}{n:>5}{1e3 * steady_s:>11.1f}{1e3 * transient_s:>14.1f}"
              f"{state.profile()['z'][0] * 1e3:>10.4f}{ff_steady / steady_s:>10.0f}x", flush=True)
    print("goals: steady < 5 ms, transient < 50 ms (membrane rung); the shell rung is not built yet")


if __name__ == "__main__":
    main()
