"""Cost of the reduced model, per rung and node count, against the full field, one run.

    python benchmarks/reduced.py [--scene circle-spiral45-fiber12] [--nodes 20 40 80] [--shell-nodes 10 20 40]

Prints, per rung, the median wall time (and records the median CPU time) of one steady solve and of the
default transient protocol on two paths:
- compiled (reduced.native): the rung's generated C with the FMU's
  integrator, the load path from the closed-form guess every time; the
  library is compiled (and cached) per scene structure before the timing;
- CasADi (reduced.steady, reduced.dae.step_response: build of the DAE,
  instant solve and IDAS, as `contractile run` does);
then the peak against the committed full-field reference and the speed-up of
the compiled steady solve against the full-field axisymmetric solid
(axi-fine) on the same scene, measured here. Goals: membrane
steady < 5 ms at the N converged to 0.1 % (N = 40, docs/reduced.md),
transient < 50 ms; shell steady < 20 ms at the N that meets 1 % (N = 10),
transient < 200 ms. Writes docs/data/reduced.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from contractile.scene import load_scene
from contractile.reference import reference_dir
from contractile.reduced.dae import step_response
from contractile.reduced.native import NativeModel
from contractile.reduced.steady import solve_steady

REFERENCE_DIR = reference_dir()


def medians(call, repeats: int) -> tuple[float, float, object]:
    """Median wall and median CPU time of `repeats` calls [s], and the last call's result. On a shared
    machine the CPU time is the steadier of the two: it leaves out the time the process waited."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        out = call()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus), out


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
    from contractile.fullfield.steady import solve_steady as fullfield_steady

    ff_steady, ff_cpu, ff_state = medians(lambda: fullfield_steady(scene, "axi-fine"), 1)
    print(f"scene {opts.scene}; full field axi-fine steady: {ff_steady:.2f} s, peak {ff_state.peak_deflection_m * 1e3:.4f} mm")
    print(f"{'':<15}{'compiled':>22}{'CasADi':>24}")
    print(f"{'rung':<10}{'N':>5}{'steady ms':>11}{'transient ms':>14}{'steady ms':>11}{'transient ms':>14}"
          f"{'peak mm':>10}{'vs ref':>9}{'speed-up':>10}")
    rows = [("cap", 1)] + [("membrane", n) for n in opts.nodes] + [("shell", n) for n in opts.shell_nodes]
    measured = {}
    for rung, n in rows:
        native = NativeModel(transient, n, rung)  # compiled (or loaded from the cache) outside the timing
        solve_steady(scene, n, rung=rung)  # likewise the CasADi kernels
        native_steady, native_steady_cpu, out = medians(lambda: native.steady(scene), opts.repeats)
        native_transient, native_transient_cpu, _ = medians(lambda: native.step_response(transient), opts.repeats)
        steady_s, steady_cpu, state = medians(lambda: solve_steady(scene, n, rung=rung), opts.repeats)
        transient_s, transient_cpu, _ = medians(lambda: step_response(transient, n, rung=rung), max(1, opts.repeats // 2))
        peak = out["peak_deflection_m"]
        assert abs(peak / state.profile()["z"][0] - 1) < 1e-6, "the compiled and CasADi steady states differ"
        print(f"{rung:<10}{n if rung != 'cap' else '':>5}{1e3 * native_steady:>11.2f}{1e3 * native_transient:>14.1f}"
              f"{1e3 * steady_s:>11.1f}{1e3 * transient_s:>14.1f}{peak * 1e3:>10.4f}{100 * (peak / reference - 1):>+8.2f}%"
              f"{ff_steady / native_steady:>10.0f}x", flush=True)
        measured[f"{rung}{n}"] = {"rung": rung, "nodes": n, "compiled_steady_s": native_steady,
                                  "compiled_transient_s": native_transient, "casadi_steady_s": steady_s,
                                  "casadi_transient_s": transient_s, "peak_m": peak, "peak_error": peak / reference - 1,
                                  "speedup_compiled_steady": ff_steady / native_steady,
                                  "cpu_s": {"compiled_steady": native_steady_cpu, "compiled_transient": native_transient_cpu,
                                            "casadi_steady": steady_cpu, "casadi_transient": transient_cpu}}
    from record import write_record

    print("wrote", write_record("reduced", {"scene": opts.scene, "repeats": opts.repeats,
                                            "casadi_transient_repeats": max(1, opts.repeats // 2),
                                            "fullfield_axi_fine_steady_s": ff_steady, "fullfield_axi_fine_steady_cpu_s": ff_cpu,
                                            "rows": measured}))
    print("goals: membrane (N = 40) steady < 5 ms, transient < 50 ms; shell (N = 10) steady < 20 ms, transient < 200 ms")


if __name__ == "__main__":
    main()
