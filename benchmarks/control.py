"""The NMPC's solve time per sample against the sample time, per controller rung, in closed loop on the FMU.

    python benchmarks/control.py [--samples-ms 10 20 50] [--rungs cap:1 membrane:8 shell:4 shell:6 shell:12] [--jit]

The task of `contractile control demo` (contractile/control/demo.py): the shell FMU (12 elements)
as the plant, stepped by fmpy; the controller's horizon 0.2 s (N = 0.2 s / h samples). Per rung
and sample time it prints the solve time per sample (the real-time iteration: linearise, condense,
QP), median and worst, the estimator's time per sample (one backward-Euler step of the model and
the margin's eigenvalue problem), and the RMS tracking error after the first second as a fraction
of the reference span. Goals at h = 20 ms: median <= 4 ms, worst <= 20 ms.
--jit compiles the residuals and Jacobians with CasADi's jit (the system C compiler) as well.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings

import numpy as np

from contractile.control import loop
from contractile.control.demo import build_plant_fmu, demo_scene, track
from contractile.control.nmpc import Tuning

HORIZON_S = 0.2


def timed_estimator():
    """Wrap the estimator's step to time it (the controller's other work per sample, with the margin's
    eigenvalue problem, which is inside the step's stability check)."""
    spent = []
    predict = loop.Estimator.predict

    def timed(self, *args):
        start = time.perf_counter()
        predict(self, *args)
        spent.append(time.perf_counter() - start)
    loop.Estimator.predict = timed
    return spent, lambda: setattr(loop.Estimator, "predict", predict)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-ms", type=float, nargs="+", default=[10.0, 20.0, 50.0])
    parser.add_argument("--rungs", nargs="+", default=["cap:1", "membrane:8", "shell:4", "shell:6", "shell:12"])
    parser.add_argument("--jit", action="store_true")
    args = parser.parse_args(argv)
    scene = demo_scene()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(scene, tmp)
        for spec in args.rungs:
            rung, nodes = spec.split(":")
            for h_ms in args.samples_ms:
                h = h_ms / 1e3
                tuning = Tuning(horizon=max(1, round(HORIZON_S / h)), jit=args.jit)
                spent, restore = timed_estimator()
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    result = track(scene, fmu, rung, int(nodes), tuning, sample_s=h)
                restore()
                s = result.summary()
                row = (f"{rung:8s} {nodes:>3s}  h = {h_ms:4.0f} ms  N = {tuning.horizon:2d}  solve median "
                       f"{s['solve_median_ms']:6.2f} ms  worst {s['solve_worst_ms']:6.2f} ms (after the first "
                       f"{s['solve_worst_after_first_ms']:6.2f} ms)  estimator median "
                       f"{1e3 * np.median(spent):5.2f} ms  RMS error {100 * s['rms_error_of_span']:.2f} % of span  "
                       f"fallbacks {s['fallbacks']}  warnings {len(caught)}")
                print(row, flush=True)
                rows.append(row)
    return rows


if __name__ == "__main__":
    main()
