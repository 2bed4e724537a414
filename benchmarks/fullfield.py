"""Full-field cost of `circle-passive` per mesh level, one core.

    python benchmarks/fullfield.py [--levels coarse medium fine paper] [--threads N]
        [--baseline PYTHON SCRIPT] [--stage LABEL PYTHON SCRIPT ...] [--record NAME]
    python benchmarks/fullfield.py --factorizations LEVEL [--record NAME]
    python benchmarks/fullfield.py --time-order [--record NAME]
    python benchmarks/fullfield.py --transient-references [--record NAME]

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
Peak memory is the process's peak resident size (VmHWM). `--threads N` gives
MKL N threads (the element loops stay serial). `--baseline PYTHON SCRIPT` also
runs SCRIPT (this benchmark in an earlier checkout) with PYTHON (its install)
on each level, alternating with this code, so that the ratio is measured in
one run. `--stage LABEL PYTHON SCRIPT` (repeatable) runs an intermediate checkout the
same way: what each change bought. `--factorizations LEVEL` times one PARDISO analysis,
factorization and solve of the converged tangent of LEVEL per ordering and matrix type, with
the factor's size and PARDISO's own peak memory, and the solver's own Factorization: the cost
that bounds an iteration. `--krylov-rates LEVEL` measures how fast CG converges on a Newton
iteration's tangent preconditioned with an earlier iteration's factorization (what
linsolve.TangentSolver relies on). `--time-order` integrates the viscous relaxation of the coarse sheet held at a
fixed stretch (λ = 1.2 along its fibers, to t = 2 η̄) with the full field's SDIRK2 and with
backward Euler at four steps, against the exact solution (tests/test_fullfield_sdirk2.py
holds the same), and gives the observed orders. `--transient-references` collects the
committed transient references' values and time studies (what docs/fullfield.md quotes). `--record NAME` writes the figures to docs/data/NAME.json
(benchmarks/record.py). Goals (issue 25): paper <= 45 s and <= 2 GB on one
core, >= 2.5x faster than the baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

def threads_env(n: int) -> dict:
    return {"OMP_NUM_THREADS": str(n), "MKL_NUM_THREADS": str(n), "OPENBLAS_NUM_THREADS": str(n)}


def peak_resident_MiB() -> float:
    """VmHWM of this process [MiB]."""
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(level: str, sequence: bool = True) -> dict:
    """One level, in this process."""
    import contractile.fullfield.linsolve as linsolve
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
    solver.linear_solve = lambda K, b, **kw: (solve_here if K.shape[0] == model.n_free else solve_any)(K, b, **kw)  # this level's only
    tangent_any = linsolve.TangentSolver.solve  # the Newton's corrections where it reuses its factorization
    tangent_here = timed(tangent_any, "solve", "solves")
    tangents = []

    def tangent_solve(self, K, b, rtol=None):
        if K.shape[0] != model.n_free:
            return tangent_any(self, K, b, rtol)
        if self not in tangents:
            tangents.append(self)
        return tangent_here(self, K, b, rtol)

    linsolve.TangentSolver.solve = tangent_solve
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
        "factorizations": sum(t.factorizations for t in tangents) if tangents else timers["solves"],
        "krylov_iterations": [n for t in tangents for n in t.krylov_iterations],
        "setup_s": setup, "wall_s": wall, "peak_MiB": peak_resident_MiB(),
        "peak_deflection_mm": 1e3 * state.peak_deflection_m,
    }


def time_order(stretch: float = 1.2, end: float = 2.0, steps=(0.2, 0.1, 0.05, 0.025)) -> dict:
    """|q(end) − q_exact| per step h for SDIRK2 and backward Euler, and the observed orders."""
    import math

    import numpy as np
    from scipy.optimize import brentq
    from contractile.scene import load_scene
    from contractile.fullfield import sdirk2
    from contractile.fullfield.build import make_model

    model = make_model(load_scene("circle-fiber12"), "coarse", relaxed=False)
    F = np.diag([1 / stretch, stretch, 1.0])
    u = ((model.X @ F.T) - model.X).reshape(-1)
    G = lambda x: math.log((x - 1) / x) + 1 / x  # noqa: E731  (exact: G(x) = G(x0) − t/η̄)
    x_end = brentq(lambda x: G(x) - (G(stretch**2) - end), 1 + 1e-15, stretch**2, xtol=1e-16, rtol=1e-15)
    exact = 0.5 * math.log(stretch**2 / x_end)

    def solve(q_base, h_stage, fraction):
        return None, model.evaluate(u[model.free], q_base, h_stage, 0.0, 0.0, False, u_pinned=u)[2]

    out = {"stretch": stretch, "end_over_eta": end, "steps_over_eta": list(steps), "exact_q": exact}
    for scheme in ("sdirk2", "backward_euler"):
        errors = []
        for h in steps:
            q = np.zeros((model.n_el, model.n_qp))
            for _ in range(round(end / h)):
                q = sdirk2.step(q, h, solve)[1] if scheme == "sdirk2" else solve(q, h, 1.0)[1]
            errors.append(float(abs(q.flat[0] - exact)))
        out[scheme] = {"errors": errors, "observed_orders": [math.log2(a / b) for a, b in zip(errors, errors[1:])]}
    return out


def krylov_rates(level: str, iterations: int = 40) -> dict:
    """The convergence of the preconditioned Krylov solve that reuses a factorization
    (linsolve.TangentSolver): the exact Newton path of LEVEL from its coarser level's state, and at
    each iteration k >= 1 CG on K_k preconditioned with K_{k-1}'s LDLᵀ and with K_0's, `iterations`
    steps: the true relative residual after each, the iterations to 1e-3 and 1e-6, and the mean
    rate over the first ten (relative residual^(1/10); CG's residual is not monotone)."""
    import numpy as np
    import scipy.sparse.linalg as spla
    import contractile.fullfield.solver as solver
    from contractile.fullfield import linsolve
    from contractile.fullfield.build import coarser_level, make_model
    from contractile.fullfield.sequence import transfer
    from contractile.fullfield.steady import PROJECTIONS, SEQUENCED_NEWTON, newton_options, solve_steady
    from contractile.scene import load_scene

    scene = load_scene("circle-passive")
    coarser = solve_steady(scene, coarser_level(scene, level))
    model = make_model(scene, level, relaxed=True)
    guess = model.dilatation.project(transfer(coarser.model, coarser.u, model), 1.0, PROJECTIONS)
    q = np.zeros((model.n_el, model.n_qp))
    held, rows = [], []

    def exact_with_study(K, b, symmetric=False):
        preconditioners = ([("previous", held[-1])] + ([("first", held[0])] if len(held) > 1 else [])) if held else []
        for label, f in preconditioners:
            residuals = []
            M = spla.LinearOperator(K.shape, matvec=f.solve, dtype=float)
            spla.cg(K, b, rtol=1e-14, maxiter=iterations, M=M,
                    callback=lambda x: residuals.append(float(np.linalg.norm(b - K @ x) / np.linalg.norm(b))))
            reach = {f"iterations_to_{tol:.0e}": next((j + 1 for j, r in enumerate(residuals) if r <= tol), None)
                     for tol in (1e-3, 1e-6)}
            rows.append({"newton_iteration": len(held), "preconditioner": f"K_{len(held) - 1 if label == 'previous' else 0}",
                         "relative_residuals": residuals, **reach,
                         "rate_first_10": residuals[min(9, len(residuals) - 1)] ** (1 / min(10, len(residuals)))})
            print(f"iteration {len(held)}, {rows[-1]['preconditioner']}: {reach} (of {iterations}); rate over the first 10 "
                  f"{rows[-1]['rate_first_10']:.3f}", flush=True)
        f = linsolve.Factorization("symmetric").factor(K)
        held.append(f)
        return f.solve(b)

    solver.linear_solve = exact_with_study
    options = {**newton_options(model), "reuse_factorization": False}
    _, _, history = solver.newton(lambda x, nt: model.evaluate(x, q, 0.0, scene.load.pressure_Pa, 0.0, nt, relaxed=True),
                                  guess, **options, **SEQUENCED_NEWTON)
    return {"level": level, "dofs": model.n_free, "newton_residuals": history, "cg": rows}


ORDERINGS = {0: "minimum degree", 2: "METIS nested dissection", 3: "METIS, OpenMP"}


def factorizations(level: str) -> list[dict]:
    """Analysis (phase 11), factorization (22) and solve (33) of LEVEL's converged tangent, per
    ordering (iparm 2) and matrix type (11: LU of K; −2: Bunch–Kaufman LDLᵀ of its upper triangle,
    iparm 21 = 1), for LDLᵀ with METIS also two-level (iparm 24 = 1), with the factor's nonzeros
    (iparm 18) and PARDISO's peak memory (iparms 15–17) [MiB]; first the solver's own
    Factorization (fullfield/linsolve.py, PARDISO's defaults): its analysis with the first
    factorization (phase 12), a refactorization (22) and a solve."""
    import numpy as np
    from pypardiso import PyPardisoSolver
    from contractile.scene import load_scene
    from contractile.fullfield.linsolve import Factorization, _upper_triangle
    from contractile.fullfield.steady import solve_steady

    scene = load_scene("circle-passive")
    state = solve_steady(scene, level)
    model = state.model
    R, K, _ = model.evaluate(state.u.reshape(-1)[model.free], np.zeros((model.n_el, model.n_qp)), 0.0,
                             scene.load.pressure_Pa, 0.0, True, relaxed=True)
    K.sort_indices()
    rows = []
    b = np.asfortranarray(np.ones((K.shape[0], 1)))
    own = Factorization("symmetric")
    times = {}
    for key, step in (("analysis_and_factorization_s", lambda: own.factor(K)), ("factorization_s", lambda: own.factor(K)),
                      ("solve_s", lambda: own.solve(b))):
        start = time.perf_counter()
        x = step()
        times[key] = time.perf_counter() - start
    pardiso = own._pardiso
    rows.append({"mtype": -2, "ordering": f"the solver's (iparm 2 = {int(pardiso.get_iparm(2))})", **times,
                 "analysis_s": times["analysis_and_factorization_s"] - times["factorization_s"],
                 "factor_nonzeros": int(pardiso.get_iparm(18)), "residual": float(np.abs(K @ x[:, 0] - 1.0).max()),
                 "pardiso_peak_MiB": max(int(pardiso.get_iparm(15)), int(pardiso.get_iparm(16)) + int(pardiso.get_iparm(17))) / 1024})
    del own, pardiso
    variants = [(-2, ordering, 0) for ordering in ORDERINGS] + [(-2, 2, 1)] + [(11, ordering, 0) for ordering in ORDERINGS]
    for mtype, ordering, two_level in variants:
        matrix = _upper_triangle(K) if mtype == -2 else K
        solver = PyPardisoSolver(mtype=mtype)
        solver.set_iparm(1, 1)
        solver.set_iparm(2, ordering)
        solver.set_iparm(10, 8 if mtype == -2 else 13)  # the defaults of each type otherwise
        solver.set_iparm(11, 0 if mtype == -2 else 1)
        solver.set_iparm(13, 0 if mtype == -2 else 1)
        solver.set_iparm(18, -1)
        solver.set_iparm(21, 1)  # Bunch–Kaufman pivoting (the default of the symmetric type)
        solver.set_iparm(24, two_level)
        solver._check_A(matrix)
        times = {}
        for phase, key in ((11, "analysis_s"), (22, "factorization_s"), (33, "solve_s")):
            solver.set_phase(phase)
            start = time.perf_counter()
            x = solver._call_pardiso(matrix, b)
            times[key] = time.perf_counter() - start
        residual = float(np.abs(K @ x[:, 0] - 1.0).max())
        memory = max(int(solver.get_iparm(15)), int(solver.get_iparm(16)) + int(solver.get_iparm(17))) / 1024
        name = ORDERINGS[ordering] + (", two-level" if two_level else "")
        rows.append({"mtype": mtype, "ordering": name, **times, "factor_nonzeros": int(solver.get_iparm(18)),
                     "pardiso_peak_MiB": memory, "residual": residual})
        solver.free_memory()
    return [{"level": level, "dofs": model.n_free, "tangent_nonzeros": int(K.nnz), **row} for row in rows]


def _run_one(python: str, script: str, level: str, walk: bool, threads: int) -> dict | str:
    """One level in a child process; adds the child's CPU seconds (user + system), the cost
    that a shared, oversubscribed host does not inflate as it does the wall time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([python, script, "--one", level] + ["--walk"] * walk, capture_output=True, text=True,
                          env={**os.environ, **threads_env(threads)})
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        return proc.stderr.strip().splitlines()[-1]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return result


def _row(label: str, r: dict) -> str:
    all_per_step = f"{r['all_newton_iterations']}/{r['all_load_steps']}"
    return (f"{label:<8}{r['level']:<8}{r['elements']:>9}{r['dofs']:>9}{r['load_steps']:>6}{r['newton_iterations']:>7}"
            f"{r['newton_iterations'] / r['load_steps']:>6.1f}{all_per_step:>10}{r['assembly_s_per_call']:>9.3f}"
            f"{r['solve_s_per_call']:>11.3f}{r['assembly_s_per_call'] / (r['solve_s_per_call'] or float('nan')):>10.2f}"
            f"{r['volume_s_per_iteration']:>9.3f}{r['wall_s']:>8.1f}"
            f"{r['cpu_s']:>7.1f}{r['peak_MiB']:>9.0f}{r['peak_deflection_mm']:>12.7f}  {r['sequence']}")


def _record(opts, data) -> None:
    """docs/data/NAME.json (benchmarks/record.py) when --record NAME is given."""
    if opts.record:
        from record import write_record
        write_record(opts.record, data)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", nargs="+", default=["coarse", "medium", "fine"])
    parser.add_argument("--walk", action="store_true", help="the level's own load path, no mesh sequencing")
    parser.add_argument("--threads", type=int, nargs="+", default=[1],
                        help="MKL threads; several (e.g. 1 2): each level with each, alternating, for the speed-up")
    parser.add_argument("--baseline", nargs=2, metavar=("PYTHON", "SCRIPT"),
                        help="also run an earlier checkout's benchmark script with its interpreter, alternating")
    parser.add_argument("--stage", nargs=3, action="append", default=[], metavar=("LABEL", "PYTHON", "SCRIPT"),
                        help="also run an intermediate checkout the same way (repeatable): what each change bought")
    parser.add_argument("--factorizations", metavar="LEVEL", help="time PARDISO's phases on LEVEL's tangent")
    parser.add_argument("--krylov-rates", metavar="LEVEL", help="CG preconditioned with an earlier Newton iteration's factorization")
    parser.add_argument("--time-order", action="store_true", help="SDIRK2 and backward Euler against the exact relaxation")
    parser.add_argument("--transient-references", action="store_true", help="the committed transient references' time studies")
    parser.add_argument("--record", metavar="NAME", help="write the figures to docs/data/NAME.json")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure one level, print JSON
    opts = parser.parse_args(argv)
    if opts.one:
        print(json.dumps(measure(opts.one, sequence=not opts.walk)))
        return
    if opts.transient_references:
        from contractile.app.reference_build import TRANSIENT_SCENES
        from contractile.reference import reference_dir

        out = {}
        for scene in TRANSIENT_SCENES:
            reference = json.loads((reference_dir() / f"{scene}-transient.json").read_text())
            data = reference["data"]
            out[scene] = {"level": reference["level"], "wall_s": data["wall_s"],
                          **{key: data[key] for key in ("t63_s", "t90_s", "instant_fraction", "time_study", "mesh_study")
                             if key in data}}
            print(scene, {key: out[scene][key] for key in ("t63_s", "t90_s", "instant_fraction")})
        _record(opts, out)
        return
    if opts.krylov_rates:
        os.environ.update(threads_env(opts.threads[0]))
        result = krylov_rates(opts.krylov_rates)
        _record(opts, result)
        return
    if opts.time_order:
        result = time_order()
        for scheme in ("sdirk2", "backward_euler"):
            print(scheme, " ".join(f"{e:.3e}" for e in result[scheme]["errors"]),
                  "orders", " ".join(f"{p:.3f}" for p in result[scheme]["observed_orders"]))
        _record(opts, result)
        return
    if opts.factorizations:
        os.environ.update(threads_env(opts.threads[0]))
        rows = factorizations(opts.factorizations)
        print(f"{'matrix':<8}{'ordering':<26}{'analysis s':>11}{'factor s':>10}{'solve s':>9}{'factor nnz':>13}{'MiB':>8}")
        for r in rows:
            print(f"{'LDLt' if r['mtype'] == -2 else 'LU':<8}{r['ordering']:<26}{r['analysis_s']:>11.2f}{r['factorization_s']:>10.2f}"
                  f"{r['solve_s']:>9.3f}{r['factor_nonzeros']:>13,}{r['pardiso_peak_MiB']:>8.0f}", flush=True)
        _record(opts, {"factorizations": rows, "threads": opts.threads[0]})
        return
    header = (f"{'code':<8}{'level':<8}{'elements':>9}{'dofs':>9}{'steps':>6}{'Newton':>7}{'/step':>6}{'all /step':>10}"
              f"{'asm s/it':>9}{'solve s/it':>11}{'asm/solve':>10}{'vol s/it':>9}{'wall s':>8}{'cpu s':>7}{'peak MiB':>9}{'peak mm':>12}  sequence")
    print(header)
    labels = ["this"] + [f"threads{n}" for n in opts.threads[1:]]  # "this" runs the first count
    stages = [label for label, _, _ in opts.stage]
    runs = {label: [] for label in labels + stages + ["baseline"]}
    for level in opts.levels:
        jobs = [(label, sys.executable, __file__, n) for label, n in zip(labels, opts.threads)]
        jobs += [("baseline", *opts.baseline, opts.threads[0])] if opts.baseline else []  # beside this code's run
        jobs += [(label, python, script, opts.threads[0]) for label, python, script in opts.stage]
        for label, python, script, threads in jobs:
            load = os.getloadavg()[0]
            r = _run_one(python, script, level, opts.walk, threads)
            if isinstance(r, str):
                print(f"{label:<8}{level:<8} failed: {r}")
                continue
            r["load_average_1min_at_start"] = load
            r["threads"] = threads
            runs[label].append(r)
            print(_row(label[:8], r), flush=True)
    ratios = {}
    for mine, theirs in zip(runs["this"], runs["baseline"]):
        if mine["level"] == theirs["level"]:
            ratios[mine["level"]] = {"speed_up": theirs["wall_s"] / mine["wall_s"], "cpu_speed_up": theirs["cpu_s"] / mine["cpu_s"],
                                     "memory_ratio": theirs["peak_MiB"] / mine["peak_MiB"],
                                     "peak_relative_difference": abs(mine["peak_deflection_mm"] / theirs["peak_deflection_mm"] - 1)}
            print(f"{mine['level']}: {ratios[mine['level']]['speed_up']:.2f}x faster in wall time, "
                  f"{ratios[mine['level']]['cpu_speed_up']:.2f}x in CPU time, {ratios[mine['level']]['memory_ratio']:.2f}x "
                  f"less memory, peaks differ by {ratios[mine['level']]['peak_relative_difference']:.1e} (relative)")
    for label in stages:  # each intermediate checkout's CPU-time speed-up over the baseline
        for stage, theirs in zip(runs[label], runs["baseline"]):
            ratios.setdefault(stage["level"], {})[f"{label}_cpu_speed_up"] = theirs["cpu_s"] / stage["cpu_s"]
            print(f"{stage['level']}: {label}: {theirs['cpu_s'] / stage['cpu_s']:.2f}x the baseline in CPU time")
    for label in labels[1:]:
        for one, more in zip(runs["this"], runs[label]):
            ratios.setdefault(one["level"], {})[f"{label}_speed_up"] = one["wall_s"] / more["wall_s"]
            ratios[one["level"]][f"{label}_solve_speed_up"] = one["solve_s_per_call"] / more["solve_s_per_call"]
            print(f"{one['level']}: {label}: {one['wall_s'] / more['wall_s']:.2f}x faster in wall time, "
                  f"{one['solve_s_per_call'] / more['solve_s_per_call']:.2f}x in the linear solve, than {opts.threads[0]}")
    if runs["this"]:
        print(f"linear solver: {runs['this'][-1]['solver']}; MKL threads: {', '.join(map(str, opts.threads))}")
    _record(opts, {"threads": opts.threads, "runs": runs, "ratios": ratios})


if __name__ == "__main__":
    main()
