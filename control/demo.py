"""The tracking task of `contractile control demo`: both fields, the accurate FMU as the plant.

Scene: radial fibers (circle-radial-fiber12) in `nominal` field mode, so that the matrix field
raises the sheet towards a real pull-in (static_map locates it) and the fiber
field lowers it; the viscous branch on. Reference: the passive peak, with steps of +0.4, −0.4,
+0.2, −0.2 mm at 0.5, 1.5, 2.5, 3.5 s and a 0.1 mm sine at 0.25 Hz on top. The controller
previews it: each sample it gets the reference over its horizon ahead.

CONDITIONS: the task under the conditions docs/control.md shows (tests/test_control_conditions.py
checks them, benchmarks/control_conditions.py plots them): an unknown pressure step, measurement
noise, the volume measured too, one sample of computation delay, the margin floor approached, the
fully converged NMPC.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from contractile.control.controller import Controller
from contractile.control.loop import LoopResult, run
from contractile.control.nmpc import Tuning
from contractile.control.plant import FMUPlant, ModelPlant
from contractile.control.static_map import static_map
from contractile.fmu.build import build
from contractile.scene import load_scene

SCENE, SETTINGS = "circle-radial-fiber12", ("load.field_mode=nominal", "protocol.steady=false")
SAMPLE_S, DURATION_S = 0.02, 4.5
PLANT_RUNG, PLANT_NODES = "shell", 12  # the FMU's default: the accurate rung
STEPS = ((0.5, 0.4), (1.5, -0.4), (2.5, 0.2), (3.5, -0.2))  # (time [s], offset from the passive peak [mm])


def demo_scene():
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
    return build(scene, Path(directory) / "plant.fmu", 2, PLANT_NODES, PLANT_RUNG)


def track(scene, fmu_path=None, rung: str = "membrane", nodes: int = 8, tuning: Tuning | None = None,
          duration_s: float = DURATION_S, sample_s: float = SAMPLE_S, steps=STEPS, reachable_mm=None,
          passive_mm: float | None = None, **conditions) -> LoopResult:
    """The task on the FMU at `fmu_path` (None: the controller's own model as the plant); the reference
    about `passive_mm` (default: the plant's own passive peak, as it reads at t = 0). `conditions`:
    loop.run's pressure, noise_mm, delay_samples, seed."""
    controller = Controller(scene, rung, nodes, sample_s, tuning or Tuning())
    pressure = scene.load.pressure_Pa
    plant = FMUPlant(fmu_path, pressure, sample_s) if fmu_path is not None else ModelPlant(controller.model, pressure)
    try:
        passive_mm = 1e3 * plant.read().peak_m if passive_mm is None else passive_mm
        return run(controller, plant, reference(passive_mm, steps), duration_s, reachable_mm=reachable_mm, **conditions)
    finally:
        plant.close()


PRESSURE_STEP_S, PRESSURE_STEP = 2.0, 1.2  # the unknown disturbance: +20 % of the scene's pressure at 2 s
NOISE_MM = 0.01  # 10 um RMS on the measured peak
SETTLE_S = 0.5  # the disturbance's error is scored from 0.5 s after it


CAP_MARGIN_MIN = 2.0  # the floor in the cap's own terms: its margin is on another scale, below 5 at rest


def default_tuning(rung: str) -> Tuning:
    """The demo's Tuning for a controller rung: the margin floor is in the controller model's terms,
    and the cap's margin is on another scale (at rest below the default floor of 5)."""
    return Tuning(margin_min=CAP_MARGIN_MIN) if rung == "cap" else Tuning()


def pressure_step(base_Pa: float, at_s: float = PRESSURE_STEP_S, factor: float = PRESSURE_STEP):
    return lambda t: base_Pa * (factor if t >= at_s else 1.0)


def conditions(scene) -> dict:
    """name: (Tuning, loop conditions, task: duration_s and steps) of each condition docs/control.md shows."""
    reach = dict(duration_s=2.5, steps=((0.5, 3.0),))  # a reference beyond reach: the fields go to the margin
    return {
        "nominal": (Tuning(), {}, {}),
        "pressure_step": (Tuning(), {"pressure": pressure_step(scene.load.pressure_Pa)},
                          {"duration_s": 3.5, "steps": STEPS[:2]}),
        "noise": (Tuning(peak_noise_mm=NOISE_MM, pressure_walk_Pa=1.0), {"noise_mm": NOISE_MM}, {}),
        # the volume measured as well (0.1 mm³), its model offset a fast or a slow random walk
        "volume": (Tuning(volume_noise_mm3=0.1), {"pressure": pressure_step(scene.load.pressure_Pa)},
                   {"duration_s": 3.5, "steps": STEPS[:2]}),
        "volume_slow_offset": (Tuning(volume_noise_mm3=0.1, volume_walk_mm3=0.001),
                               {"pressure": pressure_step(scene.load.pressure_Pa)}, {"duration_s": 3.5, "steps": STEPS[:2]}),
        "delay": (Tuning(delay_samples=1), {"delay_samples": 1}, {}),
        "delay_unplanned": (Tuning(), {"delay_samples": 1}, {}),
        "margin_floor": (Tuning(matrix_max_MV=11.0, margin_min=10.0), {}, reach),
        "margin_free": (Tuning(matrix_max_MV=11.0, margin_min=-np.inf), {}, reach),
        "margin_floor_low": (Tuning(matrix_max_MV=12.0, margin_min=5.0), {}, reach),  # the shell pulls in first
        "converged": (Tuning(converged=True), {}, {}),
    }


def run_condition(scene, fmu_path, name: str, rung: str = "membrane", nodes: int = 8, **tuning_changes) -> LoopResult:
    """One of `conditions` on the FMU at `fmu_path`, its Tuning changed by `tuning_changes`."""
    tuning, loop_conditions, task = conditions(scene)[name]
    return track(scene, fmu_path, rung, nodes, replace(tuning, **tuning_changes), **task, **loop_conditions)


def disturbance_figures(result: LoopResult, at_s: float = PRESSURE_STEP_S, settle_s: float = SETTLE_S) -> dict:
    """The pressure step's figures: the largest error from the step on and from `settle_s` after it,
    as fractions of the reference span."""
    span, error = np.ptp(result.reference_mm), np.abs(result.peak_mm - result.reference_mm)
    return {"worst_after_step_of_span": float(error[result.t_s >= at_s].max() / span),
            "worst_after_settle_of_span": float(error[result.t_s >= at_s + settle_s].max() / span),
            "estimated_pressure_end_Pa": float(result.estimated_pressure_Pa[-1]),
            "estimated_pressure_before_Pa": float(result.estimated_pressure_Pa[result.t_s < at_s][-1])}


def figure(rows: int, height_in: float):
    """A column of `rows` plots over time, for a loop's plot (matplotlib, headless)."""
    import matplotlib  # optional: only the plots need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, 1, figsize=(8, height_in), sharex=True)


def plot_margins(ax, result, margin_min: float, plant: str, model: str):
    """The plant's margin (logged, not read), the controller model's at its estimate, the floor."""
    ax.plot(result.t_s, result.margin, label=f"pull-in margin, {plant} (logged, not read)")
    ax.plot(result.t_s, result.model_margin, label=model)
    if np.isfinite(margin_min):
        ax.axhline(margin_min, color="r", lw=0.8, label=f"floor {margin_min:g}")
    ax.set_ylabel("pull-in margin [-]")
    ax.legend(fontsize=8)


def save(fig, path):
    import matplotlib.pyplot as plt  # optional: only the plots need it

    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot(result: LoopResult, path, title: str, margin_min: float):
    """Reference and peak, fields, margins (the plant's, logged only, and the controller model's), pressures."""
    fig, axes = figure(4, 10)
    t = result.t_s
    axes[0].plot(t, result.reference_mm, "k--", label="reference")
    axes[0].plot(t, result.peak_mm, label="FMU peak")
    axes[0].set_ylabel("peak deflection [mm]")
    axes[0].legend()
    axes[0].set_title(title, fontsize=10)
    axes[1].step(t, result.fields_MV[:, 0], where="post", label="matrix field (raises)")
    axes[1].step(t, result.fields_MV[:, 1], where="post", label="fiber field (lowers)")
    axes[1].set_ylabel("field [MV/m]")
    axes[1].legend()
    plot_margins(axes[2], result, margin_min, "FMU", "pull-in margin, controller's model at its estimate")
    axes[3].plot(t, result.pressure_Pa, "k--", label="FMU pressure (unknown to the controller)")
    axes[3].plot(t, result.estimated_pressure_Pa, label="controller's estimate (EKF)")
    axes[3].set_ylabel("pressure [Pa]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=8)
    return save(fig, path)


def main(plot_path=None, rung: str = "membrane", nodes: int = 8, duration_s: float = DURATION_S) -> dict:
    """Build the plant FMU in a temporary folder, run the task, print the figures, plot."""
    scene = demo_scene()
    tuning = default_tuning(rung)
    reach = static_map(scene, rung, nodes, tuning.matrix_max_MV, tuning.fiber_max_MV, points=11).reachable(tuning.margin_min)
    print(f"reachable at rest with the controller's model and limits: {reach[0]:.3f} to {reach[1]:.3f} mm")
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(scene, tmp)
        result = track(scene, fmu, rung, nodes, tuning, duration_s, reachable_mm=reach)
    s = result.summary()
    print(f"plant: {PLANT_RUNG} FMU ({PLANT_NODES} elements), scene {SCENE} ({', '.join(SETTINGS)}); controller: "
          f"{rung} rung" + (f", {nodes} elements" if rung != "cap" else "") + f", RTI NMPC at {1e3 * SAMPLE_S:g} ms, "
          f"horizon {tuning.horizon} samples, the reference previewed over it; EKF on the peak alone")
    print(f"RMS error over the run: {s['rms_error_mm'] * 1e3:.1f} um = {100 * s['rms_error_of_span']:.2f} % of the "
          f"reference span {s['reference_span_mm']:.3f} mm; after 1 s: {100 * s['rms_error_after_1s_of_span']:.2f} %")
    print(f"fields: matrix {result.fields_MV[:, 0].min():.2f} to {result.fields_MV[:, 0].max():.2f} MV/m "
          f"(limit {tuning.matrix_max_MV:g}), fiber {result.fields_MV[:, 1].min():.2f} to "
          f"{result.fields_MV[:, 1].max():.2f} MV/m (limit {tuning.fiber_max_MV:g})")
    print(f"smallest pull-in margin: the controller model's {s['min_model_margin']:.2f} (kept above "
          f"{tuning.margin_min:g}), the FMU's {s['min_margin']:.2f} (logged, not read); smallest principal stress "
          f"{s['min_stress_kPa']:.2f} kPa")
    print(f"feedback (measurement in, fields out): median {s['feedback_median_ms']:.2f} ms, max {s['feedback_max_ms']:.2f} "
          f"ms; whole sample: median {s['sample_median_ms']:.2f} ms, max {s['sample_max_ms']:.2f} ms (every sample, "
          f"the first included); fallbacks {s['fallbacks']}")
    if plot_path is not None:
        plot(result, plot_path, f"{rung} NMPC on the {PLANT_RUNG} FMU, {SCENE} (nominal), 100 Pa, "
             f"RMS {100 * s['rms_error_of_span']:.2f} % of span", tuning.margin_min)
        print(f"wrote {plot_path}")
    return s
