"""The sheet rung's FMU (issue 31): built for a non-axisymmetric scene by default, its inputs named
after the zones, its outputs the shape's, and the same promises as the axisymmetric FMU.

Its numbers are held against the compiled sheet (reduced/native_sheet.py: the same generated C
and integrator, another host), against the sheet rung in Python (reduced/sheet.py: the same
equations, another implementation, another integrator), and against fmpy's own Model Exchange
integration of it.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from sheet_fmu import INPUTS, OUTPUTS, SCENE

from contractile.csource import generate_c
from contractile.fmu.build import DEFAULT_SHEET_RESOLUTION
from contractile.fmu.host import open_fmu
from contractile.reduced.native_sheet import NativeSheet
from contractile.kernels import c_compiler
from contractile.reduced.sheet import element_symbols, energy_and_load
from contractile.reduced.sheet_pairs import pair_maps
from contractile.reduced.sheet_codegen import generate_sheet, sheet_inputs_of
from contractile.reduced.sheet_run import run_sheet
from contractile.reduced.sheet_transient import step_response
from contractile.scene import load_scene
from contractile.tolerances import tolerance

RESOLUTION = DEFAULT_SHEET_RESOLUTION["circle"]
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


@pytest.mark.regression
def test_the_default_resolution_is_the_coarsest_the_measurement_found_within_the_tolerance():
    """fmu/build.py's DEFAULT_SHEET_RESOLUTION against docs/data/fmu_sheet.json (benchmarks/fmu_sheet.py),
    which measured the sheet's peak on every catalog scene at each candidate resolution; the scenes the
    sheet's FMU serves (those that are not axisymmetric) within the tolerance, and the pull-in field
    within its own."""
    record = json.loads((Path(__file__).resolve().parents[1] / "docs" / "data" / "fmu_sheet.json").read_text())
    table = record["data"]["resolution"]
    assert table["coarsest_within"] == DEFAULT_SHEET_RESOLUTION
    assert table["tolerance"] == tolerance("fmu-sheet", "peak_deflection_m")
    for shape, n in DEFAULT_SHEET_RESOLUTION.items():
        errors = [row["peak_error"][str(n)] for row in table["scenes"].values() if row["shape"] == shape and row["served"]]
        assert errors and all(abs(e) <= table["tolerance"] for e in errors)
    assert table["pull_in_tolerance"] == tolerance("fmu-sheet", "critical_load")
    assert table["pull_in"] and all(abs(errors[str(DEFAULT_SHEET_RESOLUTION["circle"])]) <= table["pull_in_tolerance"]
                                    for errors in table["pull_in"].values())


@pytest.mark.consistency
def test_the_closed_form_follower_load_is_the_ad_of_the_bottom_faces_force():
    """reduced/sheet.py's _follower_load (the FMU's element residual and Jacobian) against CasADi's AD
    of its definition: the corner force p n a / 3 on the bottom face x_i − λ3 H/2 d_i, with the
    kinematics' own λ3, carried by the corners' Jacobian, and that load's Jacobian, at random states
    of a skewed element, to round-off."""
    symbols = element_symbols()
    loc, pressure = symbols[0], symbols[8]
    _, load, k = energy_and_load(*symbols)
    bottom = ca.vertcat(*[k["x"][i] - k["stretch3"] * symbols[2] / 2 * k["d_nodes"][i] for i in range(3)])
    corner = pressure * ca.cross(bottom[3:6] - bottom[0:3], bottom[6:9] - bottom[0:3]) / 6
    reference = ca.jacobian(bottom, loc).T @ ca.vertcat(corner, corner, corner)
    f = ca.Function("f", symbols, [load, k["load_tangent"], reference, ca.jacobian(reference, loc)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        state = [rng.normal(0, 0.2, 15), [0.0, 0.0, 1.0, 0.2, 0.3, 0.9], 0.05, [0.6, 0.8], 0.0, 0.0, [0.0, 0.0],
                 np.ones(7), rng.uniform(0.5, 2.0)]
        closed_load, closed_tangent, ad_load, ad_tangent = (np.array(v) for v in f(*state))
        assert np.abs(closed_load - ad_load).max() <= 1e-12 * np.abs(ad_load).max()
        assert np.abs(closed_tangent - ad_tangent).max() <= 1e-12 * np.abs(ad_tangent).max()


@pytest.mark.consistency
@pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler")
def test_the_maps_on_pairs_of_elements_are_casadis_bit_for_bit(tmp_path):
    """reduced/sheet_pairs.py on a map like the sheet's (an element Function of numbers, its
    arithmetic, sqrt and exp, a gradient and a Hessian, over an odd count of elements): the paired C
    and CasADi's own, each compiled and called through casadi.external, give the same bits."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    energy = ca.exp(-x[0] * y[0]) * ca.sqrt(1 + ca.sumsqr(x)) / (2 + y[1] ** 2) + 3.5 * x[1] * x[2]
    element = ca.Function("element", [x, y], [ca.gradient(energy, x), ca.hessian(energy, x)[0]])
    xs, ys = ca.MX.sym("xs", 3, 7), ca.MX.sym("ys", 2, 7)
    whole = ca.Function("whole", [xs, ys], element.map(7)(xs, ys))
    rng = np.random.default_rng(5)
    args = [rng.normal(size=(3, 7)), rng.normal(size=(2, 7))]
    results = []
    for paired in (False, True):
        folder = tmp_path / ("paired" if paired else "casadi")
        folder.mkdir()
        generate_c([whole], folder)
        source = folder / "model.c"
        if paired:
            text = pair_maps(source.read_text())
            assert "_pair(arg1, res1, arg2, res2)" in text
            source.write_text(text)
        library = folder / "model.so"
        subprocess.run([c_compiler(), "-O2", "-std=c99", "-fPIC", "-shared", str(source), "-o", str(library), "-lm"],
                       check=True)
        results.append([np.array(v) for v in ca.external("whole", str(library))(*args)])
    for casadi_out, paired_out in zip(*results):
        assert np.array_equal(casadi_out, paired_out)


@pytest.mark.consistency
def test_the_jacobians_entries_sum_to_its_nonzeros():
    """generate_sheet's gen_jacobian_entries, which the runtime sums into the stage Jacobian's nonzeros
    at entry_target (reduced/runtime/solver.c: jacobian), against gen_jacobian (CasADi's assembly) at a
    state with viscous states and a stage coefficient c > 0, to round-off."""
    model = generate_sheet(load_scene(SCENE), RESOLUTION, viscous=True)
    rng = np.random.default_rng(2)
    w, b = rng.normal(0, 1e-3, model.n_w), rng.normal(0, 1e-3, model.n_q)
    args = (w, b, 0.01, model.input_start, model.theta_default)
    nonzeros = np.array(model.function("gen_jacobian")(*args).nonzeros())
    entries = np.array(model.function("gen_jacobian_entries")(*args)).ravel()
    summed = np.zeros(len(model.jac_row))
    np.add.at(summed, model.entry_target, entries)
    assert np.abs(summed - nonzeros).max() <= 1e-14 * np.abs(nonzeros).max()
