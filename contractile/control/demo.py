"""The tracking task of `contractile control demo`: both fields, the accurate FMU as the plant.

Scene: radial fibers (circle-radial-fiber12) in `nominal` field mode, so that the matrix field
raises the sheet towards a real pull-in (about 11.2 MV/m at 100 Pa, static_map) and the fiber
field lowers it; the viscous branch on. Reference: the passive peak, with steps of +0.4, −0.4,
+0.2, −0.2 mm at 0.5, 1.5, 2.5, 3.5 s and a 0.1 mm sine at 0.25 Hz on top.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from contractile.control.loop import LoopResult, run_loop
from contractile.control.model import sampled
from contractile.control.nmpc import RTIController, Tuning
from contractile.control.plant import FMUPlant, ModelPlant

SCENE, SETTINGS = "circle-radial-fiber12", ("load.field_mode=nominal", "protocol.steady=false")
SAMPLE_S, DURATION_S = 0.02, 4.5
PLANT_RUNG, PLANT_NODES = "shell", 12  # the FMU's default: the accurate rung
STEPS = ((0.5, 0.4), (1.5, -0.4), (2.5, 0.2), (3.5, -0.2))  # (time [s], offset from the passive peak [mm])


def demo_scene():
    from contractile.scene import load_scene

    return load_scene(SCENE, list(SETTINGS))


def reference(passive_mm: float, steps=STEPS, sine_mm: float = 0.1, sine_Hz: float = 0.25):
    """r(t) [mm]: the passive peak, the steps, the sine."""
    def r(t):
        level = 0.0
        for time, value in steps:
            if t >= time:
                level = value
        return passive_mm + level + sine_mm * np.sin(2 * np.pi * sine_Hz * t)
    return r


def build_plant_fmu(scene, directory) -> Path:
    from contractile.fmu.build import build

    return build(scene, Path(directory) / "plant.fmu", 2, PLANT_NODES, PLANT_RUNG)


def track(scene, fmu_path=None, rung: str = "membrane", nodes: int = 8, tuning: Tuning | None = None,
          duration_s: float = DURATION_S, sample_s: float = SAMPLE_S, steps=STEPS, reachable_mm=None,
          passive_mm: float | None = None) -> LoopResult:
    """The task on the FMU at `fmu_path` (None: the controller's own model as the plant); the reference
    about `passive_mm` (default: the plant's own passive peak, as it reads at t = 0)."""
    model = sampled(scene, rung, nodes, sample_s)
    controller = RTIController(model, tuning or Tuning())
    pressure = scene.load.pressure_Pa
    plant = FMUPlant(fmu_path, pressure, sample_s) if fmu_path is not None else ModelPlant(model, pressure)
    try:
        passive_mm = 1e3 * plant.read().peak_m if passive_mm is None else passive_mm
        return run_loop(controller, plant, reference(passive_mm, steps), duration_s, pressure, reachable_mm)
    finally:
        plant.close()


def plot(result: LoopResult, path, title: str, margin_min: float):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    t = result.t_s
    axes[0].plot(t, result.reference_mm, "k--", label="reference")
    axes[0].plot(t, result.peak_mm, label="FMU peak (measured)")
    axes[0].set_ylabel("peak deflection [mm]")
    axes[0].legend()
    axes[0].set_title(title, fontsize=10)
    axes[1].step(t, result.fields_MV[:, 0], where="post", label="matrix field (raises)")
    axes[1].step(t, result.fields_MV[:, 1], where="post", label="fiber field (lowers)")
    axes[1].set_ylabel("field [MV/m]")
    axes[1].legend()
    axes[2].plot(t, result.margin, label="pull-in margin (FMU)")
    axes[2].axhline(margin_min, color="r", lw=0.8, label=f"kept above {margin_min:g}")
    axes[2].set_ylabel("pull-in margin [-]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(plot_path=None, rung: str = "membrane", nodes: int = 8, duration_s: float = DURATION_S) -> dict:
    """Build the plant FMU in a temporary folder, run the task, print the figures, plot."""
    from contractile.control.static_map import static_map

    scene = demo_scene()
    tuning = Tuning()
    reach = static_map(scene, rung, nodes, tuning.matrix_max_MV, tuning.fiber_max_MV, points=11).reachable(tuning.margin_min)
    print(f"reachable at rest with the controller's model and limits: {reach[0]:.3f} to {reach[1]:.3f} mm")
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(scene, tmp)
        result = track(scene, fmu, rung, nodes, tuning, duration_s, reachable_mm=reach)
    s = result.summary()
    print(f"plant: {PLANT_RUNG} FMU ({PLANT_NODES} elements), scene {SCENE} ({', '.join(SETTINGS)}); controller: "
          f"{rung} rung" + (f", {nodes} elements" if rung != "cap" else "") + f", RTI NMPC at {1e3 * SAMPLE_S:g} ms, "
          f"horizon {tuning.horizon} samples")
    print(f"RMS error after 1 s: {s['rms_error_mm'] * 1e3:.1f} um = {100 * s['rms_error_of_span']:.2f} % of the "
          f"reference span {s['reference_span_mm']:.3f} mm")
    print(f"fields: matrix {result.fields_MV[:, 0].min():.2f} to {result.fields_MV[:, 0].max():.2f} MV/m "
          f"(limit {tuning.matrix_max_MV:g}), fiber {result.fields_MV[:, 1].min():.2f} to "
          f"{result.fields_MV[:, 1].max():.2f} MV/m (limit {tuning.fiber_max_MV:g})")
    print(f"smallest pull-in margin {s['min_margin']:.2f} (kept above {tuning.margin_min:g}); smallest principal "
          f"stress {s['min_stress_kPa']:.2f} kPa")
    print(f"solve per sample: median {s['solve_median_ms']:.2f} ms, worst {s['solve_worst_ms']:.2f} ms (after the "
          f"first sample {s['solve_worst_after_first_ms']:.2f} ms); fallbacks {s['fallbacks']}")
    if plot_path is not None:
        plot(result, plot_path, f"{rung} NMPC on the {PLANT_RUNG} FMU, {SCENE} (nominal), 100 Pa, "
             f"RMS {100 * s['rms_error_of_span']:.2f} % of span", tuning.margin_min)
        print(f"wrote {plot_path}")
    return s
