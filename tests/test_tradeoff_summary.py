"""docs/tradeoff/summary.json, the ranges docs/tradeoff/README.md quotes, is what the scene files beside it give."""

import json

from doc_figures import ROOT

from contractile.app.tradeoff.summary import model_slug, resolution_slug, scene_files, summarize

TRADEOFF = ROOT / "docs" / "tradeoff"


def test_the_committed_summary_is_the_scene_files_summary():
    committed = json.loads((TRADEOFF / "summary.json").read_text())
    assert committed == json.loads(json.dumps(summarize(scene_files(TRADEOFF))))


def test_a_range_is_the_smallest_and_largest_over_the_scenes():
    summary = summarize(scene_files(TRADEOFF))
    errors = [e["errors"]["peak_deflection_m"] for d in scene_files(TRADEOFF) for e in d["entries"]
              if e["model"] == "shell" and e["resolution"] == "N = 12" and e["protocol"] == "steady"]
    span = summary["steady"]["shell"]["N12"]["errors"]["peak_deflection_m"]
    assert len(errors) == len(span["scenes"]) >= 2
    assert (span["min"], span["max"]) == (min(errors), max(errors))


def test_slugs_have_no_spaces_and_keep_the_averaged_rungs_apart():
    assert model_slug("FMU (shell averaged, N = 12)") == "fmu-averaged"
    assert model_slug("shell (orientation average)") == "shell-averaged"
    assert model_slug("FMU (shell, N = 12)") == "fmu"
    assert [resolution_slug(r) for r in ("N = 12", "CS 100 ms", "axi-fine", "1 unknown")] == \
        ["N12", "CS100ms", "axi-fine", "1unknown"]
