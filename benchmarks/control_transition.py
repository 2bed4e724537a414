"""The open-loop fastest transition (contractile.control.transition) per model and move, played on the FMU.

    python benchmarks/control_transition.py [--models cap:1 membrane:8] [--moves 0.5 -0.5] [--no-record]

On the demo's scene (control/demo.py), from the plant's relaxed passive state: the
target is the shell FMU's passive peak plus the move [mm], the model's pull-in margin shifted to
the plant's at rest (as tests/test_control.py does). Per model and move: the fastest plan's arrival
(within 1 % of the move from then on, on a 10 ms grid over 0.6 s), the plain step to the holding
fields' arrival, the plan's first fields, the wall time of the whole design (bisection, IPOPT),
and the plan played open loop on the shell FMU (12 elements): its last peak minus the target.
The figures go to docs/data/control_transition.json (benchmarks/record.py) unless --no-record.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from record import write_record
from contractile.control.demo import build_plant_fmu, demo_scene
from contractile.control.model import sampled
from contractile.control.plant import FMUPlant
from contractile.control.transition import fastest, replay

H = 0.01  # [s] the grid of transition.fastest's default


def one_move(scene, fmu, rung: str, nodes: int, move_mm: float) -> dict:
    """The fastest move of the rung's sampled model by move_mm from rest, and the same plan on the FMU."""
    model = sampled(scene, rung, nodes, H)
    plant = FMUPlant(fmu, scene.load.pressure_Pa, H)
    try:
        rest = plant.read()
        target = 1e3 * rest.peak_m + move_mm
        x0, zeta0 = model.relaxed_passive()
        offset = rest.pullin_margin - model.margin(x0, zeta0, np.zeros(2), scene.load.pressure_Pa)[0]
        start = time.perf_counter()
        plan = fastest(model, target, margin_offset=offset)
        solve_s = time.perf_counter() - start
        played = replay(plan, plant)
    finally:
        plant.close()
    return {"rung": rung, "nodes": nodes, "move_mm": move_mm, "target_mm": target,
            "arrival_s": plan.arrival_s, "step_arrival_s": plan.step_arrival_s,
            "first_fields_MV": [float(f) for f in plan.fields_MV[0]], "solve_s": solve_s,
            "played_end_minus_target_mm": float(played["peak_mm"][-1] - target)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["cap:1", "membrane:8"], help="rung:elements")
    parser.add_argument("--moves", nargs="+", type=float, default=[0.5, -0.5], help="[mm] from the passive peak")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    scene, rows = demo_scene(), {}
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(scene, tmp)
        print("| model | move | arrival | plain step | first fields (matrix, fiber) | solve | played on the FMU: end - target |")
        print("|---|---|---|---|---|---|---|")
        for config in args.models:
            rung, _, n = config.partition(":")
            for move in args.moves:
                row = one_move(scene, fmu, rung, int(n or 1), move)
                rows[f"{rung}{n or 1}_{move:+g}mm"] = row
                print(f"| {rung} {n} | {move:+g} mm | {row['arrival_s']:.2f} s | {row['step_arrival_s']:.2f} s | "
                      f"{row['first_fields_MV'][0]:.2f}, {row['first_fields_MV'][1]:.2f} MV/m | {row['solve_s']:.1f} s | "
                      f"{row['played_end_minus_target_mm']:+.3f} mm |", flush=True)
    if not args.no_record:
        print(f"wrote {write_record('control_transition', {'grid_s': H, 'rows': rows})}")
    return rows


if __name__ == "__main__":
    main()
