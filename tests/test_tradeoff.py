"""`contractile tradeoff`: error against cost per model and resolution (contractile/tradeoff.py)."""

from __future__ import annotations

import json

import pytest

from contractile import cli, tradeoff
from contractile.tradeoff import Entry, mark_frontier


def test_the_frontier_holds_the_points_no_cheaper_point_beats():
    entries = [Entry("a", "1", 1.0, 0.1, 1.0, ""), Entry("b", "1", 1.0, 0.2, 2.0, ""),
               Entry("c", "1", 1.0, -0.05, 3.0, ""), Entry("d", "1", None, None, None, "", refused="no")]
    mark_frontier(entries)
    assert [e.frontier for e in entries] == [True, False, True, False]


@pytest.mark.slow
def test_a_scene_gets_its_table_data_and_plot(tmp_path, capsys):
    """The full field from the committed study, the rungs measured; the shell converges towards the solid."""
    assert cli.main(["tradeoff", "--scenes", "circle-isotropic-passive", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for suffix in (".json", ".md", ".png"):
        assert f"wrote {tmp_path / ('circle-isotropic-passive' + suffix)}" in printed
    data = json.loads((tmp_path / "circle-isotropic-passive.json").read_text())
    assert data["command"].startswith("contractile tradeoff --scenes circle-isotropic-passive")
    shells = [e for e in data["entries"] if e["model"] == "shell"]
    assert abs(shells[-1]["error"]) < abs(shells[0]["error"]) and abs(shells[-1]["error"]) < 0.005
    assert all(e["wall_s"] > 0 for e in data["entries"] if not e["refused"])
    assert any(e["frontier"] for e in data["entries"] if e["model"] == "fullfield")


def test_an_unknown_scene_is_refused_before_any_work(capsys):
    assert cli.main(["tradeoff", "--scenes", "circle-nope"]) == 2
    assert "unknown scene 'circle-nope'" in capsys.readouterr().err
    assert tradeoff.DEFAULT_SCENES
