"""The coupling error of the circuit's co-simulation against the monolithic solve (docs/system.md).

    python benchmarks/system.py        writes docs/data/system.json

For two protocols (a source-pressure step; a valve that opens and closes),
dead volumes from 1 L (weak coupling) to 10 mL (stiff), communication steps of
0.5, 1, 2, 5 and 10 ms, and three exchanges (ecos: Jacobi; our fmpy master:
Gauss–Seidel, and the iterated step with get/set FMU state), the largest
pressure error [Pa] and relative peak error against the monolithic DAE by
IDAS (reltol 1e-10) at the communication points; a run that diverges is
recorded with the time an FMU refused the exchanged value. Beside each dead
volume, the stability estimate (contractile.system.stability) from the
membrane FMU's compliance. Then the two-finger gripper at 1 ms, weak coupling.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write_record  # noqa: E402

from contractile.system import engine, monolithic  # noqa: E402
from contractile.system.spec import load_spec, parse_spec  # noqa: E402
from contractile.system.ssp import build_ssp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEAD_VOLUMES_ML = (1000.0, 300.0, 100.0, 30.0, 10.0)
STEPS_S = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)
EXCHANGES = ("ecos", "gauss-seidel", "iterated")
MEMBRANE = {"name": "membrane", "scene": "circle-radial-fiber12", "rung": "membrane", "nodes": 10}
PROTOCOLS = {
    "step": {"source_pressure_Pa": [[0.0, 100.0], [0.1, 200.0]], "valve_opening": [[0.0, 1.0]], "stop_s": 3.0},
    "valve": {"source_pressure_Pa": [[0.0, 200.0]], "valve_opening": [[0.0, 0.0], [0.1, 1.0], [1.0, 0.0]],
              "stop_s": 3.0},
}


def spec_for(protocol: str, dead_volume_mL: float):
    return parse_spec({"name": f"{protocol}-{dead_volume_mL:g}mL", "membrane": [MEMBRANE],
                       "supply": {"dead_volume_mL": dead_volume_mL, "initial_pressure_Pa": 100.0,
                                  "restriction": {"diameter_mm": 1.5, "length_mm": 500.0}},
                       "protocol": PROTOCOLS[protocol]})


def errors(run: dict, ref: dict, step: float, names: list[str]) -> dict:
    every = int(round(step / 0.5e-3))
    n = len(run["t_s"])
    rows = slice(0, (n - 1) * every + 1, every)
    out = {"pressure_Pa": float(np.abs(run["supply.pressure"] - ref["pressure_Pa"][rows]).max())}
    out["peak_relative"] = max(float(np.abs(run[f"{m}.peak_deflection"] - ref[f"{m}.peak_m"][rows]).max()
                                     / np.abs(ref[f"{m}.peak_m"]).max()) for m in names)
    return out


def one(ssp, ref, step, exchange, names) -> dict:
    start = time.perf_counter()
    try:
        run = engine.run_ecos(ssp, step, 3.0) if exchange == "ecos" else engine.run_fmpy(ssp, step, 3.0, exchange)
        from contractile.system.run import check_domain

        check_domain(run, ssp)
    except engine.CouplingFailed as err:
        return {"diverged": True, "reason": str(err)[:300], "wall_s": time.perf_counter() - start}
    out = {"diverged": False, **errors(run, ref, step, names), "wall_s": time.perf_counter() - start}
    if "iterations" in run:
        out["iterations_median"] = float(np.median(run["iterations"]))
        out["iterations_max"] = int(np.max(run["iterations"]))
    return out


def main() -> int:
    data = {"membrane": MEMBRANE, "restriction": {"diameter_mm": 1.5, "length_mm": 500.0}, "protocols": PROTOCOLS,
            "reference": "monolithic DAE, IDAS reltol 1e-10 abstol 1e-12, on a 0.5 ms grid", "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for protocol in PROTOCOLS:
            for v0 in DEAD_VOLUMES_ML:
                spec = spec_for(protocol, v0)
                ssp = build_ssp(spec, Path(tmp, f"{spec.name}.ssp"))
                ref = monolithic.solve(spec, dt=0.5e-3)
                estimated = engine.estimate(ssp)
                case = {"dead_volume_mL": v0, "coupling_ratio": estimated["coupling_ratio"],
                        "compliance_m3_per_Pa": estimated["compliance_m3_per_Pa"],
                        "smallest_stable_step_s": {k: (None if math.isinf(v) else v)
                                                   for k, v in estimated["smallest_stable_step_s"].items()},
                        "runs": {}}
                for exchange in EXCHANGES:
                    for step in STEPS_S:
                        key = f"{exchange}_{step * 1e3:g}ms"
                        case["runs"][key] = one(ssp, ref, step, exchange, [m.name for m in spec.membranes])
                        print(protocol, v0, key, case["runs"][key], flush=True)
                data["cases"][f"{protocol}_{v0:g}mL"] = case
        gripper = load_spec(ROOT / "examples" / "system" / "gripper.toml")
        ssp = build_ssp(gripper, Path(tmp, "gripper.ssp"))
        ref = monolithic.solve(gripper, dt=0.5e-3)
        data["gripper"] = {"spec": "examples/system/gripper.toml",
                           "ecos_1ms": one(ssp, ref, 1e-3, "ecos", [m.name for m in gripper.membranes]),
                           "iterated_1ms": one(ssp, ref, 1e-3, "iterated", [m.name for m in gripper.membranes])}
        print("gripper", data["gripper"], flush=True)
    print(write_record("system", data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
