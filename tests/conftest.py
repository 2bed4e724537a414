"""The tests run against the installed `contractile`, never the source folders beside them.

`python -m pytest` puts the working directory first on sys.path. From the
repository's root that would import the source folder `contractile/`, which
lacks `contractile.fullfield`, `.reduced` and `.fmu` (pyproject.toml maps the
top-level folders there at install time), and would hide a packaging mistake.

`built_fmu` builds each FMU the tests ask for once per session, whichever file asks first.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

sys.path[:] = [entry for entry in sys.path if Path(entry or ".").resolve() != ROOT]

if importlib.util.find_spec("contractile") is None:
    raise ImportError("contractile is not installed: run the tests with the README's command, "
                      "python -m pip install \".[test]\" && python -m pytest -q")


@pytest.fixture(scope="session")
def built_fmu(tmp_path_factory):
    """build(scene, version, ...) once per session, whichever test file asks first: an FMU costs
    5-30 s to generate and compile, and several test files run the same ones.
    `overrides` are load_scene's (`key=value`)."""
    from contractile.fmu.build import build
    from contractile.scene import load_scene

    root, cache = tmp_path_factory.mktemp("fmus"), {}

    def get(scene: str, version: int = 2, rung: str = "membrane", nodes: int | None = None, families: int = 1,
            overrides: tuple[str, ...] = (), platforms: tuple[str, ...] | None = None) -> Path:
        key = (scene, version, rung, nodes, families, tuple(overrides), platforms)
        if key not in cache:
            cache[key] = build(load_scene(scene, list(overrides)), root / f"fmu{len(cache)}.fmu", version, nodes=nodes,
                               rung=rung, families=families, platforms=None if platforms is None else list(platforms))
        return cache[key]

    return get


def _names_its_source(item) -> bool:
    doc = getattr(getattr(item, "function", None), "__doc__", None) or ""
    return any(line.strip().startswith("Source:") for line in doc.splitlines())


def pytest_collection_modifyitems(config, items):
    """A `validation` test names its independent source in a `Source:` line of its docstring;
    one that does not is refused at collection, so `-m validation` lists only sourced tests."""
    unsourced = sorted({item.nodeid.split("[")[0] for item in items
                        if item.get_closest_marker("validation") and not _names_its_source(item)})
    if unsourced:
        raise pytest.UsageError("validation tests whose docstring names no 'Source:': " + ", ".join(unsourced))


@pytest.fixture(scope="session")
def scene():
    """The control tests' scene (tests/test_control*.py): contractile control demo's."""
    from contractile.control import demo

    return demo.demo_scene()


@pytest.fixture(scope="session")
def control_plant_fmu(tmp_path_factory):
    """The shell FMU of contractile control demo's scene, built once for every control test (about 20 s)."""
    from contractile.control import demo

    return demo.build_plant_fmu(demo.demo_scene(), tmp_path_factory.mktemp("control_plant"))
