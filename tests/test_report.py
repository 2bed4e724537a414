"""`contractile report`, the README's main job: the whole chain on the default scene (contractile/app/report.py)."""

from __future__ import annotations

import json

import pytest

from contractile.app import cli
from contractile.reference import reference_dir
from contractile.scene import DEFAULT_SCENE
from contractile.verification import all_checks

REFERENCE_DIR = reference_dir()


@pytest.mark.slow
def test_the_main_job_runs_the_chain_and_writes_its_report(tmp_path, capsys):
    assert cli.main(["report", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for step in ("1. material law self-check", "2. reduced model", "3. FMU built and simulated in fmpy",
                 "4. coarse full-field run"):
        assert step in printed
    assert f"report: {tmp_path / 'report.md'}" in printed
    assert {"report.md", "report.png", "report.json", "contractile_membrane.fmu"} <= {p.name for p in tmp_path.iterdir()}
    rows = {row[0]: row for row in json.loads((tmp_path / "report.json").read_text())["rows"]}
    reference = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}.json").read_text())["data"]["peak_deflection_m"]
    transient = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}-transient.json").read_text())["data"]["t90_s"]
    fmu = next(row for name, row in rows.items() if name.startswith("FMU"))
    reduced = next(row for name, row in rows.items() if name.startswith("reduced"))
    # the default build's documented accuracy on this scene (docs/fmu.md): peak within 1 %, t90 within 2 %
    assert fmu[2] == pytest.approx(reference, rel=0.01) and fmu[4] == pytest.approx(transient, rel=0.02)
    assert reduced[2] == pytest.approx(reference, rel=0.01)
    assert f"{100 * (fmu[2] / reference - 1):+.2f} %" == fmu[3]  # the table's error is this run's
    checks = len(all_checks())
    assert f"{checks} of {checks} closed-form checks passed" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("scene, words", [("circle-isotropic-passive", "no committed full-field reference with a time protocol"),
                                          ("circle-fiber12", "is not axisymmetric")])
def test_a_scene_the_report_cannot_cover_is_refused_before_any_work(scene, words, tmp_path, capsys):
    assert cli.main(["report", scene, "--out", str(tmp_path / "r")]) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
