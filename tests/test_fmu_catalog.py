"""`contractile fmu build --scene S` for the catalog scenes the FMU's rung can represent (the
axisymmetric ones, one of each structure the FMU's C bakes in: the others differ only in its
parameters), run as a user runs it: the installed command, from a folder outside the clone.
Where the committed reference holds no value of a quantity (a limit point instead of a peak, no
transient reference), the build's line says so in words instead of failing."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from contractile.reduced.native import structure_of
from contractile.scene import catalog_names, load_scene

AXISYMMETRIC = [name for name in catalog_names() if load_scene(name).is_axisymmetric]
VOLTAGE = "circle-isotropic-matrix10-voltage"  # its reference is a pull-in: no steady peak


def build(scene: str, folder: Path) -> subprocess.CompletedProcess:
    command = [str(Path(sys.executable).parent / "contractile"), "fmu", "build", "--scene", scene, "--out", "qs.fmu"]
    return subprocess.run(command, cwd=folder, capture_output=True, text=True)


def _each_quantity_is_measured_or_said_missing(line: str) -> None:
    for label in ("peak", "t90"):
        assert re.search(rf"{label} ([+-]\d+\.\d+ %|never reaches 90 %|not measured \([^)]+\))", line), (label, line)


def test_the_fmu_of_the_voltage_scene_builds_and_says_it_has_no_reference_peak(tmp_path):
    proc = build(VOLTAGE, tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert (tmp_path / "qs.fmu").is_file()
    assert "peak not measured (the full field meets a pull-in at" in proc.stdout, proc.stdout
    _each_quantity_is_measured_or_said_missing(proc.stdout)


def _one_per_structure() -> list[str]:
    """The first axisymmetric scene of each structure the FMU's C bakes in (reduced.native.structure_of):
    the others differ from it only in the FMU's parameters (geometry, material, loads, a spiral's angle)."""
    first = {}
    for name in AXISYMMETRIC:
        first.setdefault(structure_of(load_scene(name)), name)
    return [name for name in first.values() if name != VOLTAGE]


@pytest.mark.slow
@pytest.mark.parametrize("scene", _one_per_structure())
def test_the_fmu_builds_for_every_structure_of_the_axisymmetric_catalog(scene, tmp_path):
    proc = build(scene, tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert (tmp_path / "qs.fmu").is_file()
    _each_quantity_is_measured_or_said_missing(proc.stdout)

