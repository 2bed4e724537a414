"""do-mpc's MPC against our real-time iteration on one plant and task: tracking and time per sample.

    pip install "contractile[control]"
    python benchmarks/control_do_mpc.py [--duration 2.5] [--no-record]

The plant: the membrane FMU (8 elements) of the demo scene; the task: the demo's reference for
--duration. do-mpc (examples/control_do_mpc.py): collocation, IPOPT to convergence, state feedback
from the FMU's q. Ours (contractile.control.Controller, membrane 8): one RTI step per sample, the
EKF on the measured peak alone. Figures to docs/data/control_do_mpc.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import runpy
import tempfile
import warnings
from pathlib import Path


from record import ROOT, write_record
from contractile.control import demo


def ours(scene, duration_s: float) -> dict:
    from contractile.fmu.build import build

    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fmu = build(scene, Path(tmp) / "membrane.fmu", 2, 8, "membrane")
        result = demo.track(scene, fmu, "membrane", 8, duration_s=duration_s)
    s = result.summary()
    return {"rms_error_mm": s["rms_error_mm"], "rms_error_after_1s_mm": s["rms_error_after_1s_mm"],
            "reference_span_mm": s["reference_span_mm"], "feedback_median_ms": s["feedback_median_ms"],
            "feedback_max_ms": s["feedback_max_ms"], "sample_median_ms": s["sample_median_ms"],
            "sample_max_ms": s["sample_max_ms"], "samples": s["samples"],
            "matrix_field_max_MV": float(result.fields_MV[:, 0].max()),
            "fiber_field_max_MV": float(result.fields_MV[:, 1].max())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.5)
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    do_mpc_run = runpy.run_path(str(ROOT / "examples" / "control_do_mpc.py"))["main"]
    theirs = do_mpc_run(["--duration", str(args.duration)])
    mine = ours(demo.demo_scene(), args.duration)
    print(f"RTI (ours) on the membrane FMU: RMS error {1e3 * mine['rms_error_mm']:.1f} um over the run, "
          f"{1e3 * mine['rms_error_after_1s_mm']:.1f} um after 1 s; feedback median {mine['feedback_median_ms']:.2f} ms, "
          f"sample median {mine['sample_median_ms']:.2f} ms, max {mine['sample_max_ms']:.2f} ms")
    ratio = theirs["solve_median_ms"] / mine["sample_median_ms"]
    print(f"do-mpc's solve per sample / our whole sample (medians): {ratio:.0f}x")
    if not args.no_record:
        print(f"wrote {write_record('control_do_mpc', {'do_mpc': theirs, 'rti': mine, 'ratio_median': ratio})}")
    return theirs, mine


if __name__ == "__main__":
    main()
