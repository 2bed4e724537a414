"""Full-field cost of `circle-passive` per mesh level, one core.

    python -m benchmarks.fullfield [--levels coarse medium fine paper]

Prints DOFs, load steps, Newton iterations (and per step), assembly and
linear-solve seconds per iteration, total wall time and peak memory. Each
level runs in its own process (clean peak memory, one thread for MKL/BLAS).
Goals (issue 3): paper level <= 3 min, <= 6 Newton iterations per step on
average, assembly <= linear solve per iteration.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def measure(level: str) -> dict:
    """One level, in this process."""
    import fullfield.solver as solver
    from contractile.scene import load_scene
    from fullfield.linsolve import available_solver
    from fullfield.mesh import sheet_mesh
    from fullfield.model import SolidSheet
    from fullfield.steady import solve_steady

    scene = load_scene("circle-passive")
    start = time.perf_counter()
    model = SolidSheet(scene, sheet_mesh(scene, level), relaxed=True)
    setup = time.perf_counter() - start
    timers = {"assembly": 0.0, "solve": 0.0, "assemblies": 0, "solves": 0}

    def timed(fn, key: str, count: str):
        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                timers[key] += time.perf_counter() - t
                timers[count] += 1

        return wrapper

    model.evaluate = timed(model.evaluate, "assembly", "assemblies")
    solver.linear_solve = timed(solver.linear_solve, "solve", "solves")
    state = solve_steady(scene, model=model)
    wall = time.perf_counter() - start
    steps = [n for s in state.stats for n in s.iterations]
    return {
        "level": level, "elements": model.n_el, "dofs": model.n_free, "solver": available_solver(),
        "load_steps": len(steps), "newton_iterations": sum(steps), "step_cuts": sum(s.cuts for s in state.stats),
        "assembly_s_per_call": timers["assembly"] / max(timers["assemblies"], 1),
        "solve_s_per_call": timers["solve"] / max(timers["solves"], 1),
        "setup_s": setup, "wall_s": wall, "peak_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_deflection_mm": 1e3 * state.peak_deflection_m,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", nargs="+", default=["coarse", "medium", "fine"])
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure one level, print JSON
    opts = parser.parse_args(argv)
    if opts.one:
        print(json.dumps(measure(opts.one)))
        return
    header = (f"{'level':<8}{'elements':>9}{'dofs':>9}{'steps':>6}{'Newton':>7}{'/step':>6}{'asm s/it':>9}"
              f"{'solve s/it':>11}{'asm/solve':>10}{'wall s':>8}{'peak MiB':>9}{'peak mm':>9}")
    print(header)
    for level in opts.levels:
        proc = subprocess.run([sys.executable, "-m", "benchmarks.fullfield", "--one", level], capture_output=True,
                              text=True, env={**os.environ, **ONE_THREAD})
        if proc.returncode != 0:
            print(f"{level:<8} failed: {proc.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        print(f"{r['level']:<8}{r['elements']:>9}{r['dofs']:>9}{r['load_steps']:>6}{r['newton_iterations']:>7}"
              f"{r['newton_iterations'] / r['load_steps']:>6.1f}{r['assembly_s_per_call']:>9.3f}{r['solve_s_per_call']:>11.3f}"
              f"{r['assembly_s_per_call'] / r['solve_s_per_call']:>10.2f}{r['wall_s']:>8.1f}{r['peak_MiB']:>9.0f}"
              f"{r['peak_deflection_mm']:>9.4f}", flush=True)
    print(f"linear solver: {r['solver'] if opts.levels else '-'}; goals: paper <= 180 s, <= 6 Newton/step, asm/solve <= 1")


if __name__ == "__main__":
    main()
