"""The sheet rung's FMU (issue 31): built for a non-axisymmetric scene by default, its inputs named
after the zones, its outputs the shape's, and the same promises as the axisymmetric FMU.

Its numbers are held against the compiled sheet (reduced/native_sheet.py: the same generated C
and integrator, another host), against the sheet rung in Python (reduced/sheet.py: the same
equations, another implementation, another integrator), and against fmpy's own Model Exchange
integration of it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from sources import load_script

from contractile.fmu.build import DEFAULT_SHEET_RESOLUTION, zig
from contractile.fmu.host import open_fmu
from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet_codegen import SHEET_OUTPUT_NAMES, sheet_inputs_of
from contractile.reduced.sheet_run import run_sheet
from contractile.reduced.sheet_transient import step_response
from contractile.scene import load_scene
from contractile.system import engine
from contractile.tolerances import tolerance

SCENE = "circle-zones-a"
RESOLUTION = DEFAULT_SHEET_RESOLUTION["circle"]
INPUTS = ["pressure", "x_lt_0_matrix_field", "x_lt_0_fiber_field", "x_gt_0_matrix_field", "x_gt_0_fiber_field"]
OUTPUTS = [*SHEET_OUTPUT_NAMES, "pullin_margin"]
VR_INPUT, VR_OUTPUT, VR_STATE = 1, 11, 1000


@pytest.fixture(scope="module")
def sheet_fmus(built_fmu):
    return {v: built_fmu(SCENE, v, rung="sheet") for v in (2, 3)}


def _sizes(unpacked) -> dict[str, int]:
    """The generated model's sizes, from the FMU's own sources/model_data.h."""
    text = (Path(unpacked) / "sources" / "model_data.h").read_text()
    return {name: int(value) for name, value in re.findall(r"^#define (CX_\w+) (\d+)$", text, re.M)}


def _start(fmu):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def _sine(k: int) -> float:
    """The loop's modulation of every zone's fields: 0 … 1 at 2 Hz."""
    return 0.5 + 0.5 * np.sin(2 * np.pi * 2 * k * 1e-3)


def _loop(fmu, steps: int, start: int = 0, base=None) -> list:
    """A host's loop at 1 ms: every zone's fields set every step, every output read."""
    base = sheet_inputs_of(load_scene(SCENE)) if base is None else base
    rows = []
    for k in range(start, start + steps):
        fmu.setReal(list(range(VR_INPUT + 1, VR_INPUT + len(INPUTS))), list(base[1:] * _sine(k)))
        fmu.doStep(k * 1e-3, 1e-3)
        rows.append(fmu.getReal(list(range(VR_OUTPUT, VR_OUTPUT + len(OUTPUTS)))))
    return rows


@pytest.mark.slow
def test_the_default_fmu_of_a_zoned_scene_is_the_sheets_with_an_input_per_zone_and_field(sheet_fmus, tmp_path):
    """`contractile fmu build --scene circle-zones-a` as a user runs it: the sheet rung, its inputs
    named after the zones, the shape's outputs, fmpy's validation clean for FMI 2 and 3."""
    out = tmp_path / "zones.fmu"
    proc = subprocess.run([sys.executable, "-m", "contractile.app.cli", "fmu", "build", "--scene", SCENE, "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"sheet rung, resolution {RESOLUTION}" in proc.stdout and "peak" in proc.stdout
    for path in (out, *sheet_fmus.values()):
        description = fmpy.read_model_description(str(path))
        names = {v.causality: [] for v in description.modelVariables}
        for v in description.modelVariables:
            names[v.causality].append(v.name)
        assert names["input"] == INPUTS and names["output"] == OUTPUTS
        assert validate_fmu(str(path)) == []


@pytest.mark.slow
@pytest.mark.consistency
def test_the_fmu_steps_as_the_compiled_sheet_does(sheet_fmus):
    """The FMU in fmpy and reduced/native_sheet.py's loop (cx_follow, the same C) on the same inputs:
    the same numbers to round-off (two builds of one source, other flags)."""
    scene = load_scene(SCENE)
    opened = open_fmu(sheet_fmus[2])
    _start(opened.slave)
    hosted = np.array(_loop(opened.slave, 400))
    opened.slave.terminate()
    opened.close()
    native = NativeSheet(scene, RESOLUTION, viscous=True)
    native.initialize()
    base = sheet_inputs_of(scene)
    times = np.arange(401) * 1e-3
    inputs = np.array([np.concatenate([base[:1], base[1:] * _sine(k)]) for k in range(401)])
    y, margin = native.follow(times, inputs)
    compiled = np.column_stack([y, margin])
    for j, name in enumerate(OUTPUTS):
        scale = np.abs(compiled[:, j]).max()
        assert np.abs(hosted[:, j] - compiled[:, j]).max() <= 1e-9 * scale + 1e-15, name


@pytest.mark.slow
@pytest.mark.consistency
def test_its_steady_state_and_step_response_are_the_python_sheets():
    """The compiled sheet with viscous states (the FMU's C) against reduced/sheet.py in Python:
    the relaxed steady peak, its position and the centre's slope to 1e-8 (one equilibrium, two
    implementations); the step response (TR-BDF2 with error control against backward Euler on a
    fixed schedule) to the integrators' difference: the instantaneous fraction within 1e-3, the
    viscous τ within 2 %."""
    scene = load_scene("circle-fiber12", ["protocol.steady=false"])
    native = NativeSheet(scene, RESOLUTION, viscous=True)
    native.steady()
    compiled = native.outputs()
    python = run_sheet(load_scene("circle-fiber12"), RESOLUTION)
    assert compiled["peak_deflection"] == pytest.approx(python["peak_deflection_m"], rel=1e-8)
    zones = load_scene(SCENE)
    native_zones = NativeSheet(zones, RESOLUTION, viscous=True)
    native_zones.steady()
    ours, theirs = native_zones.outputs(), run_sheet(zones, RESOLUTION)
    assert ours["peak_x"] == pytest.approx(theirs["peak_position_m"]["x"], abs=1e-9)
    assert ours["slope_center"] == pytest.approx(theirs["slope_center"], rel=1e-6)
    assert ours["volume"] == pytest.approx(theirs["volume_m3"], rel=1e-8)
    assert ours["min_principal_stress"] == pytest.approx(theirs["min_principal_stress_Pa"], rel=1e-6)
    fast, slow = native.step_response()["metrics"], step_response(scene, RESOLUTION)
    assert fast["instant_fraction"] == pytest.approx(slow["instant_fraction"], abs=1e-3)
    assert fast["viscous_tau_s"] == pytest.approx(slow["viscous_tau_s"], rel=0.02)


@pytest.mark.slow
@pytest.mark.consistency
@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_under_fmpys_integrator_follows_co_simulation(sheet_fmus, version):
    """fmpy's CVode on the FMU's Model Exchange interface (the rates of the q states) against its own
    Co-Simulation, on the scene's protocol held: within 1e-4 of the peak."""
    names = ["peak_deflection", "peak_x", "slope_center"]
    cs = fmpy.simulate_fmu(str(sheet_fmus[version]), fmi_type="CoSimulation", stop_time=1.0, output_interval=0.01,
                           output=names)
    me = fmpy.simulate_fmu(str(sheet_fmus[version]), fmi_type="ModelExchange", stop_time=1.0, output_interval=0.01,
                           output=names, relative_tolerance=1e-8)
    for name in names:
        scale = np.abs(cs[name]).max()
        assert np.abs(cs[name] - me[name]).max() <= 1e-4 * scale, name
    assert cs["peak_deflection"][-1] > cs["peak_deflection"][0]  # the viscous branch creeps: the dome rises


@pytest.mark.slow
def test_a_serialized_state_continues_bit_for_bit_in_another_instance(sheet_fmus):
    """Serialized, deserialized into a second instance that ran elsewhere, set there: every output
    equal to the bit at every step after; the state's size is bounded."""
    first, second = open_fmu(sheet_fmus[2]), open_fmu(sheet_fmus[2])
    _start(first.slave)
    _start(second.slave)
    _loop(first.slave, 120)
    _loop(second.slave, 30)
    state = first.slave.getFMUstate()
    blob = first.slave.serializeFMUstate(state)
    sizes = _sizes(first.unpacked)  # the state, the kept Jacobian's nonzeros among it; not the LU's fill
    assert len(blob) <= 8 * (6 * sizes["CX_NW"] + sizes["CX_NNZ"]) + 4096 < 8 * sizes["CX_SP_NNZ"], len(blob)
    copy = second.slave.deSerializeFMUstate(blob)
    second.slave.setFMUstate(copy)
    assert _loop(second.slave, 200, start=120) == _loop(first.slave, 200, start=120)
    for opened, saved in ((first, state), (second, copy)):
        opened.slave.freeFMUstate(saved)
        opened.slave.terminate()
        opened.close()


@pytest.mark.slow
def test_past_pull_in_a_step_is_discarded_and_the_state_kept(built_fmu):
    """The voltage scene on the sheet rung (nominal mode, no viscous states): a matrix field ramped
    past pull-in. The step that would cross it is refused with Discard, naming the instability, and
    the outputs read after it are those before it, to the bit; a shorter step goes on."""
    path = built_fmu("circle-isotropic-matrix10-voltage", 2, rung="sheet")
    opened = open_fmu(path, logging=True)
    fmu = opened.slave
    fmu.setReal([VR_INPUT + 1], [0.0])
    _start(fmu)
    t, field, step, discards = 0.0, 0.0, 1e6, 0
    while step >= 1e3 and field < 2e7:
        before = fmu.getReal(list(range(VR_OUTPUT, VR_OUTPUT + len(OUTPUTS))))
        fmu.setReal([VR_INPUT + 1], [field + step])
        try:
            fmu.doStep(t, 1e-3)
            t, field = t + 1e-3, field + step
        except FMICallException as refused:
            assert refused.status == 2  # fmi2Discard
            discards += 1
            fmu.setReal([VR_INPUT + 1], [field])
            assert fmu.getReal(list(range(VR_OUTPUT, VR_OUTPUT + len(OUTPUTS)))) == before
            assert fmu.getRealStatus(2) == pytest.approx(t)  # fmi2LastSuccessfulTime
            step /= 2
    assert discards > 0 and field < 2e7, "the ramp met no pull-in below 20 MV/m"
    assert 5e6 < field < 1.2e7
    fmu.terminate()
    opened.close()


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


def _wine() -> str | None:
    return shutil.which("wine64") or shutil.which("wine")


@pytest.mark.slow
@pytest.mark.skipif(_wine() is None, reason="wine is not installed (.ci/run installs Debian's wine64 where apt-get "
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
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "prefix"), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
    ran = subprocess.run([_wine(), str(exe), dll.name, guid, *protocol], capture_output=True, text=True, cwd=windows,
                         env=env, timeout=900)
    assert ran.returncode == 0, ran.stdout + ran.stderr[-3000:]
    here = subprocess.run([str(driver), str(linux_binary), guid, *protocol], capture_output=True, text=True, check=True)

    def outputs(out):
        values = dict(item.split("=") for item in out.split())
        return [float(values[f"y{i}"]) for i in range(len(OUTPUTS))]

    for name, on_windows, on_linux in zip(OUTPUTS, outputs(ran.stdout), outputs(here.stdout)):
        scale = abs(on_linux) if name != "peak_y" else 1e-3 * load_scene(SCENE).geometry.radius_m
        assert abs(on_windows - on_linux) <= 1e-12 * scale, (name, on_windows, on_linux)


@pytest.mark.regression
def test_the_default_resolution_is_the_coarsest_the_measurement_found_within_the_tolerance():
    """fmu/build.py's DEFAULT_SHEET_RESOLUTION against docs/data/fmu_sheet.json (benchmarks/fmu_sheet.py),
    which measured the sheet's peak on every catalog scene at each candidate resolution."""
    record = json.loads((Path(__file__).resolve().parents[1] / "docs" / "data" / "fmu_sheet.json").read_text())
    table = record["data"]["resolution"]
    assert table["coarsest_within"] == DEFAULT_SHEET_RESOLUTION
    assert table["tolerance"] == tolerance("fmu-sheet", "peak_deflection_m")
    for shape, n in DEFAULT_SHEET_RESOLUTION.items():
        errors = [row["peak_error"][str(n)] for row in table["scenes"].values() if row["shape"] == shape]
        assert errors and all(abs(e) <= table["tolerance"] for e in errors)
