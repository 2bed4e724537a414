"""The sheet rung's FMU in the hosts that share no code with fmpy: ecos, fmu-manipulation-toolbox's
container, the C driver under valgrind, and its win64 binary under wine (a file of their own, so
that the test run's workers share the sheet's slow tests: pytest -n, --dist loadfile)."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import fmpy
import numpy as np
import pytest
from sources import load_script
from sheet_fmu import INPUTS, OUTPUTS, SCENE
from under_wine import run_under_wine, wine

from contractile.fmu.build import zig
from contractile.reduced.sheet_codegen import sheet_inputs_of
from contractile.scene import load_scene
from contractile.system import engine


@pytest.fixture(scope="module")
def sheet_fmus(built_fmu):
    return {v: built_fmu(SCENE, v, rung="sheet") for v in (2, 3)}


def _driver(path, tmp_path, debug=False):
    return load_script("benchmarks/fmu_driver.py").compile_driver(path, tmp_path, debug)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (.ci/run installs it where "
                                                              "apt-get can)")
def test_no_memory_error_or_leak_under_valgrind(sheet_fmus, tmp_path):
    """The driver's long random call sequence (valid and invalid calls, rollbacks through serialized
    states, a second instance, resets) on the sheet's FMU, under valgrind."""
    driver, binary, guid = _driver(sheet_fmus[2], tmp_path, debug=True)
    proc = subprocess.run(["valgrind", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
                           "--error-exitcode=9", str(driver), str(binary), guid, "random", "300", "5"],
                          capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    assert "failures=0" in proc.stdout
    assert "ERROR SUMMARY: 0 errors" in proc.stderr and "All heap blocks were freed" in proc.stderr


@pytest.mark.slow
@pytest.mark.consistency
def test_ecos_and_fmus_container_give_fmpys_numbers(sheet_fmus, tmp_path):
    """Two importers that share no code with fmpy: ecos (the co-simulation engine of
    `contractile system run`) and fmu-manipulation-toolbox's container, each loading the binary and
    making every FMI call, at 1 ms steps and the scene's inputs held: fmpy's numbers to round-off in
    the median and within the tolerance (1e-6) at most (the container rounds communication points
    in the last bit, so the error control may take other sub-steps)."""
    names = ["peak_deflection", "peak_x", "volume", "slope_center"]
    direct = fmpy.simulate_fmu(str(sheet_fmus[2]), stop_time=0.5, output_interval=0.001, output=names)
    ecospy = engine._load_ecospy()
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("sheet", str(sheet_fmus[2]))
    rows = []
    with ecospy.EcosSimulation(structure=structure, step_size=1e-3) as sim:
        assert sim.init()
        for _ in range(500):
            sim.step(1)
            rows.append([sim.get_time()] + [sim.get_real(f"sheet::{n}") for n in names])
        sim.terminate()
    ecos = np.array(rows)
    at = np.searchsorted(direct["time"], ecos[:, 0] - 1e-9)
    for k, name in enumerate(names):
        relative = np.abs(ecos[:, k + 1] - direct[name][at]) / np.abs(direct[name]).max()
        assert np.median(relative) < 1e-10 and relative.max() < 1e-6, (name, np.median(relative), relative.max())
    tool = shutil.which("fmucontainer")
    assert tool, "fmucontainer missing: the test extras install it (python -m pip install '.[test]')"
    work = tmp_path / "container"
    work.mkdir()
    shutil.copy(sheet_fmus[2], work / "sheet.fmu")
    table = ["rule;from_fmu;from_port;to_fmu;to_port", "FMU;sheet.fmu;;;"]
    table += [f"INPUT;;{n};sheet.fmu;{n}" for n in INPUTS] + [f"OUTPUT;sheet.fmu;{n};;{n}" for n in names]
    (work / "wrapped.csv").write_text("\n".join(table) + "\n")
    subprocess.run([tool, "-fmu-directory", str(work), "-container", "wrapped.csv:0.001", "-no-auto-input",
                    "-no-auto-output", "-no-auto-link"], check=True, capture_output=True, timeout=600)
    start = dict(zip(INPUTS, sheet_inputs_of(load_scene(SCENE))))
    wrapped = fmpy.simulate_fmu(str(work / "wrapped.fmu"), stop_time=0.5, output_interval=0.01, output=names,
                                start_values=start)
    at = np.searchsorted(direct["time"], wrapped["time"] - 1e-9)
    for name in names:
        relative = np.abs(wrapped[name] - direct[name][at]) / np.abs(direct[name]).max()
        assert np.median(relative) < 1e-10 and relative.max() < 1e-6, (name, np.median(relative), relative.max())


@pytest.mark.slow
@pytest.mark.skipif(wine() is None, reason="wine is not installed (.ci/run installs Debian's wine64 where apt-get "
                                            "can): the win64 binary cannot be run here")
def test_the_windows_binary_runs_under_wine_with_the_linux_binarys_numbers(built_fmu, tmp_path):
    """The sheet's FMU with its win64 binary (zig): the driver's loop under wine, the fields' sine set
    every step, gives the linux64 binary's outputs to 1e-12."""
    path = built_fmu(SCENE, 2, rung="sheet", platforms=("linux64", "win64"))
    drivers = load_script("benchmarks/fmu_driver.py")
    driver, linux_binary, guid = drivers.compile_driver(path, tmp_path / "linux")
    windows = tmp_path / "windows"
    windows.mkdir()
    identifier = fmpy.read_model_description(str(path)).coSimulation.modelIdentifier
    dll = windows / f"{identifier}.dll"
    dll.write_bytes(zipfile.ZipFile(path).read(f"binaries/win64/{identifier}.dll"))
    exe = windows / "driver.exe"
    subprocess.run([*zig(), "-target", "x86_64-windows-gnu", "-O2", f"-I{tmp_path / 'linux' / 'fmu' / 'sources'}",
                    str(drivers.SOURCE), "-o", str(exe)], check=True, capture_output=True, cwd=windows)
    protocol = ["loop", "1e-3", "0.5", "1", "sine", "-1", "0.5", "0.5", str(len(INPUTS)), str(len(OUTPUTS))]
    ran = run_under_wine([str(exe), dll.name, guid, *protocol], tmp_path, windows, timeout=900)
    assert ran.returncode == 0, ran.stdout + ran.stderr[-3000:]
    here = subprocess.run([str(driver), str(linux_binary), guid, *protocol], capture_output=True, text=True, check=True)

    def outputs(out):
        values = dict(item.split("=") for item in out.split())
        return [float(values[f"y{i}"]) for i in range(len(OUTPUTS))]

    for name, on_windows, on_linux in zip(OUTPUTS, outputs(ran.stdout), outputs(here.stdout)):
        scale = abs(on_linux) if name != "peak_y" else 1e-3 * load_scene(SCENE).geometry.radius_m
        assert abs(on_windows - on_linux) <= 1e-12 * scale, (name, on_windows, on_linux)
