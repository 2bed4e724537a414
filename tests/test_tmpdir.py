"""A run leaves the system's temporary folder as it found it.

The user's commands run as a user runs them (the installed `contractile`, from a folder outside
the clone) with TMPDIR an empty folder, which must be empty afterwards: fmpy unpacks an FMU
into a fresh temporary folder and leaves it unless it is removed (contractile.fmu.host.open_fmu
removes its own on close, on a failed open and on an exception in its `with` block), and dask
leaves a dask-scratch-space there unless it is given one of ours (app/sweep.py: connect).
`contractile system run` has its own such test (tests/test_system.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from contractile.fmu.build import build_ode
from contractile.fmu.host import open_fmu
from contractile.system import supply

ROOT = Path(__file__).resolve().parents[1]
SWEEP = """
scene = "circle-spiral45-fiber12"
model = "reduced"
[options]
rung = "shell"
nodes = 6
[grid]
"fibers.angle_deg" = [0, 45]
"""


def _left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _run_as_a_user(tmp_path: Path, *args: str, command: list[str] | None = None):
    """The installed command (or `command`) in tmp_path/work with TMPDIR = tmp_path/tmp, empty before."""
    temp, work = tmp_path / "tmp", tmp_path / "work"
    temp.mkdir()
    work.mkdir(exist_ok=True)
    command = command or [str(Path(sys.executable).parent / "contractile"), *args]
    proc = subprocess.run(command, cwd=work, env={**os.environ, "TMPDIR": str(temp), "OMP_NUM_THREADS": "1"},
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc, work, _left(temp)


@pytest.mark.slow  # the whole chain on the default scene: 3-10 s warm, 30 s from a cold kernel cache
def test_contractile_report_leaves_the_temporary_folder_empty(tmp_path):
    proc, work, left = _run_as_a_user(tmp_path, "report", "--out", "report")
    assert (work / "report" / "report.md").exists(), proc.stdout
    assert left == []


@pytest.mark.slow  # builds its plant FMU and runs the loop: about 6 s
def test_contractile_control_demo_leaves_the_temporary_folder_empty(tmp_path):
    proc, work, left = _run_as_a_user(tmp_path, "control", "demo", "--duration", "1.5", "--plot", "demo.png")
    assert "RMS error over the run" in proc.stdout and (work / "demo.png").exists()
    assert left == []


@pytest.mark.slow  # a local dask cluster of one process and two cases: about 5 s
def test_contractile_sweep_leaves_the_temporary_folder_empty(tmp_path):
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "spec.toml").write_text(SWEEP)
    proc, work, left = _run_as_a_user(tmp_path, "sweep", "spec.toml", "--workers", "1", "--out", "sweep")
    assert "2 cases: 2 results" in proc.stdout, proc.stdout
    assert left == []  # no dask-scratch-space: the cluster's scratch was a folder of ours, removed


@pytest.mark.slow  # builds the plant FMU (about 20 s) unless this worker has it, then a 2.5 s loop
def test_the_fmu_control_example_leaves_the_temporary_folder_empty(tmp_path, control_plant_fmu):
    _, _, left = _run_as_a_user(tmp_path, command=[sys.executable, str(ROOT / "examples" / "control_fmu_fmpy.py"),
                                                   str(control_plant_fmu)])
    assert left == []


@pytest.fixture(scope="module")
def supply_fmu(tmp_path_factory) -> Path:
    """The smallest FMU we build: the supply's plain ODE (contractile.system.supply)."""
    theta = supply.default_theta(1e-5, supply.Restriction(1e-3, 0.5).conductance, 100.0)
    return build_ode(supply.generate(theta, [0.0, 200.0, 1.0]), tmp_path_factory.mktemp("supply") / "supply.fmu")


@pytest.fixture
def temp(tmp_path, monkeypatch) -> Path:
    """This process's temporary folder, an empty one of the test's."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def test_open_fmu_unpacks_into_a_folder_that_close_removes(supply_fmu, temp):
    opened = open_fmu(supply_fmu, instance="t")
    assert (Path(opened.unpacked) / "modelDescription.xml").exists() and Path(opened.unpacked).parent == temp
    opened.slave.setupExperiment(startTime=0.0)
    opened.slave.enterInitializationMode()
    opened.slave.exitInitializationMode()
    opened.slave.doStep(0.0, 1e-3)
    opened.slave.terminate()
    opened.close()
    assert _left(temp) == []


def test_an_exception_inside_the_with_block_still_removes_the_folder(supply_fmu, temp):
    with pytest.raises(RuntimeError, match="the host's own error"):
        with open_fmu(supply_fmu, instance="t", instantiate=False) as opened:
            assert Path(opened.unpacked).is_dir()
            raise RuntimeError("the host's own error")
    assert _left(temp) == []


def test_a_failed_open_removes_the_folder_before_it_raises(supply_fmu, temp, tmp_path):
    """An FMU whose binary is not a library: fmpy's load raises, nothing is left unpacked, and the
    working directory is where it was (fmpy changes into the binaries' folder and stays on a failure)."""
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(supply_fmu) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            target.writestr(item, b"not a library" if item.filename.startswith("binaries/") else source.read(item))
    here = os.getcwd()
    with pytest.raises(Exception, match="Failed to load shared library"):
        open_fmu(broken, instance="t")
    assert _left(temp) == [] and os.getcwd() == here


def test_a_folder_given_to_open_fmu_is_left_in_place(supply_fmu, temp, tmp_path):
    given = tmp_path / "unpacked"
    zipfile.ZipFile(supply_fmu).extractall(given)
    open_fmu(supply_fmu, instance="t", unpacked=str(given)).close()
    assert (given / "modelDescription.xml").exists() and _left(temp) == []
