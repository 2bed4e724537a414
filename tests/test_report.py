"""`contractile report`, the README's main job: the whole chain on the default scene (app/report.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from contractile.app import cli
from contractile.reduced.ladder import DEFAULT_RUNG
from contractile.reference import reference_dir
from contractile.scene import DEFAULT_SCENE
from contractile.tolerances import tolerance
from contractile.verification import all_checks

REFERENCE_DIR = reference_dir()


@pytest.mark.slow
def test_the_main_job_runs_the_chain_from_an_empty_folder_and_judges_each_line(tmp_path):
    """`contractile report` as a user runs it (the installed command), from a folder with nothing in it:
    the installed package finds its own reference. Each line is judged against its documented tolerance
    (contractile.tolerances), beside the reference's own uncertainty, and all meet it on the default
    scene: exit 0. The FMU is named after its rung (the default, shell)."""
    out = tmp_path / "report"
    proc = subprocess.run([str(Path(sys.executable).parent / "contractile"), "report", "--out", "report"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    printed = proc.stdout
    for step in ("1. material law self-check", "2. reduced model", "3. FMU built and simulated in fmpy",
                 "4. coarse full-field run", "5. against the committed full field"):
        assert step in printed
    assert f"report: {Path('report') / 'report.md'}" in printed
    assert {"report.md", "report.png", "report.json", f"contractile_{DEFAULT_RUNG}.fmu"} <= {p.name for p in out.iterdir()}
    assert DEFAULT_RUNG == "shell" and not (out / "contractile_membrane.fmu").exists()
    lines = json.loads((out / "report.json").read_text())["lines"]
    reference = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}.json").read_text())["data"]["peak_deflection_m"]
    fmu_peak = next(line for line in lines if line["model"].startswith("FMU") and line["quantity"] == "peak_deflection_m")
    assert fmu_peak["value"] / reference - 1 == pytest.approx(fmu_peak["error"], rel=1e-12)  # this run's error
    assert fmu_peak["tolerance"] == tolerance("fmu-default", "peak_deflection_m")
    judged = [line for line in lines if line["tolerance"] is not None]
    assert [line["meets"] for line in judged] == [True] * 8  # peak, response, instant, τ, t90; the FMU's peak, response, t90
    assert {line["quantity"] for line in judged} == {"peak_deflection_m", "response_distance", "instant_fraction",
                                                     "viscous_tau_s", "t90_s"}
    assert all(line["reference_uncertainty"] > 0 for line in lines if line["quantity"] in ("peak_deflection_m", "t90_s"))
    assert printed.count(": meets") == 8 and "not judged" in printed  # the coarse full field has no tolerance
    assert "poorly conditioned" not in printed  # 66 % instantaneous: t90 is well conditioned on the default scene
    checks = len(all_checks())
    assert f"{checks} of {checks} closed-form checks passed" in (out / "report.md").read_text()


def test_a_missed_tolerance_is_named_and_exits_1(tmp_path, capsys, monkeypatch):
    """The membrane rung on circumferential fibers relaxes 2x too fast (t90 −46 %, docs/validation.md):
    its t90 misses the documented 3 %, the line says so, and the command exits 1. The runs are the
    real chain's judging on stand-in runs (the whole chain costs a minute; the slow test above runs it)."""
    from contractile.app import report

    steady = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}.json").read_text())
    transient = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}-transient.json").read_text())
    peak, t90 = steady["data"]["peak_deflection_m"], transient["data"]["t90_s"]
    instant, tau = transient["data"]["instant_fraction"], 0.4044  # the reference's τ from its curve (accuracy.reference_time)
    membrane = {"peak_deflection_m": 1.156 * peak, "t90_s": 0.536 * t90, "instant_fraction": instant + 0.134,
                "viscous_tau_s": 0.897 * tau, "solver": {"rung": "membrane", "nodes": 80}}
    runs = {"selfcheck": (len(all_checks()), len(all_checks())),
            "reduced": {"steady": membrane, "time": membrane},
            "fmu": {"build": "membrane, 40 elements", "peak_deflection_m": 1.156 * peak, "t90_s": 0.536 * t90},
            "coarse": {"solver": {"mesh": "axi-coarse"}, "peak_deflection_m": peak}}
    lines = report.judged_lines({"steady": steady, "time": transient}, runs, "membrane", "membrane")
    missed = [line for line in lines if line["meets"] is False]
    t90_missed = [report.describe(line) for line in missed if line["quantity"] == "t90_s"]
    assert len(t90_missed) == 2 and all("-46.40 %" in line and "MISSES" in line for line in t90_missed)
    # the stand-ins carry no curve: a response that was due and not given misses too
    assert sorted(line["quantity"] for line in missed) == sorted(["response_distance", "instant_fraction", "viscous_tau_s",
                                                                  "t90_s", "response_distance", "t90_s"])
    assert all(line["meets"] is None for line in lines if line["quantity"] == "peak_deflection_m")  # no tolerance

    monkeypatch.setattr(report, "reduced_runs", lambda *a: runs["reduced"])
    monkeypatch.setattr(report, "fmu_run", lambda *a: {**runs["fmu"], "path": "m.fmu", "t_s": [0.0], "series_peak_m": [0.0]})
    monkeypatch.setattr(report, "coarse_fullfield", lambda *a: {**runs["coarse"], "centerline": steady["data"]["centerline"]})
    monkeypatch.setattr(report, "figure", lambda *a: None)
    assert cli.main(["report", "--rung", "membrane", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("misses its documented tolerance") == 6 and "reduced (membrane, N = 80) [IDAS] t90" in err


@pytest.mark.parametrize("scene, words", [("circle-isotropic-passive", "no committed full-field reference with a time protocol")])
def test_a_scene_the_report_cannot_cover_is_refused_before_any_work(scene, words, tmp_path, capsys):
    assert cli.main(["report", scene, "--out", str(tmp_path / "r")]) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_a_scene_only_the_sheet_models_is_reported_with_the_sheets_fmu_from_an_empty_folder(tmp_path):
    """circle-zones-a (two zones: no axisymmetric rung): the installed command judges the sheet rung's
    steady peak, centerline and peak position by the sheet's documented tolerances, and the sheet's
    FMU (built, named after its rung, its inputs held in fmpy) by the fmu-sheet tolerance, against the
    committed 3D reference: all meet, exit 0."""
    proc = subprocess.run([str(Path(sys.executable).parent / "contractile"), "report", "circle-zones-a", "--out", "r"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "3. FMU (the sheet rung) built and simulated in fmpy" in proc.stdout and "circle-zones-a" in proc.stdout
    out = tmp_path / "r"
    assert {p.name for p in out.iterdir()} == {"report.md", "report.png", "report.json", "contractile_sheet.fmu"}
    assert "contractile_sheet.fmu` (sheet, 8 rings)" in (out / "report.md").read_text()
    lines = json.loads((out / "report.json").read_text())["lines"]
    judged = [line for line in lines if line["tolerance"] is not None]
    assert [(line["quantity"], line["tolerance"], line["meets"]) for line in judged] == [
        (q, tolerance("sheet", q), True) for q in ("peak_deflection_m", "centerline_deviation", "peak_position_x")] + [
        ("peak_deflection_m", tolerance("fmu-sheet", "peak_deflection_m"), True)]
    assert judged[-1]["model"] == "FMU (sheet, 8 rings)"
    reference = json.loads((REFERENCE_DIR / "circle-zones-a.json").read_text())["data"]["peak_deflection_m"]
    assert judged[0]["value"] / reference - 1 == pytest.approx(judged[0]["error"], rel=1e-12)
    assert judged[0]["model"] == "reduced (sheet, 40 rings)"


def test_the_sheet_lines_miss_where_the_sheet_is_off(tmp_path, capsys, monkeypatch):
    """The sheet's judging on stand-in runs (the chain itself is the slow test above): a centerline 3 % of
    the peak above the reference's misses the 2 % and its peak 1 %, the peak's position does not move,
    and the command exits 1 naming both lines."""
    from contractile.app import report

    steady = json.loads((REFERENCE_DIR / "circle-zones-a.json").read_text())
    line = steady["data"]["centerline"]
    peak = steady["data"]["peak_deflection_m"]
    raised = {"x_m": line["x_m"], "w_m": [w + 0.03 * peak for w in line["w_m"]]}
    sheet = {"peak_deflection_m": 1.03 * peak, "centerline": raised, "solver": {"rung": "sheet", "nodes": 40}}
    monkeypatch.setattr(report, "reduced_runs", lambda *a, **k: {"steady": sheet})
    monkeypatch.setattr(report, "coarse_fullfield", lambda *a: {"solver": {"mesh": "coarse"}, "peak_deflection_m": peak,
                                                                 "centerline": line})
    monkeypatch.setattr(report, "sheet_fmu_run", lambda *a: {"path": "stand-in.fmu", "build": "sheet, 8 rings",
                                                               "held": True, "peak_deflection_m": peak})
    monkeypatch.setattr(report, "figure", lambda *a: None)
    assert cli.main(["report", "circle-zones-a", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("misses its documented tolerance") == 2
    assert "[steady] peak 2.9112 mm +3.00 %" in err and "centerline's largest deviation over the peak 0.0300" in err
    lines = json.loads((tmp_path / "report.json").read_text())["lines"]
    assert next(x for x in lines if x["quantity"] == "peak_position_x")["meets"] is True


def test_a_time_measures_reference_uncertainty_shows_its_mesh_study_beside_its_time_step_study():
    """A 3D transient reference's mesh study (reference_build.transient_mesh_study) is read beside its
    time-step study's estimate, and the report's line prints both; a reference without one prints the
    time-step study's alone."""
    from contractile.app import report

    data = {"time_study": {"t90_s": {"estimated_error": 1.3e-5}, "instant_fraction": {"estimated_error": 0.0}},
            "mesh_study": {"t90_s": {"estimated_error": 8e-3}, "viscous_tau_s": {"estimated_error": 2e-4}}}
    time_steps, mesh = report.time_uncertainties(data)
    assert time_steps == {"t90_s": 1.3e-5, "instant_fraction": 0.0, "viscous_tau_s": None}
    assert mesh == {"t90_s": 8e-3, "instant_fraction": None, "viscous_tau_s": 2e-4}
    line = report._line("reduced (shell, N = 40)", "IDAS", "t90_s", 0.057, 0.01, 0.0569, time_steps["t90_s"], None,
                        mesh_uncertainty=mesh["t90_s"])
    assert "reference ±0.0013 % (time steps), 0.8 % (mesh)" in report.describe(line)
    alone = report._line("reduced (shell, N = 40)", "IDAS", "t90_s", 0.057, 0.01, 0.0569, 1.3e-5, None)
    assert "reference ±0.0013 %)" in report.describe(alone)
