"""Every example the README lists is run by a test: its file name appears in a test module that
runs it (a subprocess of the example, or its functions), so a new example without one fails here."""

from __future__ import annotations

import re

from doc_figures import ROOT


def listed_examples() -> list[str]:
    return sorted(set(re.findall(r"python (examples/[\w/]+\.py)", (ROOT / "README.md").read_text())))


def test_every_listed_example_is_run_by_a_test():
    tests = {p.name: p.read_text() for p in (ROOT / "tests").glob("test_*.py") if p.name != "test_examples_listed.py"}
    examples = listed_examples()
    assert len(examples) >= 6 and "examples/equibiaxial_pull_in.py" in examples
    missing = [e for e in examples if not any(e.rsplit("/", 1)[1] in text for text in tests.values())]
    assert missing == []
