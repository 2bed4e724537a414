"""`contractile report`: the main job, the whole chain on one scene, and a one-page report of it.

    contractile report [SCENE] [--rung R] [--nodes N] [--reference DIR] [--out runs/report]

1. the material law's self-check (closed-form homogeneous states);
2. the reduced model (the default rung, `contractile run --model reduced`): steady state and
   step response;
3. the FMU generated from it (`contractile fmu build`), simulated in fmpy through the same step
   (Co-Simulation at 1 ms, every output read);
4. both judged against the committed full-field reference, steady and transient: each line
   against its documented tolerance (contractile.tolerances), beside the reference's own
   uncertainty; the command exits 1 when a line misses;
5. a coarse full-field run, to show that the solver works on this machine;
6. report.md and report.png in --out: the deflection profile (full field against reduced), the
   step response (FMU and reduced against the reference) and the judged lines.

The scene must have a time protocol in the reference (one with a viscous fiber branch and a
field step: the default scene has), unless the axisymmetric rungs cannot model it (zones, the
rectangles): then the reduced model is the sheet rung (reduced/sheet_run.py) at its default
resolution, and the FMU the sheet rung's at the FMU's (coarser) resolution; the sheet's steady
peak, its centerline and the centerline peak's position, and the FMU's relaxed peak, are judged
against the committed 3D reference (and the sheet's step response where the reference has a time
protocol). Every step prints
what it did and how long it took.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from contractile.app.accuracy import DIFFERENCES, reference_time, result_time_errors, time_errors
from contractile.app.tradeoff.jobs import fmu, step_input
from contractile.fmu.build import DEFAULT_NODES, FMUBuildError, build, check_build, default_nodes
from contractile.fullfield import run as fullfield_run
from contractile.quantities import centerline_deviation, line_peak_x
from contractile.reduced import run as reduced_run
from contractile.reduced.averaged import FAMILIES
from contractile.reduced.ladder import DEFAULT_RUNG
from contractile.reduced.run import SHEET_RUNG
from contractile.reference import reference_dir
from contractile.results import to_json, write_file_atomic, write_json_atomic
from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.tolerances import tolerance, within
from contractile.verification import all_checks

FMU_STEP_S = 1e-3
REDUCED_NODES = 80  # the reduced run's elements, as `contractile run --model reduced` takes them


class ReportError(ValueError):
    """The scene cannot be reported on (no committed reference for it, or no time protocol)."""


def _say(text: str) -> None:
    print(text, flush=True)


def _timed(label: str, call):
    start = time.perf_counter()
    out = call()
    wall = time.perf_counter() - start
    _say(f"  {label}: {wall:.1f} s")
    return out, wall


def selfcheck() -> tuple[int, int]:
    checks = all_checks()
    for check in checks:
        if not check.passed:
            _say(f"  FAIL {check.name}: {check.value:.6g} (expected {check.expected:.6g})")
    return sum(c.passed for c in checks), len(checks)


def families_of(scene_name: str) -> int:
    """Uniform fibers on the disc are not axisymmetric: the reduced model and its FMU average them over
    FAMILIES orientations (docs/reduced.md), as the trade does."""
    return FAMILIES if load_scene(scene_name).fibers.architecture == "uniform" else 1


def needs_sheet(scene) -> bool:
    """The axisymmetric rungs cannot model the scene, even averaged (zones, a rectangle): the sheet rung does."""
    averageable = scene.geometry.shape == "circle" and scene.fibers.architecture == "uniform" and \
        all(z.region == "all" for z in scene.zones)
    return not scene.is_axisymmetric and not averageable


def reduced_runs(scene_name: str, rung: str, nodes: int | None, with_time: bool = True) -> dict:
    """The steady state and (with_time) the step response; on the sheet rung (rung SHEET_RUNG) nodes is
    its resolution (None: its default) and there is no orientation average."""
    steady = load_scene(scene_name, ["protocol.steady=true"])
    step = load_scene(scene_name, ["protocol.steady=false"])
    average = rung != SHEET_RUNG and families_of(scene_name) > 1
    out = {"steady": reduced_run.run_scene(steady, None, rung=rung, nodes=nodes, orientation_average=average)}
    if with_time:
        out["time"] = reduced_run.run_scene(step, None, rung=rung, nodes=nodes, orientation_average=average)
    return out


def fmu_run(scene_name: str, out_dir: Path, workdir: Path, rung: str, nodes: int | None) -> dict:
    """The FMU of `rung` (nodes None: its default build) through the scene's step in fmpy (CS,
    FMU_STEP_S): the peak against time and t63 / t90 at the first communication point past each fraction."""
    import fmpy

    scene = load_scene(scene_name, ["protocol.steady=false"])
    path = build(scene, out_dir / f"contractile_{rung}.fmu", 2, nodes, rung, families_of(scene_name))  # named after its rung
    unpacked = fmpy.extract(str(path), str(workdir / "unpacked"))
    metrics = fmu(scene_name, unpacked, "CoSimulation", FMU_STEP_S)
    run = fmpy.simulate_fmu(unpacked, fmi_type="CoSimulation", input=step_input(scene), stop_time=scene.protocol.end_s,
                            step_size=FMU_STEP_S, output_interval=FMU_STEP_S, output=["peak_deflection"],
                            start_values={"fiber_field": 0.0, "matrix_field": 0.0})
    shape = "cap" if rung == "cap" else f"{rung}, {DEFAULT_NODES[rung] if nodes is None else nodes} elements"
    shape += ", orientation-averaged" if families_of(scene_name) > 1 else ""
    return {"path": str(path), "build": shape, "t_s": run["time"].tolist(), "series_peak_m": run["peak_deflection"].tolist(),
            **metrics["values"], "curve": metrics["curve"], "wall_s": metrics["wall_s"]}


def sheet_fmu_run(scene, out_dir: Path, workdir: Path) -> dict:
    """The sheet rung's FMU at its default resolution in fmpy (CS, FMU_STEP_S), the scene's inputs held
    from the start to the protocol's end: the viscous branch relaxes, and the last peak is the FMU's
    relaxed steady state."""
    import fmpy

    path = build(scene, out_dir / f"contractile_{SHEET_RUNG}.fmu", 2, None, SHEET_RUNG)  # named after its rung
    unpacked = fmpy.extract(str(path), str(workdir / "unpacked"))
    start = time.perf_counter()
    run = fmpy.simulate_fmu(unpacked, fmi_type="CoSimulation", stop_time=scene.protocol.end_s, step_size=FMU_STEP_S,
                            output_interval=FMU_STEP_S, output=["peak_deflection", "peak_x"])
    unit = "rings" if scene.geometry.shape == "circle" else "cells"
    return {"path": str(path), "build": f"sheet, {default_nodes(scene, SHEET_RUNG)} {unit}", "held": True,
            "t_s": run["time"].tolist(), "series_peak_m": run["peak_deflection"].tolist(),
            "peak_deflection_m": float(run["peak_deflection"][-1]), "wall_s": time.perf_counter() - start}


def coarse_fullfield(scene_name: str) -> dict:
    scene = load_scene(scene_name, ["protocol.steady=true"])
    level = "axi-coarse" if scene.is_axisymmetric else "coarse"
    with tempfile.TemporaryDirectory() as out:
        return fullfield_run.run_scene(scene, out, mesh=level)


def _percent(error: float | None) -> str:
    return "—" if error is None else f"{100 * error:+.2f} %"


def _line(model: str, resolution: str, quantity: str, value, error, truth, uncertainty, tolerance_of: str | None,
          poor: bool = False, mesh_uncertainty=None) -> dict:
    """One judged line: the value, its error against the reference (relative, or a difference of
    fractions: accuracy.DIFFERENCES), the documented tolerance (contractile.tolerances) and the
    reference's own uncertainty, and whether it meets it. poor: a t90 the reference's instantaneous
    fraction leaves poorly conditioned (quantities.poorly_conditioned), reported and not judged.
    mesh_uncertainty: a time measure's mesh-study estimate (the 3D references), beside `uncertainty`
    (its time-step study's)."""
    limit = None if poor or not tolerance_of else tolerance(tolerance_of, quantity)
    verdict = None if limit is None else within(tolerance_of, quantity, error)  # no value where one was due: misses
    return {"model": model, "resolution": resolution, "quantity": quantity, "value": value, "truth": truth,
            "error": error, "tolerance": limit, "reference_uncertainty": uncertainty,
            "reference_mesh_uncertainty": mesh_uncertainty, "meets": verdict, "poorly_conditioned": poor}


def _relative(value, truth):
    return None if value is None or truth in (None, 0) else value / truth - 1


def half_size(scene) -> float:
    """The radius, or the rectangle's half-width (what the peak's position is measured against)."""
    return scene.geometry.half_width_m if scene.geometry.shape == "rectangle" else scene.geometry.radius_m


def sheet_lines(reference: dict, runs: dict, scene) -> list[dict]:
    """The sheet rung's lines: its steady peak, its centerline's largest deviation from the reference's
    over |peak|, and its centerline peak's position (the parabola's vertex, both models alike) against
    the reference's over half_size; its step response where the reference has a time protocol."""
    ref = reference["steady"]
    u_peak = (ref.get("study") or {}).get("estimated_error")
    reduced, coarse = runs["reduced"]["steady"], runs["coarse"]
    name = f"reduced (sheet, {reduced['solver']['nodes']} {'rings' if scene.geometry.shape == 'circle' else 'cells'})"
    peak, line, mine = ref["data"]["peak_deflection_m"], ref["data"]["centerline"], reduced["centerline"]
    x_ref, x_mine = line_peak_x(line["x_m"], line["w_m"]), line_peak_x(mine["x_m"], mine["w_m"])
    deviation = centerline_deviation(mine["x_m"], mine["w_m"], line["x_m"], line["w_m"])
    lines = [
        _line("full field, coarse", coarse["solver"]["mesh"], "peak_deflection_m", coarse["peak_deflection_m"],
              _relative(coarse["peak_deflection_m"], peak), peak, u_peak, None),
        _line(name, "steady", "peak_deflection_m", reduced["peak_deflection_m"], _relative(reduced["peak_deflection_m"], peak),
              peak, u_peak, SHEET_RUNG),
        _line(name, "steady", "centerline_deviation", deviation, deviation, 0.0, None, SHEET_RUNG),
        _line(name, "steady", "peak_position_x", x_mine, (x_mine - x_ref) / half_size(scene), x_ref, None, SHEET_RUNG),
    ]
    if runs["fmu"] is not None:
        lines.append(_line(f"FMU ({runs['fmu']['build']})", "steady, inputs held", "peak_deflection_m",
                           runs["fmu"]["peak_deflection_m"], _relative(runs["fmu"]["peak_deflection_m"], peak), peak,
                           u_peak, "fmu-sheet"))
    if reference.get("time") is not None:
        lines += _time_lines(reference, runs["reduced"]["time"], name, "backward Euler", SHEET_RUNG)
    return lines


def _time_lines(reference: dict, step: dict, name: str, integrator: str, tolerance_of: str) -> list[dict]:
    """A reduced step response's lines: response distance, instantaneous fraction, viscous τ, t90."""
    truth = reference_time(reference["time"]["data"])
    u, u_mesh = time_uncertainties(reference["time"]["data"])
    errors = result_time_errors(step, truth) if step.get("time") else time_errors(truth, step, None)
    poor = bool(errors["t90_poorly_conditioned"])
    return [
        _line(name, integrator, "response_distance", errors["response_distance"], errors["response_distance"], 0.0, None,
              tolerance_of),
        _line(name, integrator, "instant_fraction", step.get("instant_fraction"), errors["instant_fraction"],
              truth["instant_fraction"], u["instant_fraction"], tolerance_of,
              mesh_uncertainty=u_mesh["instant_fraction"]),
        _line(name, integrator, "viscous_tau_s", step.get("viscous_tau_s"), errors["viscous_tau_s"],
              truth["viscous_tau_s"], u["viscous_tau_s"], tolerance_of,
              mesh_uncertainty=u_mesh["viscous_tau_s"]),
        _line(name, integrator, "t90_s", step["t90_s"], errors["t90_s"], truth["t90_s"], u["t90_s"], tolerance_of, poor,
              u_mesh["t90_s"]),
    ]


def time_uncertainties(data: dict) -> tuple[dict, dict]:
    """A transient reference's estimated errors of its time measures: the time-step study's and,
    where it has one (3D), the mesh study's."""
    time_study, mesh_study = data.get("time_study") or {}, data.get("mesh_study") or {}
    keys = ("t90_s", "instant_fraction", "viscous_tau_s")
    return ({q: (time_study.get(q) or {}).get("estimated_error") for q in keys},
            {q: (mesh_study.get(q) or {}).get("estimated_error") for q in keys})


def judged_lines(reference: dict, runs: dict, rung: str, fmu_tolerance: str | None) -> list[dict]:
    """The report's lines: each model's steady peak and its time response against the committed
    reference: the normalized response's largest distance, the instantaneous fraction, the viscous
    remainder's time constant (the reduced run) and t90 (judged only where well conditioned)."""
    ref = reference["steady"]
    u_peak = (ref.get("study") or {}).get("estimated_error")
    reduced, step, fmu, coarse = runs["reduced"]["steady"], runs["reduced"]["time"], runs["fmu"], runs["coarse"]
    name = f"reduced ({reduced['solver']['rung']}, N = {reduced['solver']['nodes']})"
    peak = ref["data"]["peak_deflection_m"]
    truth = reference_time(reference["time"]["data"])
    u, u_mesh = time_uncertainties(reference["time"]["data"])
    fmu_errors = time_errors(truth, fmu, fmu.get("curve"))
    poor = bool(fmu_errors["t90_poorly_conditioned"])
    fmu_name, fmu_res = f"FMU ({fmu['build']})", f"fmpy CS {1e3 * FMU_STEP_S:g} ms"
    return [
        _line("full field, coarse", coarse["solver"]["mesh"], "peak_deflection_m", coarse["peak_deflection_m"],
              _relative(coarse["peak_deflection_m"], peak), peak, u_peak, None),
        _line(name, "steady", "peak_deflection_m", reduced["peak_deflection_m"],
              _relative(reduced["peak_deflection_m"], peak), peak, u_peak, rung),
        *_time_lines(reference, step, name, "IDAS", rung),
        _line(fmu_name, fmu_res, "peak_deflection_m", fmu["peak_deflection_m"], _relative(fmu["peak_deflection_m"], peak),
              peak, u_peak, fmu_tolerance),
        _line(fmu_name, fmu_res, "response_distance", fmu_errors["response_distance"], fmu_errors["response_distance"],
              0.0, None, fmu_tolerance),
        _line(fmu_name, fmu_res, "t90_s", fmu["t90_s"], fmu_errors["t90_s"], truth["t90_s"], u["t90_s"], fmu_tolerance,
              poor, u_mesh["t90_s"]),
    ]


UNITS = {"peak_deflection_m": ("peak", 1e3, "mm", ".4f"), "t90_s": ("t90", 1.0, "s", ".4f"),
         "centerline_deviation": ("centerline's largest deviation over the peak", 1.0, "", ".4f"),
         "peak_position_x": ("centerline peak's x (error: of the half-size)", 1e3, "mm", ".3f"),
         "viscous_tau_s": ("viscous τ", 1.0, "s", ".4f"), "instant_fraction": ("instantaneous fraction", 1.0, "", ".4f"),
         "response_distance": ("response distance", 1.0, "", ".4f")}


def _error_text(line: dict) -> str:
    if line["quantity"] in ("response_distance", "centerline_deviation"):
        return "—" if line["error"] is None else "(itself a difference)"
    if line["error"] is None:
        return "—"
    return f"{line['error']:+.4f}" if line["quantity"] in DIFFERENCES else _percent(line["error"])


def _tolerance_text(line: dict, missing: str) -> str:
    if line["tolerance"] is None:
        return missing
    return f"{line['tolerance']:g}" if line["quantity"] in DIFFERENCES else f"{100 * line['tolerance']:g} %"


def _value_text(line: dict) -> str:
    label, scale, unit, fmt = UNITS[line["quantity"]]
    return "—" if line["value"] is None else f"{scale * line['value']:{fmt}}" + (f" {unit}" if unit else "")


def _verdict(line: dict, missed: str) -> str:
    if line.get("poorly_conditioned"):
        return "poorly conditioned: reported, not judged"
    return {True: "meets", False: missed, None: "not judged"}[line["meets"]]


def _uncertainty_text(line: dict) -> str:
    """The reference's estimated error of a line's quantity: a time measure's time-step study's and,
    where the reference has one, its mesh study's beside it."""
    text = f"{100 * line['reference_uncertainty']:.2g} %"
    if line.get("reference_mesh_uncertainty") is None:
        return text
    return f"{text} (time steps), {100 * line['reference_mesh_uncertainty']:.2g} % (mesh)"


def describe(line: dict) -> str:
    """A line as the report prints it: value, error, tolerance, the reference's uncertainty, verdict."""
    label = UNITS[line["quantity"]][0]
    tol = _tolerance_text(line, "no documented tolerance")
    tol = tol if line["tolerance"] is None else f"tolerance {tol}"
    unc = "" if line["reference_uncertainty"] is None else f", reference ±{_uncertainty_text(line)}"
    return (f"{line['model']} [{line['resolution']}] {label} {_value_text(line)} {_error_text(line)} ({tol}{unc}): "
            f"{_verdict(line, 'MISSES')}")


def markdown(scene_name: str, reference: dict, runs: dict, walls: dict, lines: list[dict]) -> str:
    passed, total = runs["selfcheck"]
    ref, ref_t = reference["steady"], reference.get("time")
    if runs["fmu"].get("held"):
        fmu = (f"- FMU: `{runs['fmu']['path']}` ({runs['fmu']['build']}), simulated in fmpy (Co-Simulation, "
               f"{1e3 * FMU_STEP_S:g} ms steps), the scene's inputs held to the protocol's end: its relaxed steady state.")
    else:
        fmu = f"- FMU: `{runs['fmu']['path']}`, simulated in fmpy (Co-Simulation, {1e3 * FMU_STEP_S:g} ms steps)."
    if ref_t is None:
        ref_text = (f"- Reference: the committed full field at `{ref['level']}` (steady; the reference has no time protocol "
                    f"for this scene), peak {1e3 * ref['data']['peak_deflection_m']:.4f} mm.")
    else:
        ref_text = (f"- Reference: the committed full field at `{ref['level']}` (steady) and `{ref_t['level']}` (step response), "
                    f"peak {1e3 * ref['data']['peak_deflection_m']:.4f} mm, t90 {ref_t['data']['t90_s']:.4f} s, "
                    f"instantaneous fraction {ref_t['data']['instant_fraction']:.4f}, "
                    f"viscous τ {reference_time(ref_t['data'])['viscous_tau_s']:.4f} s.")
    out = [f"# contractile report: {scene_name}", "",
           f"Generated by `contractile report {scene_name}` on {time.strftime('%Y-%m-%d %H:%M')}; the whole chain in "
           f"{sum(walls.values()):.0f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in walls.items()) + ".", "",
           f"- Material law self-check: {passed} of {total} closed-form checks passed.", fmu, ref_text,
           "", "![the deflection profile and the step response](report.png)", "",
           "## Against the reference, and the documented tolerances", "",
           "Each line's tolerance is the documented one (docs/validation.md); the reference's own uncertainty is its "
           "mesh study's estimate (peak) or its time-step study's (the time measures; beside it the 3D references' mesh study's). The time response is judged by "
           "the normalized response's largest distance from the reference's, the instantaneous fraction (both "
           "differences of fractions of the step's change) and the viscous remainder's time constant; t90 is judged "
           "only where the reference's instantaneous fraction leaves it well conditioned (docs/theory.md §7). A line "
           "that misses makes the command exit 1.", "",
           "| model | resolution | quantity | value | error | tolerance | reference uncertainty | verdict |",
           "|---|---|---|---|---|---|---|---|"]
    for line in lines:
        unc = "—" if line["reference_uncertainty"] is None else _uncertainty_text(line)
        out.append(f"| {line['model']} | {line['resolution']} | {UNITS[line['quantity']][0]} | {_value_text(line)} | "
                   f"{_error_text(line)} | {_tolerance_text(line, '—')} | {unc} | {_verdict(line, '**misses**')} |")
    out += ["", f"Every model and resolution on this scene: `docs/tradeoff/{scene_name}.md` (`contractile tradeoff`).", ""]
    return "\n".join(out)


def figure(scene_name: str, reference: dict, runs: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = reference["steady"]["data"]
    timed = reference.get("time") is not None
    fig, axes = plt.subplots(1, 2 if timed else 1, figsize=(12 if timed else 6.4, 4.4), squeeze=False)
    left = axes[0, 0]
    for label, data, style in (("full field (reference)", ref, "k-"), ("full field, coarse", runs["coarse"], "C2:"),
                               ("reduced", runs["reduced"]["steady"], "C0--")):
        line = data["centerline"]
        left.plot(1e3 * np.asarray(line["x_m"]), 1e3 * np.asarray(line["w_m"]), style,
                  label=label)
    left.set_xlabel("x along the centreline [mm]")
    left.set_ylabel("deflection w [mm]")
    left.set_title(f"{scene_name}: relaxed steady state")
    if timed:
        _step_panel(axes[0, 1], reference, runs)
    for ax in axes[0]:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    write_file_atomic(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)


def _step_panel(right, reference: dict, runs: dict) -> None:
    """The step response: the reference, the reduced run and the FMU (where built)."""
    ref_t = reference["time"]["data"]
    right.plot(ref_t["time"]["t_s"], 1e3 * np.asarray(ref_t["time"]["peak_deflection_m"]), "k-",
               label="full field (reference)")
    step = runs["reduced"]["time"]["time"]
    right.plot(step["t_s"], 1e3 * np.asarray(step["peak_deflection_m"]), "C0--", label="reduced")
    if not runs["fmu"].get("held"):
        right.plot(runs["fmu"]["t_s"], 1e3 * np.asarray(runs["fmu"]["series_peak_m"]), "C1:",
                   label=f"FMU in fmpy (CS {1e3 * FMU_STEP_S:g} ms)")
    right.set_xlabel("time [s]")
    right.set_ylabel("peak deflection [mm]")
    right.set_title("the field step and the viscous response")


def _reference(scene_name: str, folder: Path, time_required: bool = True) -> dict:
    """The committed steady and time references; without time_required (the sheet rung) the time one
    where there is one (None otherwise)."""
    files = {"steady": folder / f"{scene_name}.json", "time": folder / f"{scene_name}-transient.json"}
    if not time_required and files["steady"].is_file() and not files["time"].is_file():
        return {"steady": json.loads(files["steady"].read_text()), "time": None}
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise ReportError(f"scene {scene_name!r} has no committed full-field reference with a time protocol "
                          f"(missing {', '.join(missing)}); the scenes that have one: circle-circumferential-fiber12, "
                          "circle-spiral45-fiber12")
    return {k: json.loads(p.read_text()) for k, p in files.items()}


def main(scene_name: str, out_dir: Path, reference_folder: Path | None = None, rung: str = DEFAULT_RUNG,
         nodes: int | None = None) -> int:
    """Run the chain, write the report, print each judged line; 1 when a self-check fails or a line
    misses its documented tolerance, else 0."""
    scene = load_scene(scene_name)  # an unknown scene fails here, before any work
    sheet = rung == SHEET_RUNG or needs_sheet(scene)
    reference = _reference(scene_name, reference_dir(reference_folder), time_required=not sheet)
    if sheet:
        return _sheet_report(scene, reference, Path(out_dir), nodes)
    try:
        check_build(scene, rung, nodes, families_of(scene_name))  # the report's FMU: its rung, elements and scene
    except FMUBuildError as err:
        raise ReportError(str(err)) from None
    out_dir = Path(out_dir)
    reduced_nodes = nodes or REDUCED_NODES
    default_build = nodes is None and rung == DEFAULT_RUNG
    fmu_tolerance = ("fmu-default" if default_build and scene_name == DEFAULT_SCENE else rung)
    runs, walls = {}, {}
    _say(f"contractile report: {scene_name}")
    runs["selfcheck"], walls["self-check"] = _timed("1. material law self-check", selfcheck)
    runs["reduced"], walls["reduced"] = _timed("2. reduced model, steady state and step response",
                                               lambda: reduced_runs(scene_name, rung, reduced_nodes))
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        runs["fmu"], walls["FMU"] = _timed("3. FMU built and simulated in fmpy",
                                           lambda: fmu_run(scene_name, out_dir, Path(tmp), rung, nodes))
    runs["coarse"], walls["coarse full field"] = _timed("4. coarse full-field run", lambda: coarse_fullfield(scene_name))
    lines = judged_lines(reference, runs, rung, fmu_tolerance)
    _say("5. against the committed full field:")
    for line in lines:
        _say(f"  {describe(line)}")
    return _finish(scene_name, reference, runs, walls, lines, out_dir)


def _sheet_report(scene, reference: dict, out_dir: Path, nodes: int | None) -> int:
    """The chain on a scene only the sheet rung models: self-check, the sheet's steady state (and step
    response where the reference has one), its FMU at the FMU's resolution (inputs held: its relaxed
    steady state), a coarse full field; judged."""
    runs, walls = {}, {}
    _say(f"contractile report: {scene.name}")
    runs["selfcheck"], walls["self-check"] = _timed("1. material law self-check", selfcheck)
    timed = reference["time"] is not None
    runs["reduced"], walls["reduced"] = _timed(
        "2. reduced model (the sheet rung), steady state" + (" and step response" if timed else ""),
        lambda: reduced_runs(scene.name, SHEET_RUNG, nodes, with_time=timed))
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        runs["fmu"], walls["FMU"] = _timed("3. FMU (the sheet rung) built and simulated in fmpy, inputs held",
                                           lambda: sheet_fmu_run(scene, out_dir, Path(tmp)))
    runs["coarse"], walls["coarse full field"] = _timed("4. coarse full-field run", lambda: coarse_fullfield(scene.name))
    lines = sheet_lines(reference, runs, scene)
    _say("5. against the committed full field:")
    for line in lines:
        _say(f"  {describe(line)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    return _finish(scene.name, reference, runs, walls, lines, out_dir)


def _finish(scene_name: str, reference: dict, runs: dict, walls: dict, lines: list[dict], out_dir: Path) -> int:
    """report.png, report.md and report.json; 1 when a self-check failed or a line missed."""
    figure(scene_name, reference, runs, out_dir / "report.png")
    write_file_atomic(out_dir / "report.md", lambda p: Path(p).write_text(markdown(scene_name, reference, runs, walls, lines)))
    write_json_atomic(out_dir / "report.json", to_json({"scene": scene_name, "walls_s": walls, "lines": lines}))
    passed, total = runs["selfcheck"]
    _say(f"report: {out_dir / 'report.md'} (and report.png, report.json)")
    missed = [line for line in lines if line["meets"] is False]
    if passed < total:
        print(f"{total - passed} self-check(s) FAILED", file=sys.stderr)
    for line in missed:
        print(f"contractile report: misses its documented tolerance: {describe(line)}", file=sys.stderr)
    return 1 if passed < total or missed else 0
