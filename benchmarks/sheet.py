"""The sheet rung (reduced/sheet.py) against the committed 3D references at `paper`, one run.

    python benchmarks/sheet.py [--scenes ...] [--resolutions 20 40 60] [--rect-resolutions 12 24 36]

For each of the ten scenes the reduced model could not reach before issue 31,
at each resolution (disc rings; rectangle cells along the half-length; the
default, reduced/sheet_run.py's, among them): the steady peak's error, the largest centerline deviation
over |peak| (the sheet's centerline interpolated at the reference's points),
the centerline peak's position (a parabola through the three samples around
the largest |w|, both models alike) against the reference's, over the radius
or half-width, the sheet's own peak position (x, y), and the wall and CPU
time of the Python path (the element kernel compiled and cached before the
timing). Beside them, for the uniform-fiber discs, the orientation-averaged
shell at N = 80 (`--orientation-average`). Goals (issue 31): peak within 1 %,
centerline within 2 % of the peak, peak position within 2 %. Then the
consistency with the 1D shell at N = 80 on axisymmetric scenes (the sheet at
20 and 40 rings and their Richardson value, second order; the twist at R/10) and Mindlin's
circular plate (tests/test_reduced_sheet.py's closed form, director held), the
pull-in field of circle-isotropic-matrix10-voltage on both, and the time
protocol of circle-fiber12 and circle-matrix10 at the default resolution
against the 3D transients (instantaneous fraction, t63, t90, the largest
difference of the normalized response at the reference's times).
Writes docs/data/sheet.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from contractile.reference import reference_dir
from contractile.results import LimitPointReached
from contractile.reduced.run import run_scene
from contractile.reduced.sheet import SheetProblem, SheetRung
from contractile.reduced.sheet_run import DEFAULT_RESOLUTION, run_sheet
from contractile.reduced.sheet_steady import newton
from contractile.reduced.sheet_transient import step_response
from contractile.quantities import centerline_deviation, line_peak_x
from contractile.scene import load_scene

AXISYMMETRIC = ("circle-isotropic-passive", "circle-radial-fiber12", "circle-circumferential-fiber12",
                "circle-spiral45-fiber12")
SCENES = ("circle-passive", "circle-fiber12", "circle-matrix10", "circle-matrix10-voltage", "circle-zones-a",
          "circle-zones-b", "circle-zones-c", "rect-a", "rect-b", "rect-c")


def compare(result: dict, reference: dict, half_size: float) -> dict:
    peak, ref_peak = result["peak_deflection_m"], reference["peak_deflection_m"]
    ref_line = reference["centerline"]
    x_ref, w_ref = np.asarray(ref_line["x_m"]), np.asarray(ref_line["w_m"])
    return {"peak_m": peak, "peak_error": peak / ref_peak - 1,
            "centerline_max_deviation_of_peak": centerline_deviation(result["centerline"]["x_m"],
                                                                     result["centerline"]["w_m"], x_ref, w_ref),
            "line_peak_x_m": line_peak_x(result["centerline"]["x_m"], result["centerline"]["w_m"]),
            "reference_line_peak_x_m": line_peak_x(x_ref, w_ref),
            "line_peak_position_error_of_half_size": (line_peak_x(result["centerline"]["x_m"], result["centerline"]["w_m"])
                                                      - line_peak_x(x_ref, w_ref)) / half_size,
            "volume_error": result["volume_m3"] / reference["volume_m3"] - 1,
            "slope_center": result.get("slope_center"),
            "reference_slope_center": float(np.interp(0.0, x_ref, ref_line["slope"]))}


def consistency(names) -> dict:
    rows = {}
    for name in names:
        scene = load_scene(name)
        shell = run_scene(scene, None, rung="shell", nodes=80)
        coarse, fine = (run_sheet(scene, n) for n in (20, 40))
        peak, w20, w40 = (r["peak_deflection_m"] for r in (shell, coarse, fine))
        rows[name] = {"shell_N80_m": peak, "sheet_20_error": w20 / peak - 1, "sheet_40_error": w40 / peak - 1,
                      "richardson_error": (w40 + (w40 - w20) / 3) / peak - 1,
                      "shell_N80_twist_deg": shell["twist_center_deg"], "sheet_40_twist_deg": fine["twist_center_deg"]}
        print(f"{name:<34}{100 * rows[name]['sheet_40_error']:>+8.3f} %{100 * rows[name]['richardson_error']:>+8.3f} %",
              flush=True)
    return rows


def pull_in(name="circle-isotropic-matrix10-voltage", rings=(20, 40)) -> dict:
    """The critical field [V/m] where the field path stops: the 1D shell at N = 80, the sheet per rings."""
    scene = load_scene(name)
    out = {}
    for label, call in [("shell_N80", lambda: run_scene(scene, None, rung="shell", nodes=80))] + [
            (f"sheet_{n}", lambda n=n: run_sheet(scene, n)) for n in rings]:
        try:
            call()
            out[label] = None
        except LimitPointReached as limit:
            out[label] = limit.critical_load
    print("pull-in", {k: v and f"{v / 1e6:.4f} MV/m" for k, v in out.items()}, flush=True)
    return {"scene": name, "critical_field_V_per_m": out}


def transient(names=("circle-fiber12", "circle-matrix10")) -> dict:
    rows = {}
    for name in names:
        scene = load_scene(name, ["protocol.steady=false"])
        cpu = time.process_time()
        run = step_response(scene, DEFAULT_RESOLUTION["circle"])
        cpu = time.process_time() - cpu
        ref = json.loads((reference_dir() / f"{name}-transient.json").read_text())["data"]
        t, w = np.array(ref["time"]["t_s"]), np.array(ref["time"]["peak_deflection_m"])
        before, final = w[1], ref["final_relaxed_peak_deflection_m"]
        mine = (np.interp(t[2:], run["t_s"][2:], run["peak_m"][2:]) - run["w_before_m"]) / (run["w_final_m"] - run["w_before_m"])
        rows[name] = {key: run[key] for key in ("instant_fraction", "t63_s", "t90_s")}
        rows[name].update({f"reference_{key}": ref[key] for key in ("instant_fraction", "t63_s", "t90_s")})
        rows[name].update({"instant_fraction_error": run["instant_fraction"] / ref["instant_fraction"] - 1,
                           "normalized_max_difference": float(np.abs(mine - (w[2:] - before) / (final - before)).max()),
                           "steps": run["steps"], "cpu_s": cpu})
        print(name, {k: f"{v:.5g}" for k, v in rows[name].items() if isinstance(v, float)}, flush=True)
    return rows


def plate(rings=(10, 20, 40)) -> dict:
    """Mindlin's clamped circular plate at w/H ~ 1e-4: w0 = pR⁴/(64D)(1 + (16/3)(H/R)²), D = μH³/3."""
    pressure, mu, H, R = 1e-4, 1e4, 0.5e-3, 0.01
    exact = pressure * R**4 / (64 * mu * H**3 / 3) * (1 + 16 / 3 * (H / R) ** 2)
    errors = {}
    for n in rings:
        rung = SheetRung(SheetProblem.from_scene(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={pressure}"]), n))
        x, _, _ = newton(rung, np.zeros(rung.problem.size), 1.0, 0.0)
        centre = int(np.argmin(np.hypot(*rung.problem.mesh.nodes.T)))
        errors[str(n)] = rung.outputs(x)["u"][centre, 2] / exact - 1
    return errors


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--resolutions", type=int, nargs="+", default=[20, 40, 60], help="disc rings")
    parser.add_argument("--rect-resolutions", type=int, nargs="+", default=[12, 24, 36],
                        help="rectangle cells along the half-length")
    opts = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    run_sheet(load_scene("circle-passive"), 4)  # the element kernel compiled (or loaded) outside the timing
    rows = {}
    for name in opts.scenes:
        scene = load_scene(name)
        reference = json.loads((reference_dir() / f"{name}.json").read_text())["data"]
        half = scene.geometry.half_width_m if scene.geometry.shape == "rectangle" else scene.geometry.radius_m
        row = {"reference_peak_m": reference["peak_deflection_m"], "reference_wall_s": reference["wall_s"], "sheet": {}}
        default = DEFAULT_RESOLUTION[scene.geometry.shape]
        levels = sorted({*(opts.resolutions if scene.geometry.shape == "circle" else opts.rect_resolutions), default})
        for n in levels:
            wall, cpu = time.perf_counter(), time.process_time()
            result = run_sheet(scene, n)
            entry = {**compare(result, reference, half), "wall_s": time.perf_counter() - wall,
                     "cpu_s": time.process_time() - cpu, "size": result["size"]["count"],
                     "mesh": result["solver"]["mesh"], "peak_position_m": result["peak_position_m"],
                     "min_principal_stress_Pa": result["min_principal_stress_Pa"]}
            row["sheet"][str(n)] = entry
            print(f"{name:<26}{n:>4}{100 * entry['peak_error']:>+8.3f} %{100 * entry['centerline_max_deviation_of_peak']:>8.3f} %"
                  f"{100 * entry['line_peak_position_error_of_half_size']:>+8.3f} %{entry['cpu_s']:>8.1f} s", flush=True)
        row["default_resolution"] = str(default)
        if scene.fibers.architecture == "uniform" and all(z.region == "all" for z in scene.zones):
            averaged = run_scene(scene, None, rung="shell", nodes=80, orientation_average=True)
            row["shell_averaged_N80"] = compare(averaged, reference, half)
        rows[name] = row
    defaults = [row["sheet"][row["default_resolution"]] for row in rows.values()]
    summary = {key: max(abs(d[key]) for d in defaults) for key in
               ("peak_error", "centerline_max_deviation_of_peak", "line_peak_position_error_of_half_size")}
    summary["max_cpu_s"] = max(d["cpu_s"] for d in defaults)
    from record import write_record

    path = write_record("sheet", {"scenes": rows, "summary_at_default": summary, "load_average_before": load_before,
                                  "consistency": consistency(AXISYMMETRIC), "plate_errors": plate(), "pull_in": pull_in(), "transient": transient(),
                                  "goals": {"peak_error": 0.01, "centerline_max_deviation_of_peak": 0.02,
                                            "line_peak_position_error_of_half_size": 0.02}})
    print("max at the default resolution:", {k: f"{v:.4g}" for k, v in summary.items()})
    print("wrote", path)


if __name__ == "__main__":
    main()
