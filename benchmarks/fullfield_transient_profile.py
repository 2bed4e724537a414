"""Where the full field's time protocol spends its CPU time: one run, its parts timed.

    python benchmarks/fullfield_transient_profile.py [--scene S] [--level L] [--steps-halved K]
        [--variant V] [--record NAME]

Runs the default time protocol of S (default circle-matrix10) at mesh level L (default fine), one MKL
thread, with the parts that cost wrapped in CPU timers (time.process_time, this process): the phases
(the relaxed start's steady solve, the instantaneous step, the SDIRK2 steps, the final relaxed solve),
and inside the steps the residual evaluations with and without the tangent (SolidSheet.evaluate), the
factorizations by kind (linsolve.Factorization.factor: the symmetric part's LDLᵀ, the LU), the Krylov
solves (TangentSolver._krylov, their iterations, each a preconditioner solve and a product with K) and
the volume constraint's second-order correction (MeanDilatation.second_order_correction); and, per time
step, its length, Newton iterations and CPU seconds. V is a variant of benchmarks/fullfield_transient.py
(variant_options). `--record NAME` writes docs/data/NAME.json with the load before and after.
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import os
import resource
import sys
import time

from fullfield import peak_resident_MiB, threads_env  # benchmarks/fullfield.py
from fullfield_transient import MEASURES, RESULTS, variant_options

for key, value in threads_env(1).items():
    os.environ.setdefault(key, value)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="circle-matrix10")
    parser.add_argument("--level", default="fine")
    parser.add_argument("--steps-halved", type=int, default=0)
    parser.add_argument("--variant", default="default")
    parser.add_argument("--record", metavar="NAME")
    parser.add_argument("--run-json", metavar="FILE", help="also write the run as benchmarks/fullfield_transient.py's "
                                                          "child run does (its --earlier takes it), CPU s of the whole process")
    opts = parser.parse_args(argv)

    from contractile.fullfield import isochoric, linsolve, model, transient
    from contractile.scene import load_scene

    parts = collections.defaultdict(lambda: {"cpu_s": 0.0, "calls": 0})
    phase = ["start"]
    stack: list[float] = []  # the timed calls under way: the CPU time of the timed calls inside each

    def timed(owner, name, label):
        """Wrap owner.name so that its own CPU time (less that of the timed calls inside it: a volume
        correction's Cholesky counts as a factorization) adds to parts[phase/label(args)]."""
        original = getattr(owner, name)

        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            key = f"{phase[0]}/{label(*args, **kwargs)}"
            stack.append(0.0)
            start = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                spent = time.process_time() - start
                inner = stack.pop()
                parts[key]["cpu_s"] += spent - inner
                parts[key]["calls"] += 1
                if stack:
                    stack[-1] += spent

        setattr(owner, name, wrapper)

    def evaluate_label(self, u, q, h, p, s, need_tangent=True, *args, **kwargs):
        return "tangent_assembly" if need_tangent else "residual_alone"

    timed(model.SolidSheet, "evaluate", evaluate_label)
    timed(linsolve.Factorization, "factor", lambda self, K: f"factorization_{self.kind}")
    timed(linsolve.TangentSolver, "_krylov", lambda self, K, b, rtol: "krylov_solve")
    timed(isochoric.MeanDilatation, "second_order_correction", lambda self, u, du: "volume_correction")
    krylov_iterations = []
    original_init = linsolve.TangentSolver.__init__

    def init(self, *args, **kwargs):
        original_init(self, *args, **kwargs)
        krylov_iterations.append(self.krylov_iterations)

    linsolve.TangentSolver.__init__ = init

    def in_phase(name, function):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            phase[0] = name
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                phase_cpu[name] = phase_cpu.get(name, 0.0) + time.process_time() - start
                phase[0] = "steps"
        return wrapper

    phase_cpu: dict[str, float] = {}
    transient.solve_steady = in_phase("start", transient.solve_steady)
    transient.instantaneous = in_phase("instant", transient.instantaneous)
    steps = []
    last = {"cpu": None, "t": None, "parts": None, "newton": 0}

    def snapshot():
        return {k.split("/", 1)[1]: dict(v) for k, v in parts.items() if k.startswith("steps/")}

    def progress(t):
        now, current = time.process_time(), snapshot()
        before = last["parts"] or last["start_parts"]
        steps.append({"t_s": t, "dt_s": t - last["t"], "cpu_s": now - last["cpu"],
                      "calls": {k: v["calls"] - before.get(k, {}).get("calls", 0) for k, v in current.items()}})
        last.update(cpu=now, t=t, parts=current)

    scene = load_scene(opts.scene, ["protocol.steady=false"])
    load_before = os.getloadavg()[0]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    original_instant = transient.instantaneous

    def instant_then_mark(*args, **kwargs):
        result = original_instant(*args, **kwargs)
        last.update(cpu=time.process_time(), t=scene.protocol.activation_on_s, start_parts=snapshot())
        return result

    transient.instantaneous = instant_then_mark
    out = transient.solve_transient(scene, opts.level, progress=progress, refinement=opts.steps_halved,
                                    **variant_options(opts.variant))
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    steps_cpu = sum(s["cpu_s"] for s in steps)
    phase_cpu["steps"] = steps_cpu
    phase_cpu["relaxed_end"] = cpu - sum(phase_cpu.values())
    begin = last["start_parts"]
    in_steps = {k: {"cpu_s": v["cpu_s"] - begin.get(k, {}).get("cpu_s", 0.0), "calls": v["calls"] - begin.get(k, {}).get("calls", 0)}
                for k, v in last["parts"].items()}
    in_steps["rest"] = {  # Newton's own, the predictor, the peak's post-processing
        "cpu_s": steps_cpu - sum(v["cpu_s"] for v in in_steps.values()), "calls": None}
    krylov = [n for solver in krylov_iterations for n in solver]
    by_phase: dict[str, dict] = {}
    for key, value in parts.items():
        where, label = key.split("/", 1)
        by_phase.setdefault(where, {})[label] = value
    data = {"scene": opts.scene, "level": opts.level, "steps_halved": opts.steps_halved, "variant": opts.variant,
            "cpu_s": cpu, "wall_s": wall, "peak_MiB": peak_resident_MiB(),
            "load_average_1min_at_start": load_before, "load_average_1min_at_end": os.getloadavg()[0],
            "time_steps": out.time_steps, "rejected_steps": out.rejected_steps, "newton_iterations": out.newton_iterations,
            "factorizations": out.factorizations, "phases_cpu_s": phase_cpu,
            "in_steps": in_steps, "all_parts": by_phase,
            "krylov": {"solves": len(krylov), "converged": sum(n > 0 for n in krylov),
                       "iterations": sum(abs(n) for n in krylov),
                       "iterations_per_solve": sum(abs(n) for n in krylov) / max(len(krylov), 1)},
            "metrics": {k: v for k, v in out.metrics.items()}, "per_step": steps}
    print(json.dumps({k: v for k, v in data.items() if k != "per_step"}, indent=1))
    if opts.run_json:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        run = {"wall_s": wall, "peak_MiB": data["peak_MiB"], "time_steps": out.time_steps,
               "newton_iterations": out.newton_iterations, **{key: out.metrics[key] for key in RESULTS + MEASURES},
               "rejected_steps": out.rejected_steps, "factorizations": out.factorizations, "t_s": out.t_s,
               "peak_m": out.peak_m, "cpu_s": usage.ru_utime + usage.ru_stime, "load_average_1min_at_start": load_before}
        with open(opts.run_json, "w") as f:
            f.write(json.dumps(run))
    if opts.record:
        from record import write_record

        write_record(opts.record, data)


if __name__ == "__main__":
    sys.exit(main())
