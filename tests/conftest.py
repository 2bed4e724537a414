"""The tests run against the installed `contractile`, never the source folders beside them.

`python -m pytest` puts the working directory first on sys.path. From the
repository's root that would import the source folder `contractile/`, which
lacks `contractile.fullfield`, `.reduced` and `.fmu` (pyproject.toml maps the
top-level folders there at install time), and would hide a packaging mistake.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

sys.path[:] = [entry for entry in sys.path if Path(entry or ".").resolve() != ROOT]

if importlib.util.find_spec("contractile") is None:
    raise ImportError("contractile is not installed: run the tests with the README's command, "
                      "python -m pip install \".[test]\" && python -m pytest -q")
