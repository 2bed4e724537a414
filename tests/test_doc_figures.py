"""Every tagged figure in README.md and docs/ equals its committed data file (tests/doc_figures.py)."""

import json
import shutil

from doc_figures import ROOT, check, figures, write


def test_every_tagged_figure_equals_its_data_file():
    assert check() == []


def test_a_changed_data_file_fails_the_check(tmp_path):
    """Copy the docs and their data, change one figure's source, and see the check name it."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    tagged = [(doc, m) for doc in [tmp_path / "README.md", *sorted((tmp_path / "docs").rglob("*.md"))]
              for m in figures(doc.read_text()) if not m["format"].endswith("s")]  # a number, not a name
    assert tagged, "no tagged figure to test with"
    outside = {m["path"] for doc in [tmp_path / "README.md", *sorted((tmp_path / "docs").rglob("*.md"))]
               for m in figures(doc.read_text()) if not m["path"].startswith("docs/")}
    for path in outside:  # data files outside docs/, e.g. reference/fullfield/
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / path, tmp_path / path)
    doc, match = tagged[0]
    source = tmp_path / match["path"]
    data = json.loads(source.read_text())
    node, *parts = data, *match["key"].split("/")
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node[part]
    last = int(parts[-1]) if isinstance(node, list) else parts[-1]
    node[last] = node[last] * 1.5 + 1
    source.write_text(json.dumps(data))
    problems = check(tmp_path)
    assert problems and all(match["key"] in line for line in problems)
    assert write(tmp_path) == len(problems) and check(tmp_path) == []


def test_two_figures_on_one_line_are_two_figures():
    line = "from <!--fig d.json a .1f-->1.0<!--/fig--> to <!--fig d.json b 1e3*.0f-->2<!--/fig--> ms"
    found = [(m["key"], m["format"], m["value"]) for m in figures(line)]
    assert found == [("a", ".1f", "1.0"), ("b", "1e3*.0f", "2")]
