"""The FMU against fmpy's validation, against the CasADi reduced model, and under misuse.

The FMUs are built once per session (about 5 s each). The CasADi reference is
the same membrane rung (reduced.dae) integrated by IDAS at reltol 1e-11, with
the field step followed by continuation (reduced.dae.instant_state). The FMU
runs at tolerance 1e-10: its error falls like tolerance^0.65, and the smallest
principal stress (about 40 Pa against mu = 10 kPa) is the output that
magnifies it most (1.3e-6 relative at 1e-9, 2.9e-7 at 1e-10; docs/fmu.md).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
from classical_membrane import classical_pull_in_V_per_m
from fmpy.validation import validate_fmu
from sources import load_script

from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.fmu.build import build
from contractile.fmu.host import open_fmu
from contractile.reduced.dae import build as build_reduced
from contractile.reduced.dae import instant_state

AVERAGED_SCENE = "circle-fiber12"  # uniform fibers: the orientation-averaged FMU
OUTPUTS = ["peak_deflection", "volume", "min_thickness_stretch", "min_principal_stress"]  # twist is 0 here
MISUSE = Path(__file__).with_name("fmu_misuse.py")


@pytest.fixture(scope="session")
def fmus(built_fmu):
    """The FMUs these tests share (tests/conftest.py builds each once per session)."""
    built = {(kind, v): built_fmu(scene, v) for v in (2, 3)
             for kind, scene in (("default", DEFAULT_SCENE), ("voltage", "circle-isotropic-matrix10-voltage"))}
    built.update({("cap", v): built_fmu(DEFAULT_SCENE, v, rung="cap") for v in (2, 3)})
    built[("shell", 2)] = built_fmu(DEFAULT_SCENE, 2, rung="shell", nodes=10)
    built[("averaged", 2)] = built_fmu(AVERAGED_SCENE, 2, rung="shell", nodes=6, families=6)
    return built


@pytest.fixture(scope="session")
def reduced_model():
    return build_reduced(load_scene(DEFAULT_SCENE), nodes=40, steady=False, rung="membrane")


def _reference(model, times, scene=DEFAULT_SCENE):
    """A CasADi reduced model on the default protocol: outputs at `times` (times[0] = 0, the instant)."""
    z0 = instant_state(load_scene(scene), model)
    out = model.integrator(times, {"abstol": 1e-12, "reltol": 1e-11})(x0=model.x0, z0=z0, p=model.u0)
    xs, zs = np.array(out["xf"]), np.array(out["zf"])
    rows = [model.outputs(model.x0, z0, model.u0)] + [model.outputs(xs[:, i], zs[:, i], model.u0)
                                                       for i in range(len(times) - 1)]
    return np.array([np.array(r).ravel() for r in rows])


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validation_passes(fmus, version):
    for kind in ("default", "voltage", "cap") + (("shell", "averaged") if version == 2 else ()):
        assert validate_fmu(str(fmus[(kind, version)])) == []


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmu_carries_sources_and_the_binary_where_the_standard_says(fmus, version):
    import zipfile

    from contractile.fmu.build import binary_path

    from fmpy import read_model_description

    names = zipfile.ZipFile(fmus[("default", version)]).namelist()
    identifier = read_model_description(str(fmus[("default", version)])).coSimulation.modelIdentifier
    assert binary_path(version, identifier=identifier) in names  # test_the_binary_goes_where_each_standard_names_the_platform
    assert {"sources/model.c", "sources/solver.c", "sources/component.c", f"sources/fmi{version}.c"} <= set(names)
    assert ("sources/buildDescription.xml" in names) == (version == 3)


@pytest.mark.consistency
@pytest.mark.parametrize("version,interface", [(2, "CoSimulation"), (2, "ModelExchange"), (3, "CoSimulation"),
                                               (3, "ModelExchange")])
@pytest.mark.slow
def test_outputs_match_the_casadi_model_on_the_default_protocol(fmus, reduced_model, version, interface):
    """The FMU (FMI 2 and 3, CS) against the CasADi model integrated by IDAS, on the default protocol.
    """
    times = np.linspace(0.0, 3.0, 31)
    expected = _reference(reduced_model, times)
    result = fmpy.simulate_fmu(str(fmus[("default", version)]), fmi_type=interface, output=OUTPUTS, stop_time=3.0,
                               output_interval=0.1, relative_tolerance=1e-10)
    assert np.allclose(result["time"], times)
    columns = {"peak_deflection": 0, "volume": 1, "min_thickness_stretch": 3, "min_principal_stress": 4}
    for name, k in columns.items():
        relative = np.abs(result[name] - expected[:, k]) / np.abs(expected[:, k])
        assert relative.max() < 1e-6, (name, relative.max())
    # the response is a real transient: the viscous branch moves the peak by > 4 %
    assert result["peak_deflection"][-1] / result["peak_deflection"][0] > 1.04


OTHER_FMUS = {"cap": (DEFAULT_SCENE, "cap", 10, 1), "shell": (DEFAULT_SCENE, "shell", 10, 1),
              "averaged": (AVERAGED_SCENE, "shell", 6, 6)}


@pytest.mark.consistency
@pytest.mark.parametrize("kind,interface", [("cap", "CoSimulation"), ("cap", "ModelExchange"), ("shell", "CoSimulation"),
                                            ("averaged", "CoSimulation"), ("averaged", "ModelExchange")])
@pytest.mark.slow
def test_the_other_rungs_fmus_match_their_casadi_models(fmus, kind, interface):
    """The averaged FMU (uniform fibers, six families, two layers each) was the first whose
    viscous states are not in the stage order; it found the generator pairing them wrongly."""
    scene, rung, nodes, families = OTHER_FMUS[kind]
    model = build_reduced(load_scene(scene), nodes=nodes, steady=False, rung=rung, families=families)
    times = np.linspace(0.0, 3.0, 31)
    expected = _reference(model, times, scene)
    result = fmpy.simulate_fmu(str(fmus[(kind, 2)]), fmi_type=interface, output=OUTPUTS, stop_time=3.0,
                               output_interval=0.1, relative_tolerance=1e-10)
    for name, k in {"peak_deflection": 0, "volume": 1, "min_thickness_stretch": 3, "min_principal_stress": 4}.items():
        relative = np.abs(result[name] - expected[:, k]) / np.abs(expected[:, k])
        assert relative.max() < 1e-6, (name, relative.max())


@pytest.mark.consistency
@pytest.mark.slow
def test_random_input_sequence_matches_the_casadi_model(fmus, reduced_model, slave):
    """Piecewise-constant random inputs and random communication steps: FMU (FMI 2 CS)
    against the CasADi model (each input jump followed by continuation, then IDAS)."""
    rng = np.random.default_rng(7)
    segments = [(rng.uniform(70, 130), rng.uniform(0, 4e6), rng.uniform(6e6, 12e6)) for _ in range(8)]
    fmu = slave(fmus[("default", 2)], instance="random", instantiate=True)
    fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    model = reduced_model
    alg = ca.Function("g", [model.dae["z"], model.dae["x"], model.dae["p"]], [model.dae["alg"]])
    solve = ca.rootfinder("jump", "newton", alg, {"abstol": 1e-13})
    x, z, u = model.x0, instant_state(load_scene(DEFAULT_SCENE), model), model.u0
    t, worst = 0.0, 0.0
    for p, em, ef in segments:
        u_new = np.array([p, em, ef])
        for tau in np.linspace(0.1, 1.0, 10):  # continuation across the jump, q held
            z = np.array(solve(z, x, u + tau * (u_new - u))).ravel()
        u = u_new
        fmu.setReal([1, 2, 3], list(u))
        steps = rng.uniform(0.005, 0.05, size=4)
        end = t + steps.sum()
        while t < end - 1e-12:
            h = min(steps[0], end - t)
            steps = np.roll(steps, -1)
            fmu.doStep(t, h)
            t += h
        out = model.integrator([end - steps.sum(), end], {"abstol": 1e-12, "reltol": 1e-11})(x0=x, z0=z, p=u)
        x, z = np.array(out["xf"]).ravel(), np.array(out["zf"]).ravel()
        expected = np.array(model.outputs(x, z, u)).ravel()
        got = fmu.getReal([11, 12, 14, 15])
        for g, e in zip(got, expected[[0, 1, 3, 4]]):
            worst = max(worst, abs(g - e) / abs(e))
    fmu.terminate()
    fmu.freeInstance()
    assert worst < 1e-6, worst


@pytest.fixture
def slave():
    """open_fmu's slave (by default not instantiated); each test frees its own instances, and the
    folders the FMUs were unpacked to are removed after it."""
    opened = []

    def open_slave(path, interface="CoSimulation", instance="x", instantiate=False):
        opened.append(open_fmu(path, interface, instance, instantiate=instantiate))
        return opened[-1].slave

    yield open_slave
    for fmu in opened:
        fmu.close(free=False)


def _start(fmu, pressure=None):
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    if pressure is not None:
        fmu.setReal([1], [pressure])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


@pytest.mark.slow
def test_fmu_state_rolls_back_exactly_and_serializes(fmus, slave):
    fmu = slave(fmus[("default", 2)])
    _start(fmu)
    for k in range(100):
        fmu.doStep(k * 1e-3, 1e-3)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    for k in range(100, 300):
        fmu.doStep(k * 1e-3, 1e-3)
    ahead = fmu.getReal([11, 12, 16])
    fmu.setFMUstate(state)
    assert fmu.getRealStatus(2) == pytest.approx(0.1)  # fmi2LastSuccessfulTime
    for k in range(100, 300):
        fmu.doStep(k * 1e-3, 1e-3)
    assert fmu.getReal([11, 12, 16]) == ahead  # bitwise: the state is the whole solver state
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    for k in range(100, 300):
        fmu.doStep(k * 1e-3, 1e-3)
    assert fmu.getReal([11, 12, 16]) == ahead
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    fmu.terminate()
    fmu.freeInstance()


STATE_LIMIT_BYTES = 16 * 1024  # issue 33: the state, not the scratch memory


def _fiber_sine(fmu, steps, start=0):
    """The host's loop of benchmarks/fmu.py: the fiber field set every 1 ms step, every output read."""
    rows = []
    for k in range(start, start + steps):
        fmu.setReal([3], [6e6 + 6e6 * np.sin(2 * np.pi * 2 * k * 1e-3)])
        fmu.doStep(k * 1e-3, 1e-3)
        rows.append(fmu.getReal([11, 12, 13, 14, 15, 16]))
    return rows


@pytest.mark.slow
def test_a_serialized_state_is_compact_and_continues_bit_for_bit_in_another_instance(fmus, slave):
    """The default FMU's serialized state is at most 16 KB, and set into a second instance, whose own
    scratch memory holds the factorization of another point of the run, it continues as the first
    does, every output equal to the bit at every step (the kept Jacobian is in the state, its LU
    refactored)."""
    first, second = slave(fmus[("default", 2)]), slave(fmus[("default", 2)])
    _start(first)
    _start(second)
    _fiber_sine(first, 150)
    _fiber_sine(second, 40)
    state = first.getFMUstate()
    blob = first.serializeFMUstate(state)
    assert len(blob) <= STATE_LIMIT_BYTES, f"the serialized state holds {len(blob)} bytes"
    copy = second.deSerializeFMUstate(blob)
    second.setFMUstate(copy)
    assert second.getRealStatus(2) == pytest.approx(0.15)  # fmi2LastSuccessfulTime
    assert _fiber_sine(second, 300, start=150) == _fiber_sine(first, 300, start=150)
    for fmu, saved in ((first, state), (second, copy)):
        fmu.freeFMUstate(saved)
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.slow
def test_instances_in_one_process_are_independent_and_reset_starts_over(fmus, slave):
    alone = slave(fmus[("default", 2)])
    _start(alone, pressure=80.0)
    for k in range(50):
        alone.doStep(k * 1e-2, 1e-2)
    expected = alone.getReal([11, 12])
    alone.terminate()
    alone.freeInstance()

    a, b = slave(fmus[("default", 2)]), slave(fmus[("default", 2)])
    _start(a, pressure=80.0)
    _start(b, pressure=120.0)
    for k in range(50):
        a.doStep(k * 1e-2, 1e-2)
        b.doStep(k * 1e-2, 1e-2)
    assert a.getReal([11, 12]) == expected
    assert b.getReal([11])[0] > expected[0]  # more pressure, more deflection
    b.reset()
    b.setupExperiment(startTime=0.0)
    b.setReal([1], [80.0])
    b.enterInitializationMode()
    b.exitInitializationMode()
    for k in range(50):
        b.doStep(k * 1e-2, 1e-2)
    assert b.getReal([11, 12]) == expected
    for fmu in (a, b):
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.consistency
@pytest.mark.slow
def test_pullin_margin_is_the_smallest_stiffness_eigenvalue_and_vanishes_at_pullin(fmus, slave):
    """The FMU's inverse iteration against a dense generalized eigensolve of the same
    stiffness (generated Jacobian at c = 0), and its collapse at pull-in in nominal mode."""
    import scipy.linalg

    from contractile.reduced.codegen import generate

    fmu = slave(fmus[("voltage", 2)])
    fmu.instantiate()
    margins = []
    fields = (0.0, 5e6, 8e6, 9e6, 9.5e6, 9.7e6, 9.716e6)
    for field in fields:
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.setReal([2], [field])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        margins.append(fmu.getReal([16])[0])
    # matrix activation first stiffens the sheet (it bulges and its tension grows: 9.07 -> 9.45),
    # then the stiffness collapses toward the pull-in field of 9.717 MV/m
    assert margins[1] > margins[0]
    assert all(a > b for a, b in zip(margins[1:], margins[2:])) and margins[-1] > 0
    assert margins[-1] < 0.1 * margins[0]

    model = generate(load_scene("circle-isotropic-matrix10-voltage"), rung="membrane")
    jac = {f.name(): f for f in model.functions}["gen_jacobian"]
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([2], [5e6])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    from contractile.reduced.membrane import MembraneRung, MembraneScene
    from contractile.reduced.steady import follow

    scene = load_scene("circle-isotropic-matrix10-voltage", ["zones.0.matrix_field_MV_per_m=5"])
    data = MembraneScene.from_scene(scene)
    rung = MembraneRung.of(model.layout)
    x, _ = follow(rung, data, None, "pressure", np.zeros(model.layout.nodes))
    x, _ = follow(rung, data, x, "field", np.zeros(model.layout.nodes))
    w0 = np.array([x[j] / (scene.geometry.radius_m if j < 2 * model.layout.nodes - 1 else 1.0)
                   for j in model.order])
    K = np.array(jac(w0, [], 0.0, [100.0, 5e6, 0.0], model.theta_default).full())
    eigenvalues = scipy.linalg.eigh(K, np.diag(model.weights), eigvals_only=True)
    assert fmu.getReal([16])[0] == pytest.approx(eigenvalues.min(), rel=1e-8)
    casadi_model = build_reduced(scene, nodes=40, rung="membrane")  # the CasADi model's margin is the same number
    assert casadi_model.pullin_margin([], x, [100.0, 5e6, 0.0]) == pytest.approx(eigenvalues.min(), rel=1e-8)
    fmu.terminate()
    fmu.freeInstance()


MISUSE_CASES = {
    "wrong_guid": "does not match",
    "unknown_vr": "unknown value reference 999",
    "nan_input": "input pressure must be finite",
    "inf_field": "input fiber_field must be finite",
    "zero_pressure": "input pressure = 0 Pa must be >= 1e-06 Pa for the membrane rung: without bending stiffness",
    "negative_field": "input matrix_field = -1e+06 V/m must lie in [0, 1e+10] V/m",
    "field_beyond_breakdown": "input fiber_field = 2e+10 V/m must lie in [0, 1e+10] V/m",
    "negative_step": "communicationStepSize must be > 0",
    "zero_step": "communicationStepSize must be > 0",
    "step_before_init": "doStep is allowed after initialization only",
    "wrong_time": "differs from the FMU's time",
    "parameter_range": "parameter mu must lie in",
    "parameter_after_init": "parameter thickness is fixed",
    "bad_tolerance": "tolerance must lie in",
    "set_output": "cannot be set",
    "garbage_state": "not an FMU state of this model",
    # the phase table (fmu/runtime/component.c, CALLS): the call, the phases that allow it, the phase it came in
    "enter_twice": "is allowed after instantiation only, not after initialization",
    "exit_before_enter": "exitInitializationMode is allowed in initialization mode only, not after instantiation",
    "input_after_terminate": "setting input pressure is allowed after instantiation or in initialization mode or after "
                             "initialization only, not after termination",
}


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("case", sorted(MISUSE_CASES))
def test_misuse_is_refused_with_a_message_and_the_host_survives(fmus, version, case):
    proc = subprocess.run([sys.executable, str(MISUSE), str(fmus[("default", version)]), str(version), case],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "SURVIVED" in proc.stdout and "REFUSED" in proc.stdout, proc.stdout
    assert MISUSE_CASES[case] in proc.stdout, proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_beyond_pullin_is_an_error_that_names_the_limit_and_the_last_field(fmus, version):
    for case in ("pullin_at_start", "pullin_while_running"):
        proc = subprocess.run([sys.executable, str(MISUSE), str(fmus[("voltage", version)]), str(version), case],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "SURVIVED" in proc.stdout and "REFUSED" in proc.stdout and "pull-in" in proc.stdout, proc.stdout
        last = float(proc.stdout.split("beyond pressure = 100 Pa, matrix_field = ")[1]
                     .split(" V/m")[0])
        # the classical membrane's pull-in (tests/classical_membrane.py), which the membrane rung at
        # N = 40 meets to its discretisation error (measured −4.2e-5 here, −5e-5 through the CLI)
        assert last == pytest.approx(classical_pull_in_V_per_m(), rel=1e-4)


def _driver(fmu_path, tmp_path, debug=False):
    """benchmarks/fmu_driver.c against the FMU's binary (the C compiler the FMU build needs anyway)."""
    return load_script("benchmarks/fmu_driver.py").compile_driver(fmu_path, tmp_path, debug)


@pytest.mark.slow
def test_a_long_random_call_sequence_is_refused_or_served_correctly(fmus, tmp_path):
    """Valid and invalid calls, rollbacks through serialized states, a second instance,
    resets: every valid call succeeds (or the physics refuses a limit point), every
    invalid one is refused."""
    driver, binary, guid = _driver(fmus[("default", 2)], tmp_path)
    for seed in (1, 2, 3):
        proc = subprocess.run([str(driver), str(binary), guid, "random", "3000", str(seed)], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0 and "failures=0" in proc.stdout, proc.stdout + proc.stderr[-2000:]


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (.ci/run installs it where apt-get can; the rest of the suite needs only a C compiler)")
@pytest.mark.slow
def test_no_memory_error_or_leak_under_valgrind(fmus, tmp_path):
    driver, binary, guid = _driver(fmus[("default", 2)], tmp_path, debug=True)
    proc = subprocess.run(["valgrind", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
                           "--error-exitcode=9", str(driver), str(binary), guid, "random", "2000", "4"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr and "All heap blocks were freed" in proc.stderr


@pytest.mark.slow
def test_the_fmpy_example_runs_and_its_interfaces_agree(tmp_path):
    """examples/fmu_in_fmpy.py, the guide's runnable example (docs/fmu.md)."""
    example = load_script("examples/fmu_in_fmpy.py")
    summary = example.main(["--out", str(tmp_path)])
    cs, me, thin = summary["CS, H = 0.5 mm"], summary["ME, H = 0.5 mm"], summary["CS, H = 0.4 mm"]
    assert cs["peak_final_mm"] == pytest.approx(me["peak_final_mm"], rel=1e-5)
    assert cs["t90_s"] == pytest.approx(me["t90_s"], abs=2e-3)
    assert thin["peak_before_mm"] > cs["peak_before_mm"]  # a thinner sheet bulges more
    assert cs["peak_final_mm"] > cs["peak_before_mm"]  # circumferential fibers: activation raises the peak


def _side_by_side(slave, fmus, steps: int, query):
    """Two instances stepped alike, `query` called on the first after every step: their
    outputs must stay bitwise equal (a read has no side effect). Returns both."""
    reader, plain = slave(fmus[("default", 2)]), slave(fmus[("default", 2)])
    _start(reader)
    _start(plain)
    for k in range(steps):
        reader.doStep(k * 1e-3, 1e-3)
        plain.doStep(k * 1e-3, 1e-3)
        query(reader)
    assert reader.getReal([11, 12, 14, 15]) == plain.getReal([11, 12, 14, 15])
    return reader, plain


@pytest.mark.slow
def test_reading_the_margin_does_not_change_the_trajectory(fmus, slave):
    """An output read must be free of side effects (found by the container check:
    the margin used to refactorize the integrator's Jacobian)."""
    for fmu in _side_by_side(slave, fmus, 200, lambda fmu: fmu.getReal([16])):
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.slow
def test_an_independent_importer_gives_the_same_numbers(fmus, tmp_path):
    """fmu-manipulation-toolbox's FMU container: its compiled runtime (not fmpy) loads
    our binary and makes every FMI call; fmpy only drives the container. Both run the
    FMU at 1 ms steps and tolerance 1e-6. The container rounds the communication
    points differently in the last bit, so the error control may take other
    sub-steps: the runs agree to round-off (median) and within the tolerance (max).
    The smallest principal stress (36–44 Pa in this scene, 1/250 of μ) is compared
    on the stress scale μ for the median: its own relative difference amplifies the
    state's round-off 250-fold (measured: 1.0e-10 of itself, 4e-13 of μ)."""
    import shutil

    tool = shutil.which("fmucontainer")
    assert tool, "fmucontainer missing: the test extras install it (python -m pip install '.[test]')"
    work = tmp_path / "container"
    work.mkdir()
    shutil.copy(fmus[("default", 2)], work / "membrane.fmu")
    names = ["peak_deflection", "volume", "min_principal_stress"]
    rows = ["rule;from_fmu;from_port;to_fmu;to_port", "FMU;membrane.fmu;;;"]
    rows += [f"INPUT;;{n};membrane.fmu;{n}" for n in ("pressure", "matrix_field", "fiber_field")]
    rows += [f"OUTPUT;membrane.fmu;{n};;{n}" for n in names]
    (work / "wrapped.csv").write_text("\n".join(rows) + "\n")
    subprocess.run([tool, "-fmu-directory", str(work), "-container", "wrapped.csv:0.001", "-no-auto-input",
                    "-no-auto-output", "-no-auto-link"], check=True, capture_output=True, timeout=300)
    wrapped = fmpy.simulate_fmu(str(work / "wrapped.fmu"), stop_time=1.0, output_interval=0.01, output=names)
    direct = fmpy.simulate_fmu(str(fmus[("default", 2)]), stop_time=1.0, output_interval=0.001, output=names)
    at = np.searchsorted(direct["time"], wrapped["time"] - 1e-9)
    mu = load_scene(DEFAULT_SCENE).material.mu_Pa
    for n in names:
        difference = np.abs(wrapped[n] - direct[n][at])
        scale = np.maximum(np.abs(direct[n][at]), mu if n == "min_principal_stress" else 0.0)
        relative = difference / np.abs(direct[n][at])
        assert np.median(difference / scale) < 1e-10 and relative.max() < 1e-5, (n, np.median(difference / scale),
                                                                                   relative.max())


@pytest.mark.slow
def test_directional_derivatives_are_the_finite_differences_of_the_equilibrium(fmus, slave):
    """CS: d(outputs)/d(inputs) at a state (the quasi-static equilibrium, q held) against
    central differences of set-input-then-read; reading them leaves the trajectory alone."""
    fmu, plain = _side_by_side(slave, fmus, 100, lambda fmu: fmu.getDirectionalDerivative([11], [1], [1.0]))
    outputs = [11, 12, 14, 15]
    for vr, delta in [(1, 1e-3), (3, 10.0)]:  # pressure [Pa], fiber field [V/m]
        derivative = np.array(fmu.getDirectionalDerivative(outputs, [vr], [1.0]))
        state, start = fmu.getFMUstate(), fmu.getReal([vr])[0]
        values = []
        for sign in (1, -1):
            fmu.setReal([vr], [start + sign * delta])
            values.append(np.array(fmu.getReal(outputs)))
            fmu.setFMUstate(state)
        central = (values[0] - values[1]) / (2 * delta)
        assert np.allclose(derivative, central, rtol=1e-5, atol=0), (vr, derivative, central)
        fmu.freeFMUstate(state)
    with pytest.raises(Exception):
        fmu.getDirectionalDerivative([16], [1], [1.0])  # the margin (an eigenvalue) has none
    for f in (fmu, plain):
        f.terminate()
        f.freeInstance()


@pytest.mark.slow
def test_model_exchange_jacobian_of_the_rates_is_the_finite_difference(slave):
    """ME: d(der q)/dq along a seed, against central differences of SetContinuousStates
    (tolerance 1e-10: each difference solves the equilibrium to 1e-13, so the quotient over
    a 1e-5 step is good to 1e-8)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = build(load_scene(DEFAULT_SCENE), Path(tmp, "me.fmu"), 2, nodes=20, rung="membrane")
        fmu = slave(path, "ModelExchange", "me", instantiate=True)
        fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        from ctypes import POINTER, c_double

        def pointer(a):
            return a.ctypes.data_as(POINTER(c_double))

        n = 20
        q, rate = np.zeros(n), np.zeros(n)
        fmu.getContinuousStates(pointer(q), n)
        seed = np.sin(np.arange(n) + 1.0) * 1e-2
        derivative = np.array(fmu.getDirectionalDerivative(list(range(2000, 2000 + n)), list(range(1000, 1000 + n)),
                                                           list(seed)))
        rates = []
        for sign in (1, -1):
            moved = np.ascontiguousarray(q + sign * 1e-3 * seed)
            fmu.setContinuousStates(pointer(moved), n)
            fmu.getDerivatives(pointer(rate), n)
            rates.append(rate.copy())
        central = (rates[0] - rates[1]) / 2e-3
        assert np.allclose(derivative, central, rtol=1e-6, atol=1e-8 * np.abs(central).max())
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.slow
def test_fmi3_directional_derivatives_equal_fmi2s(fmus, slave):
    """The same model behind both layers: the FMI 3 call gives the FMI 2 numbers."""
    fmu3 = slave(fmus[("default", 3)], instance="three", instantiate=True)
    fmu3.enterInitializationMode(startTime=0.0)
    fmu3.exitInitializationMode()
    fmu2 = slave(fmus[("default", 2)])
    _start(fmu2)
    for k in range(50):
        fmu3.doStep(k * 1e-3, 1e-3)
        fmu2.doStep(k * 1e-3, 1e-3)
    outputs = [11, 12, 14, 15]
    three = np.array(fmu3.getDirectionalDerivative(outputs, [1, 3], [1.0, 1e5]))
    two = np.array(fmu2.getDirectionalDerivative(outputs, [1, 3], [1.0, 1e5]))
    assert np.all(np.isfinite(three)) and np.abs(three).max() > 0
    assert np.allclose(three, two, rtol=1e-12, atol=0)
    fmu3.terminate()
    fmu3.freeInstance()
    fmu2.terminate()
    fmu2.freeInstance()


@pytest.mark.parametrize("system,machine,two,three", [
    ("Linux", "x86_64", "linux64/m.so", "x86_64-linux/m.so"),
    ("Linux", "aarch64", "linux64/m.so", "aarch64-linux/m.so"),
    ("Darwin", "arm64", "darwin64/m.dylib", "aarch64-darwin/m.dylib"),
    ("Darwin", "x86_64", "darwin64/m.dylib", "x86_64-darwin/m.dylib"),
    ("Windows", "x86_64", "win64/m.dll", "x86_64-windows/m.dll")])
def test_the_binary_goes_where_each_standard_names_the_platform(system, machine, two, three):
    from contractile.fmu.build import binary_path

    foreign = system == "Windows"  # compiled for from here by zig only
    assert binary_path(2, system, machine, identifier="m", foreign=foreign) == f"binaries/{two}"
    assert binary_path(3, system, machine, identifier="m", foreign=foreign) == f"binaries/{three}"


def test_a_platform_the_build_cannot_compile_for_is_refused_by_name(monkeypatch, tmp_path):
    import platform

    from contractile.fmu.build import FMUBuildError, binary_path

    monkeypatch.setattr(platform, "system", lambda: "Windows")
    monkeypatch.setattr(platform, "machine", lambda: "AMD64")
    with pytest.raises(FMUBuildError, match="on Windows AMD64: .* Linux and macOS"):
        build(load_scene(DEFAULT_SCENE), tmp_path / "windows.fmu", 3, rung="membrane")
    assert not list(tmp_path.iterdir())
    with pytest.raises(FMUBuildError, match="on Linux armv7l"):  # 32-bit: neither linux64 nor a 64-bit tuple
        binary_path(2, "Linux", "armv7l", identifier="m")


FIBER_PARAMETERS = {"mu_feq_ratio", "mu_fneq_ratio", "eta_bar", "eps_fr"}


@pytest.mark.slow
def test_an_fmu_exposes_only_the_parameters_that_can_act_in_its_scene(fmus, capsys, slave):
    """The isotropic sheet has no fibers (and so no viscous states): no generated Function depends
    on the fiber moduli, the relaxation time or the fiber coupling, so its FMU leaves them out of
    modelDescription.xml and the C code (shared by both layers) refuses their value references.
    The others keep theirs."""
    from fmpy import read_model_description

    def parameters(kind, version):
        md = read_model_description(str(fmus[(kind, version)]))
        return {v.name: v.valueReference for v in md.modelVariables if v.causality == "parameter"}

    for version in (2, 3):
        voltage, default = parameters("voltage", version), parameters("default", version)
        assert set(voltage) == {"mu", "eps_mr", "radius", "thickness"} and FIBER_PARAMETERS <= set(default)
        assert voltage == {name: default[name] for name in voltage}
    fmu = slave(fmus[("voltage", 2)])
    fmu.instantiate()
    assert fmu.getReal([default["mu"]]) == [load_scene("circle-isotropic-matrix10-voltage").material.mu_Pa]
    for call in (lambda: fmu.getReal([default["mu_feq_ratio"]]), lambda: fmu.setReal([default["eta_bar"]], [1.0])):
        with pytest.raises(Exception):
            call()
    fmu.freeInstance()
    logged = capsys.readouterr().out
    assert "parameter mu_feq_ratio cannot act in scene circle-isotropic-matrix10-voltage" in logged
    assert "parameter eta_bar cannot act" in logged


@pytest.mark.slow
def test_the_loop_benchmark_runs_a_hosts_loop(fmus, tmp_path):
    """benchmarks/fmu.py's C host (fmu_driver.c `loop`): the input set every step, doStep, every output read."""
    drivers = load_script("benchmarks/fmu_driver.py")
    driver, binary, guid = drivers.compile_driver(fmus[("cap", 2)], tmp_path)
    r = drivers.time_loop(driver, binary, guid, 1e-3, 0.2, 1, "sine", 2, 6e6, 6e6)
    assert 0 < r["median_step_s"] <= r["p99_step_s"] <= r["worst_step_s"] and r["worst_after_first_s"] <= r["worst_step_s"]
    assert r["mean_step_s"] > 0 and r["wall_step_s"] > 0 and 0 < r["state_bytes"] <= STATE_LIMIT_BYTES
    assert 0 < r["median_read_s"] and 0 <= r["worst_at_s"] < 0.2 and r["peak_deflection_m"] > 0
