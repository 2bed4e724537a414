"""Full-field cost of `circle-passive` per mesh level, one core.

    python benchmarks/fullfield.py [--levels coarse medium fine paper]

Prints DOFs, load steps, Newton iterations (and per step), assembly and
linear-solve seconds per iteration, total wall time and peak memory. Each
level runs in its own process (clean peak memory, one thread for MKL/BLAS).
A level is solved by mesh sequencing (fullfield/sequence.py): every coarser
level first, each starting the next. Steps and Newton iterations are given
for the level itself and over the whole sequence; assembly and solve times
are the level's own, as is the volume constraint's (its projection and the
second-order correction, fullfield/isochoric.py, per Newton iteration); the
wall time is the whole sequence's, set-up included.
`--walk` times the level's own load path instead (no sequencing).
Goals: paper level <= 3 min, <= 6 Newton iterations per step on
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


def measure(level: str, sequence: bool = True) -> dict:
    """One level, in this process."""
    import contractile.fullfield.solver as solver
    from contractile.fullfield.isochoric import MeanDilatation
    from contractile.scene import load_scene
    from contractile.fullfield.linsolve import available_solver
    from contractile.fullfield.mesh import sheet_mesh
    from contractile.fullfield.model import SolidSheet
    from contractile.fullfield.steady import solve_steady

    scene = load_scene("circle-passive")
    start = time.perf_counter()
    model = SolidSheet(scene, sheet_mesh(scene, level), relaxed=True)
    setup = time.perf_counter() - start
    timers = {"assembly": 0.0, "solve": 0.0, "volume": 0.0, "assemblies": 0, "solves": 0, "volumes": 0}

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
    solve_any = solver.linear_solve
    solve_here = timed(solve_any, "solve", "solves")
    solver.linear_solve = lambda K, b: (solve_here if K.shape[0] == model.n_free else solve_any)(K, b)  # this level's only
    project_any = MeanDilatation.project
    project_here = timed(project_any, "volume", "volumes")
    MeanDilatation.project = lambda self, *args: (project_here if self.model is model else project_any)(self, *args)
    state = solve_steady(scene, model=model, sequence=sequence)
    wall = time.perf_counter() - start
    steps = [n for s in state.stats for n in s.iterations]
    return {
        "level": level, "elements": model.n_el, "dofs": model.n_free, "solver": available_solver(),
        "load_steps": len(steps), "newton_iterations": sum(steps), "step_cuts": sum(s.cuts for s in state.stats),
        "sequence": " > ".join(run.level for run in state.levels),
        "all_load_steps": sum(run.load_steps for run in state.levels),
        "all_newton_iterations": sum(run.newton_iterations for run in state.levels),
        "assembly_s_per_call": timers["assembly"] / max(timers["assemblies"], 1),
        "solve_s_per_call": timers["solve"] / max(timers["solves"], 1),
        "volume_s_per_iteration": timers["volume"] / max(timers["solves"], 1),  # projections and corrections
        "setup_s": setup, "wall_s": wall, "peak_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_deflection_mm": 1e3 * state.peak_deflection_m,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", nargs="+", default=["coarse", "medium", "fine"])
    parser.add_argument("--walk", action="store_true", help="the level's own load path, no mesh sequencing")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure one level, print JSON
    opts = parser.parse_args(argv)
    if opts.one:
        print(json.dumps(measure(opts.one, sequence=not opts.walk)))
        return
    header = (f"{'level':<8}{'elements':>9}{'dofs':>9}{'steps':>6}{'Newton':>7}{'/step':>6}{'all /step':>10}"
              f"{'asm s/it':>9}{'solve s/it':>11}{'asm/solve':>10}{'vol s/it':>9}{'wall s':>8}{'peak MiB':>9}{'peak mm':>10}  sequence")
    print(header)
    for level in opts.levels:
        proc = subprocess.run([sys.executable, __file__, "--one", level] + ["--walk"] * opts.walk,
                              capture_output=True, text=True, env={**os.environ, **ONE_THREAD})
        if proc.returncode != 0:
            print(f"{level:<8} failed: {proc.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        all_per_step = f"{r['all_newton_iterations']}/{r['all_load_steps']}"
        print(f"{r['level']:<8}{r['elements']:>9}{r['dofs']:>9}{r['load_steps']:>6}{r['newton_iterations']:>7}"
              f"{r['newton_iterations'] / r['load_steps']:>6.1f}{all_per_step:>10}{r['assembly_s_per_call']:>9.3f}"
              f"{r['solve_s_per_call']:>11.3f}{r['assembly_s_per_call'] / r['solve_s_per_call']:>10.2f}"
              f"{r['volume_s_per_iteration']:>9.3f}{r['wall_s']:>8.1f}"
              f"{r['peak_MiB']:>9.0f}{r['peak_deflection_mm']:>10.5f}  {r['sequence']}", flush=True)
    print(f"linear solver: {r['solver'] if opts.levels else '-'}; goals: paper <= 180 s, <= 6 Newton/step, asm/solve <= 1")


if __name__ == "__main__":
    main()
