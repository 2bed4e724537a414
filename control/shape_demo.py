"""The shape task of `contractile control demo --scene circle-zones-a`: every zone's fields, the sheet as the plant.

Scene: circle-zones-a (zone x<0 and zone x>0, fibers along x), its viscous branch on. The
controller's model is the sheet's map at a coarse resolution (8 rings) behind its identified
lag (shape_model.py); the plant is the sheet FMU at a finer one (12 rings), stepped by fmpy, or
the sheet rung at 12 rings stepped in Python (sheet_plant.py).
Reference: from the passive shape, steps that move the peak's height and its position together
(and the centre's slope with them): to near the paper's Fig. 3a shape (the peak shifted towards
the matrix zone, tilted), back through the centre, to the other side.

CONDITIONS, as docs/control.md measures them for the peak controller: an unknown pressure step,
measurement noise, one sample of delay, and the margin floor approached.
"""

from __future__ import annotations

from dataclasses import replace

import tempfile
from pathlib import Path

import numpy as np

from contractile.control.controller import Controller, shape_model
from contractile.control.demo import figure, plot_margins, pressure_step, save
from contractile.control.nmpc import Tuning
from contractile.control.shape_loop import ShapeLoopResult, run
from contractile.control.sheet_plant import SheetFMUPlant, SheetPlant
from contractile.fmu.build import SHEET_RUNG, build
from contractile.scene import load_scene

SCENE, SETTINGS = "circle-zones-a", ("protocol.steady=false",)
SAMPLE_S, DURATION_S = 0.02, 4.0
MODEL_RESOLUTION, PLANT_RESOLUTION = 8, 12
MARGIN_MIN = 3.5  # the floor in the controller model's terms (below its relaxed margin at rest): above the two-hump states
# (time [s], target (height mm, position mm, slope)): the reference's steps from the passive shape
STEPS = ((0.5, (2.8, -2.0, -0.17)), (1.5, (2.55, -0.8, -0.05)), (2.5, (2.5, 1.2, 0.08)), (3.25, (2.7, 1.0, 0.07)))
NOISE = (0.005, 0.02, 0.002)  # RMS on the measured height [mm], position [mm], slope
# relative errors put on the identified lag times (track's lag_error): round-off (a cold and a warm cache's
# identifications differ by about 1e-10) and more
LAG_ERRORS = (-5e-10, -1e-10, 1e-10, 5e-10, -1e-6, 1e-6, -1e-3, 1e-3, -0.1, 0.1)


def build_plant_fmu(scene, directory) -> Path:
    """The sheet FMU (FMI 2) of the scene at PLANT_RESOLUTION rings: the demo's plant."""
    return build(scene, Path(directory) / "sheet.fmu", 2, PLANT_RESOLUTION, SHEET_RUNG)


def demo_scene():
    return load_scene(SCENE, list(SETTINGS))


# the prices of a move and of a in the cost, above the peak controller's (Tuning's defaults). Four inputs for three
# outputs leave a direction the tracking does not price; cheaper, a move along it jumps across the map in one
# Gauss-Newton step (measured: into the two-hump states, where the plant has no nearby state)
MOVE, EFFORT = 10.0, 1.0
# the price of a Gauss-Newton step's size (Tuning.damping): along that unpriced direction a full step overshot and
# the next swung back, a zone's field switching every other sample (docs/control.md, "The first move")
DAMPING = 10.0


def default_tuning() -> Tuning:
    return Tuning(margin_min=MARGIN_MIN, move=MOVE, effort=EFFORT, damping=DAMPING)


def reference(passive, steps=STEPS):
    """r(t): the passive shape, then each step's target from its time on."""
    def r(t):
        level = np.asarray(passive, dtype=float)
        for time, target in steps:
            if t >= time:
                level = np.asarray(target, dtype=float)
        return level
    return r


def conditions(scene) -> dict:
    """name: (Tuning changes, loop conditions) of each condition docs/control.md shows."""
    return {
        "nominal": ({}, {}),
        "pressure_step": ({}, {"pressure": pressure_step(scene.load.pressure_Pa, at_s=2.0), "disturbance_s": (2.0,)}),
        "noise": ({"peak_noise_mm": NOISE[0], "position_noise_mm": NOISE[1], "slope_noise": NOISE[2]},
                  {"noise": NOISE}),
        "delay": ({"delay_samples": 1}, {"delay_samples": 1}),
        # the floor raised above the model margin the task keeps at MARGIN_MIN, and below the highest floor at which
        # the first target is reachable (docs/control.md): that target held at the floor
        "margin_floor": ({"margin_min": 4.6}, {}),
    }


def track(scene, plant=None, tuning: Tuning | None = None, duration_s: float = DURATION_S, steps=STEPS,
          fmu_path=None, lag_error: float = 0.0, **loop_conditions) -> ShapeLoopResult:
    """The task on `plant` (default: the sheet rung at PLANT_RESOLUTION, or the FMU at `fmu_path`), the
    controller's identified lag times off by the relative `lag_error` if given."""
    tuning = tuning or default_tuning()
    model = shape_model(scene, SAMPLE_S, MODEL_RESOLUTION, tuning).lag_off_by(lag_error) if lag_error else None
    controller = Controller(scene, "sheet", MODEL_RESOLUTION, SAMPLE_S, tuning, model=model)
    if plant is None:
        plant = SheetFMUPlant(fmu_path, scene, SAMPLE_S) if fmu_path is not None else \
            SheetPlant(scene, PLANT_RESOLUTION, SAMPLE_S)
    try:
        return run(controller, plant, reference(plant.read().shape, steps), duration_s, **loop_conditions)
    finally:
        plant.close()


def run_condition(scene, name: str, fmu_path=None, **tuning_changes) -> ShapeLoopResult:
    changes, loop_conditions = conditions(scene)[name]
    tuning = replace(default_tuning(), **{**changes, **tuning_changes})
    return track(scene, tuning=tuning, fmu_path=fmu_path, **loop_conditions)


def plot(result: ShapeLoopResult, path, title: str, margin_min: float):
    """Reference and shape per output, every zone's fields, the margins (demo.py's plot, for the shape)."""
    fig, axes = figure(5, 12)
    t = result.t_s
    for ax, k, label in zip(axes, range(3), ("peak height [mm]", "peak position x [mm]", "centre slope dw/dx [-]")):
        ax.plot(t, result.reference[:, k], "k--", label="reference")
        ax.plot(t, result.shape[:, k], label="plant")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title, fontsize=10)
    for j in range(result.fields_MV.shape[1]):
        axes[3].step(t, result.fields_MV[:, j], where="post", label=f"zone {j // 2 + 1} {('matrix', 'fiber')[j % 2]}")
    axes[3].set_ylabel("field [MV/m]")
    axes[3].legend(fontsize=7, ncol=2)
    plot_margins(axes[4], result, margin_min, "plant", "controller model's margin at its estimate")
    axes[4].set_xlabel("time [s]")
    return save(fig, path)


def main(plot_path=None, fmu_path=None, python_plant: bool = False) -> dict:
    """Run the task on the sheet FMU (`fmu_path`, or built at PLANT_RESOLUTION rings in a temporary
    folder; with `python_plant` the sheet rung stepped in Python instead), print the figures, plot."""
    scene = demo_scene()
    tuning = default_tuning()
    with tempfile.TemporaryDirectory() as tmp:
        if fmu_path is None and not python_plant:
            fmu_path = build_plant_fmu(scene, tmp)
        result = track(scene, tuning=tuning, fmu_path=fmu_path)
    s = result.summary()
    plant = f"the sheet FMU ({PLANT_RESOLUTION} rings unless given), stepped by fmpy" if fmu_path is not None else \
        f"the sheet rung at {PLANT_RESOLUTION} rings (Python)"
    print(f"plant: {plant}, scene {SCENE}; controller: the sheet's map at {MODEL_RESOLUTION} rings behind its "
          f"identified lag, RTI NMPC at {1e3 * SAMPLE_S:g} ms, horizon {tuning.horizon}, every zone's fields")
    for name in ("height", "position", "slope"):
        print(f"RMS error after each step's first 0.3 s, {name}: {100 * s[f'rms_{name}_of_span']:.2f} % of the "
              f"reference span {s[f'reference_span_{name}']:.3f}")
    print(f"smallest pull-in margin: the controller model's {s['min_model_margin']:.2f} (kept above {tuning.margin_min:g}), "
          f"the plant's {s['min_margin']:.2f}; smallest principal stress {s['min_stress_kPa']:.2f} kPa")
    print(f"feedback: median {s['feedback_median_ms']:.2f} ms, max {s['feedback_max_ms']:.2f} ms; whole sample: median "
          f"{s['sample_median_ms']:.2f} ms, max {s['sample_max_ms']:.2f} ms (wall time, every sample; CPU time: "
          f"feedback {s['feedback_cpu_median_ms']:.2f} / {s['feedback_cpu_max_ms']:.2f} ms, sample "
          f"{s['sample_cpu_median_ms']:.2f} / {s['sample_cpu_max_ms']:.2f} ms); fallbacks {s['fallbacks']}")
    if plot_path is not None:
        plot(result, plot_path, f"shape NMPC on circle-zones-a: worst RMS {100 * s['worst_rms_of_span']:.2f} % of span",
             tuning.margin_min)
        print(f"wrote {plot_path}")
    return s
