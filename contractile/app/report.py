"""`contractile report`: the main job, the whole chain on one scene, and a one-page report of it.

    contractile report [SCENE] [--out runs/report]

1. the material law's self-check (closed-form homogeneous states);
2. the reduced model (the default rung, `contractile run --model reduced`): steady state and
   step response;
3. the FMU generated from it (`contractile fmu build`), simulated in fmpy through the same step
   (Co-Simulation at 1 ms, every output read);
4. both held against the committed full-field reference, steady and transient;
5. a coarse full-field run, to show that the solver works on this machine;
6. report.md and report.png in --out: the deflection profile (full field against reduced), the
   step response (FMU and reduced against the reference) and the trade row of this scene.

The scene must have a time protocol in the reference (one with a viscous fiber branch and a
field step: the default scene has); every step prints what it did and how long it took.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from contractile.reference import reference_dir
from contractile.results import write_file_atomic, write_json_atomic, to_json
from contractile.scene import load_scene

FMU_STEP_S = 1e-3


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
    from contractile.verification import all_checks

    checks = all_checks()
    for check in checks:
        if not check.passed:
            _say(f"  FAIL {check.name}: {check.value:.6g} (expected {check.expected:.6g})")
    return sum(c.passed for c in checks), len(checks)


def reduced_runs(scene_name: str) -> dict:
    from contractile.reduced.run import run_scene

    steady = load_scene(scene_name, ["protocol.steady=true"])
    step = load_scene(scene_name, ["protocol.steady=false"])
    return {"steady": run_scene(steady, None), "time": run_scene(step, None)}


def fmu_run(scene_name: str, out_dir: Path, workdir: Path) -> dict:
    """The default FMU through the scene's step in fmpy (CS, FMU_STEP_S): the peak against time and
    t63 / t90 at the first communication point past each fraction."""
    import fmpy

    from contractile.fmu.build import build
    from contractile.app.tradeoff.jobs import fmu, step_input

    scene = load_scene(scene_name, ["protocol.steady=false"])
    path = build(scene, out_dir / "contractile_membrane.fmu", 2)
    unpacked = fmpy.extract(str(path), str(workdir / "unpacked"))
    metrics = fmu(scene_name, unpacked, "CoSimulation", FMU_STEP_S)
    run = fmpy.simulate_fmu(unpacked, fmi_type="CoSimulation", input=step_input(scene), stop_time=scene.protocol.end_s,
                            step_size=FMU_STEP_S, output_interval=FMU_STEP_S, output=["peak_deflection"],
                            start_values={"fiber_field": 0.0, "matrix_field": 0.0})
    return {"path": str(path), "t_s": run["time"].tolist(), "series_peak_m": run["peak_deflection"].tolist(),
            **metrics["values"], "wall_s": metrics["wall_s"]}


def coarse_fullfield(scene_name: str) -> dict:
    from contractile.fullfield.run import run_scene

    scene = load_scene(scene_name, ["protocol.steady=true"])
    level = "axi-coarse" if scene.is_axisymmetric else "coarse"
    with tempfile.TemporaryDirectory() as out:
        return run_scene(scene, out, mesh=level)


def _error(value, truth) -> str:
    return "—" if value is None or truth is None or truth == 0 else f"{100 * (value / truth - 1):+.2f} %"


def trade_rows(reference: dict, runs: dict) -> list[tuple]:
    """(model, what, peak [mm], error, t90 [s], error, wall [s]) for this run's models and the reference."""
    ref, ref_t = reference["steady"]["data"], reference["time"]["data"]
    reduced, step, fmu, coarse = runs["reduced"]["steady"], runs["reduced"]["time"], runs["fmu"], runs["coarse"]
    rung = f"{reduced['solver']['rung']}, N = {reduced['solver']['nodes']}"
    return [
        ("full field (the reference)", reference["steady"]["level"], ref["peak_deflection_m"], "", ref_t["t90_s"], "",
         f"{ref['wall_s']:.3g} + {ref_t['wall_s']:.3g} (committed)"),
        ("full field, coarse", coarse["solver"]["mesh"], coarse["peak_deflection_m"],
         _error(coarse["peak_deflection_m"], ref["peak_deflection_m"]), None, "", f"{coarse['wall_s']:.3g}"),
        (f"reduced ({rung})", "steady + IDAS", reduced["peak_deflection_m"],
         _error(reduced["peak_deflection_m"], ref["peak_deflection_m"]), step["t90_s"], _error(step["t90_s"], ref_t["t90_s"]),
         f"{reduced['wall_s']:.3g} + {step['wall_s']:.3g}"),
        ("FMU (default build)", f"fmpy CS {1e3 * FMU_STEP_S:g} ms", fmu["peak_deflection_m"],
         _error(fmu["peak_deflection_m"], ref["peak_deflection_m"]), fmu["t90_s"], _error(fmu["t90_s"], ref_t["t90_s"]),
         f"{fmu['wall_s']:.3g}"),
    ]


def markdown(scene_name: str, reference: dict, runs: dict, walls: dict) -> str:
    passed, total = runs["selfcheck"]
    lines = [f"# contractile report: {scene_name}", "",
             f"Generated by `contractile report {scene_name}` on {time.strftime('%Y-%m-%d %H:%M')}; the whole chain in "
             f"{sum(walls.values()):.0f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in walls.items()) + ".", "",
             f"- Material law self-check: {passed} of {total} closed-form checks passed.",
             f"- FMU: `{runs['fmu']['path']}`, simulated in fmpy (Co-Simulation, {1e3 * FMU_STEP_S:g} ms steps).",
             f"- Reference: the committed full field, `reference/fullfield/{scene_name}.json` and its `-transient` file.",
             "", "![the deflection profile and the step response](report.png)", "",
             "## The trade on this scene", "",
             "| model | resolution | peak [mm] | error | t90 [s] | error | wall [s] |", "|---|---|---|---|---|---|---|"]
    for model, what, peak, error, t90, t90_error, wall in trade_rows(reference, runs):
        t90_cell = "—" if t90 is None else f"{t90:.4f}"
        lines.append(f"| {model} | {what} | {1e3 * peak:.4f} | {error} | {t90_cell} | {t90_error} | {wall} |")
    lines += ["", f"Every model and resolution on this scene: `docs/tradeoff/{scene_name}.md` (`contractile tradeoff`).", ""]
    return "\n".join(lines)


def figure(scene_name: str, reference: dict, runs: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref, ref_t = reference["steady"]["data"], reference["time"]["data"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.4))
    for label, data, style in (("full field (reference)", ref, "k-"), ("full field, coarse", runs["coarse"], "C2:"),
                               ("reduced", runs["reduced"]["steady"], "C0--")):
        line = data["centerline"]
        left.plot(1e3 * np.asarray(line["x_m"]), 1e3 * np.asarray(line["w_m"]), style,
                  label=label)
    left.set_xlabel("x along the centreline [mm]")
    left.set_ylabel("deflection w [mm]")
    left.set_title(f"{scene_name}: relaxed steady state")
    right.plot(ref_t["time"]["t_s"], 1e3 * np.asarray(ref_t["time"]["peak_deflection_m"]), "k-",
               label="full field (reference)")
    step = runs["reduced"]["time"]["time"]
    right.plot(step["t_s"], 1e3 * np.asarray(step["peak_deflection_m"]), "C0--", label="reduced (IDAS)")
    right.plot(runs["fmu"]["t_s"], 1e3 * np.asarray(runs["fmu"]["series_peak_m"]), "C1:",
               label=f"FMU in fmpy (CS {1e3 * FMU_STEP_S:g} ms)")
    right.set_xlabel("time [s]")
    right.set_ylabel("peak deflection [mm]")
    right.set_title("the field step and the viscous response")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    write_file_atomic(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)


def _reference(scene_name: str, folder: Path) -> dict:
    files = {"steady": folder / f"{scene_name}.json", "time": folder / f"{scene_name}-transient.json"}
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise ReportError(f"scene {scene_name!r} has no committed full-field reference with a time protocol "
                          f"(missing {', '.join(missing)}); the scenes that have one: circle-circumferential-fiber12, "
                          "circle-spiral45-fiber12")
    return {k: json.loads(p.read_text()) for k, p in files.items()}


def main(scene_name: str, out_dir: Path, reference_folder: Path | None = None) -> int:
    load_scene(scene_name)  # an unknown scene fails here, before any work
    reference = _reference(scene_name, reference_dir(reference_folder))
    if not load_scene(scene_name).is_axisymmetric:
        raise ReportError(f"scene {scene_name!r} is not axisymmetric: the reduced model and its FMU do not model it "
                          "(the report holds them against the full field)")
    out_dir = Path(out_dir)
    runs, walls = {}, {}
    _say(f"contractile report: {scene_name}")
    runs["selfcheck"], walls["self-check"] = _timed("1. material law self-check", selfcheck)
    runs["reduced"], walls["reduced"] = _timed("2. reduced model, steady state and step response",
                                               lambda: reduced_runs(scene_name))
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        runs["fmu"], walls["FMU"] = _timed("3. FMU built and simulated in fmpy",
                                           lambda: fmu_run(scene_name, out_dir, Path(tmp)))
    runs["coarse"], walls["coarse full field"] = _timed("4. coarse full-field run", lambda: coarse_fullfield(scene_name))
    rows = trade_rows(reference, runs)
    for model, what, peak, error, t90, t90_error, wall in rows:
        t90_text = "" if t90 is None else f", t90 {t90:.4f} s {t90_error}"
        _say(f"  {model} [{what}]: peak {1e3 * peak:.4f} mm {error}{t90_text}")
    figure(scene_name, reference, runs, out_dir / "report.png")
    write_file_atomic(out_dir / "report.md", lambda p: Path(p).write_text(markdown(scene_name, reference, runs, walls)))
    write_json_atomic(out_dir / "report.json", to_json({"scene": scene_name, "walls_s": walls, "rows": rows}))
    passed, total = runs["selfcheck"]
    _say(f"report: {out_dir / 'report.md'} (and report.png, report.json)")
    if passed < total:
        print(f"{total - passed} self-check(s) FAILED", file=sys.stderr)
        return 1
    return 0
