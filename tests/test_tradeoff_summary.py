"""docs/tradeoff/summary.json, the ranges docs/tradeoff/README.md quotes, and rungs.json, docs/validation.md's rung
tables, are what the scene files beside them give."""

import json

from doc_figures import ROOT

from contractile.app.tradeoff import rungs
from contractile.app.tradeoff.summary import model_slug, resolution_slug, scene_files, summarize
from contractile.reference import reference_dir
from contractile.scene import load_scene

TRADEOFF = ROOT / "docs" / "tradeoff"


def test_the_committed_summary_is_the_scene_files_summary():
    committed = json.loads((TRADEOFF / "summary.json").read_text())
    assert committed == json.loads(json.dumps(summarize(scene_files(TRADEOFF))))


def test_a_range_is_the_smallest_and_largest_over_the_scenes():
    summary = summarize(scene_files(TRADEOFF))
    errors = [e["errors"]["peak_deflection_m"] for d in scene_files(TRADEOFF) for e in d["entries"]
              if e["model"] == "shell" and e["resolution"] == "N = 12" and e["protocol"] == "steady"
              and not e["refused"]]  # refused (zones, rectangles: the sheet's scenes) is not in the summary
    span = summary["steady"]["shell"]["N12"]["errors"]["peak_deflection_m"]
    assert len(errors) == len(span["scenes"]) >= 2
    assert (span["min"], span["max"]) == (min(errors), max(errors))
    sheet = summary["steady"]["sheet"]["24cells"]["errors"]["peak_deflection_m"]["scenes"]
    assert set(sheet) == {"rect-a", "rect-b", "rect-c"}  # the sheet's default on the rectangles


def test_slugs_have_no_spaces_and_keep_the_averaged_rungs_apart():
    assert model_slug("FMU (shell averaged, N = 12)") == "fmu-averaged"
    assert model_slug("shell (orientation average)") == "shell-averaged"
    assert model_slug("FMU (shell, N = 12)") == "fmu"
    assert [resolution_slug(r) for r in ("N = 12", "CS 100 ms", "axi-fine", "1 unknown")] == \
        ["N12", "CS100ms", "axi-fine", "1unknown"]


def test_the_committed_rung_tables_are_the_scene_files_and_cover_every_axisymmetric_reference_scene():
    """docs/tradeoff/rungs.json (docs/validation.md's rung tables) is what the scene files give, and has a
    row of each rung for every axisymmetric scene the reference holds a result of, on each of its protocols."""
    committed = json.loads((TRADEOFF / rungs.NAME).read_text())
    assert committed == json.loads(json.dumps(rungs.tables_data(scene_files(TRADEOFF))))
    manifest = json.loads((reference_dir() / "manifest.json").read_text())["entries"]
    wanted = sorted((e["scene"], e["protocol"]) for e in manifest
                    if e["kind"] == "result" and load_scene(e["scene"]).is_axisymmetric)
    for rung in rungs.RUNGS:
        assert sorted((r["scene"], r["protocol"]) for r in committed["rows"][rung]) == wanted, rung
        assert not [r for r in committed["rows"][rung] if "failed" in r], rung
        assert all(r["min_stress_Pa"] is not None for r in committed["rows"][rung] if r["protocol"] == "steady"), rung
