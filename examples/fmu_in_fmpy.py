"""The reduced model as an FMU, driven from fmpy: a fiber-field step on an inflated membrane.

    python examples/fmu_in_fmpy.py [--out runs/fmu-example]

1. builds the FMU of the default scene (`contractile fmu build`, FMI 2.0);
2. simulates it in Co-Simulation with inputs from a table: pressure 100 Pa,
   fiber field stepped from 0 to 12 MV/m at t = 0.5 s (a repeated time is a
   step in fmpy's input table);
3. repeats that with a parameter changed (a 0.4 mm sheet instead of 0.5 mm)
   and in Model Exchange (fmpy's CVODE integrates the viscous states);
4. prints t63/t90 of the peak deflection (at the 1 ms output resolution) and,
   if matplotlib is installed,
   writes fmu_step_response.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import fmpy
import numpy as np

from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.fmu.build import build


def step_input() -> np.ndarray:
    """fmpy's input table: time, then one column per input (repeated time = a step)."""
    rows = [(0.0, 100.0, 0.0, 0.0), (0.5, 100.0, 0.0, 0.0), (0.5, 100.0, 0.0, 12e6), (3.5, 100.0, 0.0, 12e6)]
    return np.array(rows, dtype=[("time", float), ("pressure", float), ("matrix_field", float), ("fiber_field", float)])


def simulate(path: Path, interface: str = "CoSimulation", start_values: dict | None = None):
    return fmpy.simulate_fmu(str(path), fmi_type=interface, start_values={"fiber_field": 0.0, **(start_values or {})},
                             input=step_input(), stop_time=3.5, step_size=1e-3, output_interval=1e-3,
                             output=["peak_deflection", "volume", "min_principal_stress", "pullin_margin"])


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/fmu-example")
    out = Path(parser.parse_args(argv).out)
    out.mkdir(parents=True, exist_ok=True)
    path = build(load_scene(DEFAULT_SCENE), out / "contractile_membrane.fmu", 2, rung="membrane")  # quick to compile
    print(f"built {path}")
    runs = {"CS, H = 0.5 mm": simulate(path), "ME, H = 0.5 mm": simulate(path, "ModelExchange"),
            "CS, H = 0.4 mm": simulate(path, start_values={"thickness": 0.4e-3})}
    summary = {}
    for label, r in runs.items():
        t, w = r["time"], r["peak_deflection"]
        before, final = w[t < 0.5][-1], w[-1]  # at t = 0.5 itself CS records the old inputs, ME the new ones
        change = (w[t > 0.5] - before) / (final - before)
        times = t[t > 0.5] - 0.5
        t63, t90 = times[np.argmax(change >= 0.63)], times[np.argmax(change >= 0.9)]
        summary[label] = {"peak_before_mm": before * 1e3, "peak_final_mm": final * 1e3, "t63_s": t63, "t90_s": t90,
                          "fraction_after_1ms": change[0]}
        print(f"{label}: peak {before * 1e3:.4f} -> {final * 1e3:.4f} mm, t63 = {t63:.3f} s, t90 = {t90:.3f} s "
              f"(1 ms resolution), {change[0]:.3f} of the change within 1 ms")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, r in runs.items():
        ax.plot(r["time"], r["peak_deflection"] * 1e3, label=label)
    ax.axvline(0.5, color="0.7", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("peak deflection [mm]")
    ax.set_title("fiber field 0 -> 12 MV/m at 0.5 s, 100 Pa (reduced membrane FMU)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fmu_step_response.png", dpi=120)
    print(f"wrote {out / 'fmu_step_response.png'}")
    return summary


if __name__ == "__main__":
    main()
