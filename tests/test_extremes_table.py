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
