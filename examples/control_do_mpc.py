"""do-mpc's MPC on the FMU plant, with contractile's model in do-mpc's convention.

    pip install "contractile[control]"          # do-mpc
    python examples/control_do_mpc.py [--duration 2.5] [--out result.json]

The plant is the membrane FMU (8 elements) of the demo scene, stepped by fmpy; do-mpc's MPC uses
do_mpc_model(scene, "membrane", 8): the same DAE, named as in the FMU, so that its states are read
from the FMU by name (q[1] … q[n]: state feedback, no estimator). do-mpc discretises it by
orthogonal collocation and solves each sample's NLP with IPOPT to convergence. The task: the demo's
reference (contractile.control.demo), previewed over the horizon as a time-varying parameter. There
is no pull-in margin constraint (the margin is an eigenvalue, not a symbolic expression).
"""

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from contractile.control import demo
from contractile.control.do_mpc_model import default_parameters, do_mpc_model, initial_state

H, HORIZON, NODES = demo.SAMPLE_S, 10, 8


def main(argv=None):
    with warnings.catch_warnings():  # do-mpc warns at import about its optional features (ONNX, opcua, torch)
        warnings.simplefilter("ignore")
        import do_mpc
    from contractile.control.plant import FMUPlant
    from contractile.fmu.build import build

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.5)
    parser.add_argument("--out", help="write the figures of the run as JSON here")
    args = parser.parse_args(argv)
    scene = demo.demo_scene()
    pressure = scene.load.pressure_Pa

    with tempfile.TemporaryDirectory() as tmp:
        path = build(scene, Path(tmp) / "membrane.fmu", 2, NODES, "membrane")
        with FMUPlant(path, pressure, H) as plant:  # fmpy's slave at the relaxed passive state, one doStep a sample
            vr = {v.name: v.valueReference for v in plant.description.modelVariables}
            reference = demo.reference(1e3 * plant.read().peak_m)

            model = do_mpc_model(scene, "membrane", NODES, setup=False)
            model.set_variable("_tvp", "peak_reference")  # [m]
            model.setup()
            mpc = do_mpc.controller.MPC(model)
            mpc.settings.n_horizon, mpc.settings.t_step = HORIZON, H
            mpc.settings.state_discretization, mpc.settings.collocation_deg = "collocation", 2
            mpc.settings.store_full_solution = False
            mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
            error_mm = 1e3 * (model.aux["peak_deflection"] - model.tvp["peak_reference"])
            # the RTI's cost (nmpc.Tuning): tracking per 0.01 mm, the squared fields a = (E / 10 MV/m)² priced
            # linearly (which of the two fields moves), their moves squared (do-mpc's rterm is on E: about the same)
            effort = 0.1 * ((model.u["matrix_field"] / 10e6) ** 2 + (model.u["fiber_field"] / 10e6) ** 2)
            mpc.set_objective(lterm=(error_mm / 0.01) ** 2 + effort, mterm=0 * model.x["q[1]"])  # mterm: x only
            mpc.set_rterm(matrix_field=0.1 / 10e6**2, fiber_field=0.1 / 10e6**2)
            mpc.bounds["lower", "_u", "pressure"] = mpc.bounds["upper", "_u", "pressure"] = pressure
            mpc.bounds["lower", "_u", "matrix_field"] = mpc.bounds["lower", "_u", "fiber_field"] = 0.0
            mpc.bounds["upper", "_u", "matrix_field"], mpc.bounds["upper", "_u", "fiber_field"] = 10e6, 15e6
            mpc.scaling["_u", "matrix_field"] = mpc.scaling["_u", "fiber_field"] = 1e6
            parameters = default_parameters(scene, "membrane", NODES)
            mpc.set_uncertainty_values(**{name: [value] for name, value in parameters.items()})
            template = mpc.get_tvp_template()

            def tvp(t_now):
                # do-mpc's stage k costs the state at the start of sample k under its new input: the peak there
                # is nearly the one at the sample's end, where the reference r(t + (k + 1) h) is scored
                for k in range(HORIZON + 1):
                    template["_tvp", k, "peak_reference"] = 1e-3 * reference(t_now + (k + 1) * H)
                return template
            mpc.set_tvp_fun(tvp)
            mpc.setup()

            states = [vr[f"q[{i + 1}]"] for i in range(model.n_x)]  # the FMU's states, by do-mpc's names
            _, z0 = initial_state(scene, "membrane", NODES)
            mpc.x0, mpc.z0 = np.array(plant.fmu.getReal(states)), z0
            mpc.set_initial_guess()
            peaks, refs, fields, solve_s = [], [], [], []
            for k in range(int(round(args.duration / H))):
                t = k * H
                peaks.append(1e3 * plant.read().peak_m)
                refs.append(reference(t))
                x = np.array(plant.fmu.getReal(states)).reshape(-1, 1)
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    u = np.array(mpc.make_step(x)).ravel()
                solve_s.append(time.perf_counter() - start)
                fields.append(u[1:] / 1e6)
                plant.advance(fields[-1])  # MV/m, the pressure the plant's own
    error = np.array(peaks) - np.array(refs)
    t = np.arange(len(error)) * H
    figures = {"rms_error_mm": float(np.sqrt(np.mean(error**2))),
               "rms_error_after_1s_mm": float(np.sqrt(np.mean(error[t >= 1.0] ** 2))),
               "reference_span_mm": float(np.ptp(refs)), "solve_median_ms": 1e3 * float(np.median(solve_s)),
               "solve_max_ms": 1e3 * float(np.max(solve_s)), "samples": len(error), "duration_s": args.duration,
               "matrix_field_max_MV": float(np.max(fields, axis=0)[0]), "fiber_field_max_MV": float(np.max(fields, axis=0)[1])}
    print(f"do-mpc (collocation, IPOPT) on the membrane FMU: RMS error {1e3 * figures['rms_error_mm']:.1f} um over "
          f"the run, {1e3 * figures['rms_error_after_1s_mm']:.1f} um after 1 s; solve median "
          f"{figures['solve_median_ms']:.1f} ms, max {figures['solve_max_ms']:.1f} ms")
    if args.out:
        Path(args.out).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
