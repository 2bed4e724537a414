"""Cost of the FMU: one doStep timed from C, per rung and node count, one run.

    python benchmarks/fmu.py [--nodes 20 40 80] [--repeats 7]

For each FMU (FMI 2.0, default scene) the C driver (benchmarks/fmu_driver.c)
loads the binary and runs the default experiment, 3 s, at a communication
step of 1 ms (and 10 ms), with no importer in between. Prints the median time
of one doStep, simulated seconds per wall second, the same run through fmpy
for scale, and the rung's steady error against the full field on the same
scene. Goals: <= 20 µs per doStep (>= 50x real time) for the rung
and N that meet 1 % against the full field; <= 1 µs for the cap rung.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import fmpy

from fmu_driver import compile_driver, time_steps
from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.fmu.build import build
from contractile.fullfield.reference import REFERENCE_DIR


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80], help="membrane elements")
    parser.add_argument("--shell-nodes", type=int, nargs="+", default=[10, 20, 40], help="shell elements")
    parser.add_argument("--repeats", type=int, default=7)
    opts = parser.parse_args(argv)
    scene = load_scene(DEFAULT_SCENE)
    reference = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}.json").read_text())["data"]["peak_deflection_m"]
    print(f"scene {DEFAULT_SCENE}; full-field steady peak {reference * 1e3:.4f} mm (reference/fullfield, axi-fine)")
    print(f"{'rung':<10}{'N':>5}{'doStep 1 ms':>14}{'real time':>11}{'doStep 10 ms':>14}{'fmpy 3 s':>10}"
          f"{'peak at 3 s':>13}{'vs full field':>15}")
    for rung, n in [("cap", 1)] + [("membrane", n) for n in opts.nodes] + [("shell", n) for n in opts.shell_nodes]:
        with tempfile.TemporaryDirectory() as tmp:
            path = build(scene, Path(tmp, "m.fmu"), 2, n, rung)
            driver, binary, guid = compile_driver(path, tmp)
            fine = time_steps(driver, binary, guid, 3000, 1e-3, opts.repeats)
            coarse = time_steps(driver, binary, guid, 300, 1e-2, opts.repeats)
            walls = []
            for _ in range(3):
                start = time.perf_counter()
                fmpy.simulate_fmu(str(path), stop_time=3.0, step_size=1e-3, output_interval=1e-3)
                walls.append(time.perf_counter() - start)
        peak = fine["peak_deflection_m"]
        print(f"{rung:<10}{n if rung != 'cap' else '':>5}{fine['per_step_s'] * 1e6:>10.2f} µs"
              f"{1e-3 / fine['per_step_s']:>10.0f}x"
              f"{coarse['per_step_s'] * 1e6:>11.1f} µs{statistics.median(walls):>9.2f}s{peak * 1e3:>10.4f} mm"
              f"{100 * (peak / reference - 1):>+14.2f}%", flush=True)
    print("goals: <= 20 µs per doStep for the rung and N that meet 1 % (the shell), <= 1 µs for the cap")


if __name__ == "__main__":
    main()
