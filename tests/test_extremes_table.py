"""docs/validation.md's extremes table is what docs/data/extremes.json says (benchmarks/extremes.py
writes both; `--markdown docs/validation.md --from-record` rewrites the table from the file)."""

import json

from doc_figures import ROOT
from sources import load_script

extremes = load_script("benchmarks/extremes.py")


def test_the_table_is_the_committed_records():
    record = json.loads((ROOT / "docs" / "data" / f"{extremes.RECORD}.json").read_text())
    text = (ROOT / "docs" / "validation.md").read_text()
    table = text[text.index(extremes.BEGIN):text.index(extremes.END) + len(extremes.END)]
    assert table == extremes.markdown(record)


def test_the_record_holds_every_corner_and_the_machine():
    record = json.loads((ROOT / "docs" / "data" / f"{extremes.RECORD}.json").read_text())
    assert [(c["model"], c["input"]) for c in record["data"]["corners"]] == \
        [(c.model, c.input) for c in extremes.corners()]
    assert record["machine"]["cores"] and record["machine"]["load_average_1min"] is not None


def test_every_recorded_corner_that_broke_its_bound_or_its_expectation_is_recorded_failed():
    """The record's flags agree with its own figures: passed only where the corner ended as expected
    and its wall time kept its bound."""
    record = json.loads((ROOT / "docs" / "data" / f"{extremes.RECORD}.json").read_text())
    wrong = [(c["model"], c["input"], c["wall_s"], c["bound_s"]) for c in record["data"]["corners"]
             if c["passed"] and (c["wall_s"] > c["bound_s"] or c["status"] != c["expect"])]
    assert wrong == []


def test_an_outcome_over_its_bound_fails_whatever_its_answer():
    held = dict(status="converged", check="held", answered=True, bound_s=20.0)
    assert extremes.Outcome(wall_s=19.9, **held).passed
    assert not extremes.Outcome(wall_s=20.1, **held).passed
    assert not extremes.Outcome(wall_s=1.0, **{**held, "answered": False}).passed
    corner = extremes.Corner("cap", "slow", "converged", lambda model: (extremes.Run("converged", wall_s=25.0), "held", True))
    outcome = corner.run()
    assert outcome.answered and not outcome.passed and extremes.record_data([(corner, outcome)])["corners"][0]["passed"] is False
