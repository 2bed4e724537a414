"""The controller's time per sample, the whole path, per controller rung, in closed loop on the FMU.

    python benchmarks/control.py [--rungs cap:1 membrane:8 shell:4 shell:6] [--samples-ms 20] [--jit] [--no-record]

The task of `contractile control demo` (control/demo.py): the shell FMU (12 elements)
as the plant, stepped by fmpy; the controller (contractile.control.Controller) reads its peak
only. The controller's horizon is 0.2 s (N = 0.2 s / h samples). Per rung and sample time, over
every sample of the run, the first included, it prints the median and the maximum of

- the feedback latency: measurement in, fields out (Controller.step: the estimator's update and
  one prepared QP);
- the sample time: everything the controller does per sample (step and prepare: the estimator's
  prediction and gain, the margin's eigenproblem, the linearisation and condensing; the first
  sample's preparation is the constructor's, timed by the controller itself);

each timed outside the controller around the calls, as wall time (perf_counter: what real time
sees) and as the process's CPU time (process_time: the work, which a busy machine's preemption
does not inflate), and the RMS tracking error over
the run and after the first second as fractions of the reference span. Goals: feedback median
<= 1 ms and max <= 5 ms on the membrane controller; the sample time within the 20 ms sample on
shell 6. Beside them, one QP timed through DAQP's own interface (the controller's) and through
casadi.conic. --jit compiles the residuals and Jacobians with CasADi's jit (the system C compiler).
sheet:8 is the shape controller (control/shape_demo.py's task on circle-zones-a, every zone's fields,
the sheet FMU at 12 rings as the plant, or --sheet-fmu, or --sheet-python), its RMS error per output after
each step's first 0.3 s.
The figures go to docs/data/control.json (benchmarks/record.py) unless --no-record.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from dataclasses import replace

import numpy as np

from record import write_record
from contractile.control import Controller, shape_demo
from contractile.control.demo import build_plant_fmu, default_tuning, demo_scene, reference
from contractile.control.loop import run
from contractile.control.nmpc import DaqpQP
from contractile.control.plant import FMUPlant
from contractile.control.shape_loop import run as run_shape
from contractile.control.sheet_plant import SheetFMUPlant, SheetPlant

HORIZON_S = 0.2


class TimedController:
    """The controller with its step and prepare timed from outside, every call: wall time (perf_counter)
    and the process's CPU time (process_time), which a busy machine's preemption does not inflate."""

    def __init__(self, controller: Controller):
        self.inner, self.wall, self.cpu = controller, {"step": [], "prepare": []}, {"step": [], "prepare": []}

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def _timed(self, name, call, *args):
        wall, cpu = time.perf_counter(), time.process_time()
        out = call(*args)
        self.cpu[name].append(time.process_time() - cpu)
        self.wall[name].append(time.perf_counter() - wall)
        return out

    def step(self, *args):
        return self._timed("step", self.inner.step, *args)

    def prepare(self):
        return self._timed("prepare", self.inner.prepare)


def per_sample(times: dict, first_prepare_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(feedback, sample) [ms] per sample: the step, and the step with the preparation before it (the
    constructor's for the first sample)."""
    feedback = 1e3 * np.array(times["step"])
    return feedback, feedback + 1e3 * np.r_[first_prepare_s, times["prepare"][:-1]]


def stats(name: str, values: np.ndarray) -> dict:
    return {f"{name}_median_ms": float(np.median(values)), f"{name}_max_ms": float(values.max()),
            f"{name}_max_sample": int(np.argmax(values))}


def measure(scene, fmu, rung: str, nodes: int, h: float, jit: bool) -> dict:
    tuning = replace(default_tuning(rung), horizon=max(1, round(HORIZON_S / h)), jit=jit)
    started = time.perf_counter()
    inner = Controller(scene, rung, nodes, h, tuning)
    controller = TimedController(inner)
    build_s = time.perf_counter() - started
    plant = FMUPlant(fmu, scene.load.pressure_Pa, h)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = run(controller, plant, reference(1e3 * plant.read().peak_m), 4.5)
    finally:
        plant.close()
    # the first sample's preparation runs inside the constructor, which times it (Controller.prepare_s)
    feedback, sample = per_sample(controller.wall, inner.prepare_s[0])
    feedback_cpu, sample_cpu = per_sample(controller.cpu, inner.prepare_cpu_s[0])
    s = result.summary()
    return {"rung": rung, "nodes": nodes, "sample_ms": 1e3 * h, "horizon": tuning.horizon, "jit": jit,
            "samples": len(feedback), **stats("feedback", feedback), **stats("sample", sample),
            **stats("feedback_cpu", feedback_cpu), **stats("sample_cpu", sample_cpu),
            "build_s": build_s, "rms_error_of_span": s["rms_error_of_span"],
            "rms_error_after_1s_of_span": s["rms_error_after_1s_of_span"], "fallbacks": s["fallbacks"],
            "warnings": len(caught)}


def measure_shape(nodes: int, h: float, sheet_fmu=None) -> dict:
    """The shape task (control/shape_demo.py) on circle-zones-a: the shape controller with every zone's
    fields, the sheet FMU at `sheet_fmu` as the plant (None: the sheet rung stepped in Python)."""
    scene = shape_demo.demo_scene()
    tuning = replace(shape_demo.default_tuning(), horizon=max(1, round(HORIZON_S / h)))
    started = time.perf_counter()
    inner = Controller(scene, "sheet", nodes, h, tuning)
    controller = TimedController(inner)
    build_s = time.perf_counter() - started
    plant = SheetFMUPlant(sheet_fmu, scene, h) if sheet_fmu else SheetPlant(scene, shape_demo.PLANT_RESOLUTION, h)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = run_shape(controller, plant, shape_demo.reference(plant.read().shape), shape_demo.DURATION_S)
    finally:
        plant.close()
    feedback, sample = per_sample(controller.wall, inner.prepare_s[0])
    feedback_cpu, sample_cpu = per_sample(controller.cpu, inner.prepare_cpu_s[0])
    s = result.summary()
    return {"rung": "sheet", "nodes": nodes, "sample_ms": 1e3 * h, "horizon": tuning.horizon, "jit": False,
            "scene": scene.name, "plant": f"sheet FMU {os.path.basename(sheet_fmu)}" if sheet_fmu else
            f"sheet rung, {shape_demo.PLANT_RESOLUTION} rings, Python",
            "samples": len(feedback), **stats("feedback", feedback), **stats("sample", sample),
            **stats("feedback_cpu", feedback_cpu), **stats("sample_cpu", sample_cpu), "build_s": build_s,
            **{k: s[k] for k in ("rms_height_of_span", "rms_position_of_span", "rms_slope_of_span",
                                 "worst_rms_of_span", "min_margin")},
            "fallbacks": s["fallbacks"], "warnings": len(caught)}


def qp_interfaces(scene, repeats: int = 200) -> dict:
    """One prepared QP of the membrane controller (the demo's first sample), solved by DAQP through its
    own interface (nmpc.DaqpQP, the controller's) and through casadi.conic's 'daqp' plugin: the median
    per call [ms] of each, and the largest difference of their solutions."""
    import casadi as ca

    controller = Controller(scene, "membrane", 8, 0.02)
    nmpc, q = controller.nmpc, controller.nmpc.prepared.qp
    wu = nmpc.prepared.guess.w[nmpc._inputs]
    args = dict(h=q["h"], g=q["g"], a=q["a"], lbx=nmpc._lbu - wu, ubx=nmpc._ubu - wu, lba=nmpc._lb_in - q["c"],
                uba=np.full(len(q["c"]), np.inf))
    conic = ca.conic("qp", "daqp", {"h": ca.Sparsity.dense(*q["h"].shape), "a": ca.Sparsity.dense(*q["a"].shape)},
                     {"error_on_fail": False})
    out, spent = {}, {}
    for name, solver in (("daqp_direct", DaqpQP()), ("casadi_conic_daqp", conic)):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            out[name] = np.array(solver(**args)["x"]).ravel()
            times.append(time.perf_counter() - start)
        spent[f"{name}_median_ms"] = 1e3 * float(np.median(times))
    spent["solution_difference"] = float(np.abs(out["daqp_direct"] - out["casadi_conic_daqp"]).max())
    return spent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-ms", type=float, nargs="+", default=[20.0])
    parser.add_argument("--rungs", nargs="+", default=["cap:1", "membrane:8", "shell:4", "shell:6", "sheet:8"],
                        help="rung:nodes; sheet:N is the shape controller on circle-zones-a (its map at N rings)")
    parser.add_argument("--sheet-fmu", default=None, help="the sheet FMU as the shape controller's plant (default: "
                        "built at 12 rings)")
    parser.add_argument("--sheet-python", action="store_true", help="the sheet rung stepped in Python as its plant")
    parser.add_argument("--jit", action="store_true")
    parser.add_argument("--no-record", action="store_true", help="print only, write no docs/data file")
    args = parser.parse_args(argv)
    scene = demo_scene()
    rows = []
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(scene, tmp)
        for spec in args.rungs:
            rung, nodes = spec.split(":")
            for h_ms in args.samples_ms:
                if rung == "sheet":
                    if args.sheet_fmu is None and not args.sheet_python:
                        args.sheet_fmu = str(shape_demo.build_plant_fmu(shape_demo.demo_scene(), tmp))
                    row = measure_shape(int(nodes), h_ms / 1e3, args.sheet_fmu)
                    rows.append(row)
                    print(f"{rung:8s} {nodes:>3s}  h = {h_ms:4.0f} ms  N = {row['horizon']:2d}  feedback median "
                          f"{row['feedback_median_ms']:6.2f} ms  max {row['feedback_max_ms']:6.2f} ms  sample median "
                          f"{row['sample_median_ms']:6.2f} ms  max {row['sample_max_ms']:6.2f} ms | CPU: feedback "
                          f"{row['feedback_cpu_median_ms']:6.2f} / {row['feedback_cpu_max_ms']:6.2f} ms, sample "
                          f"{row['sample_cpu_median_ms']:6.2f} / {row['sample_cpu_max_ms']:6.2f} ms | shape on "
                          f"{row['scene']}: RMS after each step's first 0.3 s {100 * row['rms_height_of_span']:.2f} / "
                          f"{100 * row['rms_position_of_span']:.2f} / {100 * row['rms_slope_of_span']:.2f} % of span "
                          f"(height / position / slope)  fallbacks {row['fallbacks']}", flush=True)
                    continue
                row = measure(scene, fmu, rung, int(nodes), h_ms / 1e3, args.jit)
                rows.append(row)
                print(f"{rung:8s} {nodes:>3s}  h = {h_ms:4.0f} ms  N = {row['horizon']:2d}  feedback median "
                      f"{row['feedback_median_ms']:6.2f} ms  max {row['feedback_max_ms']:6.2f} ms (sample "
                      f"{row['feedback_max_sample']})  sample median {row['sample_median_ms']:6.2f} ms  max "
                      f"{row['sample_max_ms']:6.2f} ms | CPU: feedback {row['feedback_cpu_median_ms']:6.2f} / "
                      f"{row['feedback_cpu_max_ms']:6.2f} ms, sample {row['sample_cpu_median_ms']:6.2f} / "
                      f"{row['sample_cpu_max_ms']:6.2f} ms | RMS error {100 * row['rms_error_of_span']:.2f} % of span "
                      f"({100 * row['rms_error_after_1s_of_span']:.2f} % after 1 s)  fallbacks {row['fallbacks']}  "
                      f"warnings {row['warnings']}", flush=True)
    interfaces = qp_interfaces(scene)
    print(f"one QP of the membrane controller: DAQP directly {interfaces['daqp_direct_median_ms']:.3f} ms, through "
          f"casadi.conic {interfaces['casadi_conic_daqp_median_ms']:.3f} ms (medians; solutions differ by "
          f"{interfaces['solution_difference']:.1e})")
    print(f"load average (1 min) before {load_before:.2f}, after {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if not args.no_record:
        name = "control_jit" if args.jit else "control"
        data = {f"{r['rung']}{r['nodes']}_{r['sample_ms']:g}ms": r for r in rows}
        data["qp_interfaces"] = interfaces
        data["load_average_before"], data["load_average_after"] = load_before, os.getloadavg()[0]
        print(f"wrote {write_record(name, data)}")
    return rows


if __name__ == "__main__":
    main()
