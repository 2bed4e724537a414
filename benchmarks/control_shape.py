"""The shape controller on circle-zones-a: its map, reachable set and recipes, its model's error, the conditions.

    python benchmarks/control_shape.py [--fmu PATH] [--conditions nominal pressure_step ...] [--no-record]

1. The map (control/shape_map.py) at the controller's resolution (8 rings): its spans, the fit's
   error at the grid, and the map at 8 rings against the sheet's default resolution (40) and the
   plant's (12) at the recipes' fields and the paper's Fig. 3a fields.
2. The recipe of each target of the demo's reference (fields, margin; the sheet at 12 rings
   solved at those fields), and one target outside the reachable set. The reachable-set plot:
   docs/control/shape_reachable.png.
3. The model's error against the plant: the nominal run's fields played open loop on the model
   and on the plant, the RMS difference of each output as a fraction of its span.
4. The closed loop under each condition of control/shape_demo.py on the sheet FMU at 12 rings
   (built here; --fmu PATH another, --python-plant the sheet rung stepped in Python): RMS error per output after each step's first
   0.3 s as a fraction of its span, feedback and sample times (median, max, every sample counted),
   the plant's smallest margin. Plots: docs/control/shape_<condition>.png.
5. The task with the controller model's lag times off by round-off and more (shape_demo.LAG_ERRORS).
The figures go to docs/data/control_shape.json (benchmarks/record.py) unless --no-record.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings

import numpy as np

from record import ROOT, write_record
from contractile.control import shape_demo
from contractile.control.controller import Controller, UnreachableTarget
from contractile.control.shape_map import plot, shape_map, shape_of, with_fields
from contractile.control.shape_model import ModelShapePlant
from contractile.reduced.native_sheet import NativeSheet

PAPER_FIELDS = (8.0, 0.0, 0.0, 10.0)  # circle-zones-a's own: zone x<0 matrix 8, zone x>0 fiber 10 MV/m
OUTSIDE = (3.6, -2.8, -0.30)  # a target beyond the fields' reach at the demo's floor


def map_accuracy(scene, fields_list, resolutions=(8, 12, 40)) -> dict:
    """The map's shape at each resolution at each field set, and 8 and 12 against 40 (per output)."""
    natives = {r: NativeSheet(with_fields(scene, fields_list[0]), r) for r in resolutions}
    rows = []
    for fields in fields_list:
        values = {r: shape_of(natives[r], with_fields(scene, fields)) for r in resolutions}
        rows.append({"fields_MV": list(fields), **{f"res{r}": v[:5].tolist() for r, v in values.items()}})
    out = {"rows": rows}
    for r in resolutions[:-1]:
        diff = np.array([np.array(row[f"res{r}"]) - np.array(row[f"res{resolutions[-1]}"]) for row in rows])
        out[f"res{r}_minus_res{resolutions[-1]}_max_abs"] = np.abs(diff).max(axis=0).tolist()
    return out


def model_error(scene, result, controller) -> dict:
    """The run's applied fields played open loop on the controller's model (at the scene's pressure,
    no estimator) against the plant's shape under them: RMS and max per output, as fractions of its span."""
    plant = ModelShapePlant(controller.model, scene.load.pressure_Pa)
    predicted = [plant.read().shape]
    for fields in result.fields_MV[:-1]:
        predicted.append(plant.advance(fields).shape)
    diff = np.array(predicted) - result.shape
    span = np.ptp(result.shape, axis=0)
    return {"rms_of_span": (np.sqrt(np.mean(diff**2, axis=0)) / span).tolist(),
            "max_of_span": (np.abs(diff).max(axis=0) / span).tolist(), "span": span.tolist()}


def lag_errors(scene, fmu_path) -> dict:
    """The task with the controller model's lag times off by each of shape_demo.LAG_ERRORS: RMS per output
    as fractions of its span, the worst, fallbacks and the plant's smallest margin over the runs."""
    rows = []
    for error in shape_demo.LAG_ERRORS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = shape_demo.track(scene, fmu_path=fmu_path, lag_error=error).summary()
        rows.append([s[f"rms_{name}_of_span"] for name in ("height", "position", "slope")])
        print(f"lag off by {error:+.0e}: RMS of span {np.round(100 * np.array(rows[-1]), 2).tolist()} %, fallbacks "
              f"{s['fallbacks']}, plant margin >= {s['min_margin']:.2f}", flush=True)
        rows[-1] += [s["fallbacks"], s["min_margin"]]
    rows = np.array(rows)
    return {"errors": list(shape_demo.LAG_ERRORS), "runs": len(rows), "rms_of_span": rows[:, :3].tolist(),
            "worst_rms_of_span": float(rows[:, :3].max()), "best_worst_rms_of_span": float(rows[:, :3].max(axis=1).min()),
            "fallbacks": int(rows[:, 3].sum()), "min_margin": float(rows[:, 4].min())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default=None, help="the sheet FMU as the plant (default: built at 12 rings)")
    parser.add_argument("--python-plant", action="store_true", help="the sheet rung stepped in Python as the plant")
    parser.add_argument("--conditions", nargs="+", default=list(shape_demo.conditions(shape_demo.demo_scene())))
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    scene = shape_demo.demo_scene()
    load_before = os.getloadavg()[0]
    tuning = shape_demo.default_tuning()
    started = time.perf_counter()
    controller = Controller(scene, "sheet", shape_demo.MODEL_RESOLUTION, shape_demo.SAMPLE_S, tuning)
    found = shape_map(scene, shape_demo.MODEL_RESOLUTION)
    fit = controller.model.fit
    grid_error = np.abs(fit(found.squared[found.single_hump], found.pressure_Pa[found.single_hump])
                        - found.values[found.single_hump, :-1])
    data = {"map": {"resolution": found.resolution, "points": int(len(found.values)),
                    "single_hump_points": int(found.single_hump.sum()), "spans": fit.spans.tolist(),
                    "fit_max_error_at_grid": grid_error.max(axis=0).tolist(),
                    "lag": {"instant": controller.model.lag.instant.tolist(), "tau_s": controller.model.lag.tau_s.tolist(),
                            "fit_rms": controller.model.lag.fit_rms},
                    "controller_build_s": time.perf_counter() - started}}
    print(f"map: {len(found.values)} points at {found.resolution} rings ({found.single_hump.sum()} single-hump), spans "
          f"{np.round(fit.spans, 3).tolist()}; lag tau {np.round(controller.model.lag.tau_s, 3).tolist()} s")
    recipes = [controller.check(target)[0] for _, target in shape_demo.STEPS]
    try:
        controller.check(OUTSIDE)
        refusal = None
    except UnreachableTarget as err:
        refusal = str(err)
    outside = fit.recipe(OUTSIDE, tuning.margin_min)
    data["recipes"] = [r.as_dict() for r in recipes]
    data["outside"] = {**outside.as_dict(), "refusal": refusal}
    for r in recipes:
        print(f"target {r.target.tolist()}: fields {np.round(r.fields_MV, 2).tolist()} MV/m, margin {r.margin:.2f}")
    print(f"outside: {refusal}")
    data["map_accuracy"] = map_accuracy(scene, [PAPER_FIELDS] + [tuple(r.fields_MV) for r in recipes])
    print(f"map at 8 rings minus 40, max over the points: {np.round(data['map_accuracy']['res8_minus_res40_max_abs'], 4)}")
    figures = ROOT / "docs" / "control"
    plot(found, figures / "shape_reachable.png", tuning.margin_min, recipes + [outside],
         f"circle-zones-a, sheet at {found.resolution} rings, 100 Pa: the relaxed steady shapes over the four zone "
         f"fields (fields <= {tuning.matrix_max_MV:g}/{tuning.fiber_max_MV:g} MV/m)")
    data["conditions"] = {}
    tmp = tempfile.TemporaryDirectory()
    if args.fmu is None and not args.python_plant:
        args.fmu = str(shape_demo.build_plant_fmu(scene, tmp.name))
    for name in args.conditions:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = shape_demo.run_condition(scene, name, fmu_path=args.fmu)
        s = result.summary()
        data["conditions"][name] = s
        print(f"{name:14s} RMS of span: height {100 * s['rms_height_of_span']:.2f} %, position "
              f"{100 * s['rms_position_of_span']:.2f} %, slope {100 * s['rms_slope_of_span']:.2f} %; feedback median "
              f"{s['feedback_median_ms']:.2f} max {s['feedback_max_ms']:.2f} ms; sample median {s['sample_median_ms']:.2f} "
              f"max {s['sample_max_ms']:.2f} ms; plant margin >= {s['min_margin']:.2f}; fallbacks {s['fallbacks']}",
              flush=True)
        shape_demo.plot(result, figures / f"shape_{name}.png", f"shape NMPC on circle-zones-a, {name}: worst RMS "
                        f"{100 * s['worst_rms_of_span']:.2f} % of span", shape_demo.conditions(scene)[name][0].get(
                            "margin_min", tuning.margin_min))
        if name == "nominal":
            data["model_error"] = model_error(scene, result, controller)
            print(f"model against plant, open loop: RMS {np.round(100 * np.array(data['model_error']['rms_of_span']), 2)} "
                  f"% of span")
    data["lag_errors"] = lag_errors(scene, args.fmu)
    data["plant"] = f"the sheet FMU at {shape_demo.PLANT_RESOLUTION} rings, stepped by fmpy" if args.fmu else \
        f"the sheet rung at {shape_demo.PLANT_RESOLUTION} rings, stepped in Python (control/sheet_plant.py)"
    tmp.cleanup()
    data["load_average_before"], data["load_average_after"] = load_before, os.getloadavg()[0]
    print(f"load average (1 min) before {load_before:.2f}, after {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if not args.no_record:
        print(f"wrote {write_record('control_shape', data)}")
    return data


if __name__ == "__main__":
    main()
