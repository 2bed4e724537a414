"""The repository's scripts (examples, benchmarks), loaded by path: they are not part of the installed package."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str):
    """Import `ROOT/relative` as a module named after its file, with its folder on sys.path for its siblings."""
    path = ROOT / relative
    folder = str(path.parent)
    if folder not in sys.path:
        sys.path.append(folder)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
