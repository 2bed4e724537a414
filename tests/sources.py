"""The repository's scripts (examples, benchmarks), loaded by path: they are not part of the installed package."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str):
    """Import `ROOT/relative` as a module named after its file. Its folder is not put on
    sys.path: benchmarks/fullfield.py, reduced.py and fmu.py would shadow packages there."""
    path = ROOT / relative
    name = f"_script_{path.parent.name}_{path.stem}"  # registered (dataclasses look their module up), never shadowing
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
