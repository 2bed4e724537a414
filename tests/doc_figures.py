"""Measured figures in README.md and docs/ are tied to the committed data file that holds them.

A figure is written in the Markdown as

    <!--fig PATH KEY FORMAT-->VALUE<!--/fig-->

PATH is a JSON file relative to the repository's root, KEY a path into it with
`/` between the keys (list items by index), FORMAT a Python format spec with an
optional scale in front (`1e3*.1f` shows seconds as milliseconds). The comments
do not render, so the reader sees VALUE. `check()` lists every figure whose
text differs from its file; `python tests/doc_figures.py --write` rewrites the
text from the files.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURE = re.compile(r"<!--fig (?P<path>\S+) (?P<key>\S+) (?P<format>\S+?)-->(?P<value>.*?)<!--/fig-->")


def documents(root: Path = ROOT) -> list[Path]:
    """README.md and every Markdown file under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def lookup(data, key: str):
    """Follow KEY (`a/b/0/c`) into loaded JSON; a missing key raises KeyError naming it."""
    node = data
    for part in key.split("/"):
        if isinstance(node, list):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(f"{key!r}: no {part!r}")
    return node


def render(value, fmt: str) -> str:
    """VALUE as the text shows it: FORMAT is `[scale*]spec`."""
    scale, _, spec = fmt.rpartition("*")
    if scale:
        value = float(value) * float(scale)
    return format(value, spec)


def figures(text: str):
    """Each tagged figure of a document: (match, path, key, format, value)."""
    for match in FIGURE.finditer(text):
        yield match


def expected(match: re.Match, root: Path, cache: dict) -> str:
    """What the data file says the figure must read."""
    path = root / match["path"]
    if path not in cache:
        cache[path] = json.loads(path.read_text())
    return render(lookup(cache[path], match["key"]), match["format"])


def check(root: Path = ROOT) -> list[str]:
    """One line per figure whose text differs from its data file, or whose file or key is missing."""
    problems, cache = [], {}
    for doc in documents(root):
        text = doc.read_text()
        for match in figures(text):
            line = text.count("\n", 0, match.start()) + 1
            where = f"{doc.relative_to(root)}:{line}"
            try:
                want = expected(match, root, cache)
            except (OSError, KeyError, IndexError, ValueError, TypeError) as err:
                problems.append(f"{where}: {match['path']} {match['key']}: {err}")
                continue
            if want != match["value"]:
                problems.append(f"{where}: reads {match['value']!r}, {match['path']} {match['key']} gives {want!r}")
    return problems


def write(root: Path = ROOT) -> int:
    """Rewrite every tagged figure from its file; the number of figures changed."""
    changed, cache = 0, {}
    for doc in documents(root):
        text = doc.read_text()

        def replace(match):
            nonlocal changed
            want = expected(match, root, cache)
            changed += want != match["value"]
            return f"<!--fig {match['path']} {match['key']} {match['format']}-->{want}<!--/fig-->"

        new = FIGURE.sub(replace, text)
        if new != text:
            doc.write_text(new)
    return changed


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        print(f"{write()} figures rewritten")
    else:
        problems = check()
        print("\n".join(problems) or "every figure equals its data file")
        sys.exit(1 if problems else 0)
