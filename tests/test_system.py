"""The membrane in a pneumatic circuit: the supply FMU, the SSP, the engine against the monolithic solve.

The SSPs are built once per module (a membrane FMU and the supply's, about
15 s each). The engine's tolerance is the measured table's (docs/data/system.json,
benchmarks/system.py) at 1 ms and the weakest coupling, with a margin of 2.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from contractile.app.cli import main
from contractile.system import engine, monolithic, stability
from contractile.system.spec import SystemSpecError, load_spec, parse_spec
from contractile.system.ssp import SSD, build_ssp, validate
from contractile.system import supply
from contractile.fmu.build import build_ode, fmi_headers

ROOT = Path(__file__).resolve().parents[1]
CIRCUIT = ROOT / "examples" / "system" / "circuit.toml"
GRIPPER = ROOT / "examples" / "system" / "gripper.toml"


def measured() -> dict:
    """The coupling study's table (benchmarks/system.py)."""
    return json.loads((ROOT / "docs" / "data" / "system.json").read_text())["data"]


def _stiff(spec_path: Path, dead_volume_mL: float):
    data = __import__("tomllib").loads(spec_path.read_text())
    data["supply"]["dead_volume_mL"] = dead_volume_mL
    return parse_spec(data, f"stiff{dead_volume_mL:g}")


@pytest.fixture(scope="module")
def ssps(tmp_path_factory):
    root = tmp_path_factory.mktemp("system")
    return {"weak": build_ssp(load_spec(CIRCUIT), root / "weak.ssp"),
            "stiff": build_ssp(_stiff(CIRCUIT, 10.0), root / "stiff.ssp")}


@pytest.fixture(scope="module")
def supply_fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("supply")
    theta = supply.default_theta(1e-5, supply.Restriction(1e-3, 0.5).conductance, 100.0)
    model = supply.generate(theta, [0.0, 200.0, 1.0])
    return {v: build_ode(model, root / f"supply{v}.fmu", v) for v in (2, 3)}, theta


@pytest.mark.parametrize("version", [2, 3])
def test_the_supply_fmu_passes_fmpys_validation(supply_fmus, version):
    assert validate_fmu(str(supply_fmus[0][version])) == []


@pytest.mark.validation
@pytest.mark.parametrize("version, interface", [(2, "CoSimulation"), (3, "CoSimulation"), (2, "ModelExchange")])
def test_a_rigid_chamber_fills_through_the_laminar_restriction_as_the_closed_form(supply_fmus, version, interface):
    """A rigid chamber (membrane volume 0) filled from 100 to 200 Pa gauge through the laminar tube:
    dp/dt = (G / 2V)(Ps² − p²) in absolute pressures, a Riccati equation.
    Source: the Riccati equation's closed form p(t) = Ps tanh(k Ps t + artanh(p0 / Ps)), k = G / (2V), from ∫ dp / (Ps² − p²) = artanh(p / Ps) / Ps (any table of integrals)."""
    fmus, theta = supply_fmus
    result = fmpy.simulate_fmu(str(fmus[version]), stop_time=0.2, output_interval=1e-3, fmi_type=interface,
                               relative_tolerance=1e-9)
    p_atm, V, G = theta[2], theta[0], theta[1]
    Ps, p0, k = p_atm + 200.0, p_atm + 100.0, G / (2 * V)
    exact = Ps * np.tanh(k * Ps * result["time"] + np.arctanh(p0 / Ps)) - p_atm
    assert np.abs(result["pressure"] - exact).max() < 1e-4 * 100.0  # 1e-4 of the 100 Pa rise


def test_misuse_of_the_supply_is_refused_and_the_host_survives(supply_fmus, tmp_path):
    script = """
import sys, math
from fmpy.fmi1 import FMICallException
from contractile.fmu.host import open_fmu
opened = open_fmu(sys.argv[1], instance="x", logging=True)
fmu = opened.slave
fmu.setupExperiment(startTime=0.0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
try:
    fmu.getReal([13])  # after the outputs: where the membrane has its pull-in margin
except FMICallException:
    print("REFUSED margin")
for vr, value in ((3, 1.5), (1, math.nan), (2, -2e5), (1, -0.5)):
    try:
        fmu.setReal([vr], [value]); fmu.doStep(0.0, 1e-3); print("ACCEPTED", vr, value)
    except FMICallException as e:
        print("REFUSED", vr, value)
opened.close()
print("SURVIVED")
"""
    # run outside the clone: `python -c` puts the working directory first on sys.path, where the source
    # folder contractile/ (without contractile.fmu) would hide the installed package
    proc = subprocess.run([sys.executable, "-c", script, str(supply_fmus[0][2])], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "SURVIVED" in proc.stdout, out
    assert "input valve_opening = 1.5 must lie in [0, 1]: closed to fully open" in out, out
    assert "input membrane_volume must be finite" in out and "source_pressure = -200000 Pa must lie" in out, out
    # a membrane volume that empties the chamber leaves the model's domain, named as such
    assert "chamber's volume dead_volume + membrane_volume and its gas mass must stay > 0" in out, out
    assert "no pull-in margin" in out and "ACCEPTED" not in proc.stdout, out


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (.ci/run installs it)")
def test_the_supply_has_no_memory_error_or_leak_under_valgrind(supply_fmus, tmp_path):
    fmus = supply_fmus[0]
    tree = tmp_path / "fmu"
    zipfile.ZipFile(fmus[2]).extractall(tree)
    driver = tmp_path / "driver"
    subprocess.run(["cc", "-O1", "-g", f"-I{fmi_headers()}", str(ROOT / "tests" / "supply_driver.c"), "-o", str(driver),
                    "-ldl", "-lm"], check=True)
    binary = next((tree / "binaries").rglob("*.so"))
    guid = fmpy.read_model_description(str(fmus[2])).guid
    proc = subprocess.run(["valgrind", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
                           "--error-exitcode=9", str(driver), str(binary), guid, "400"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0 and "failures=0" in proc.stdout, proc.stdout + proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr and "All heap blocks were freed" in proc.stderr


@pytest.mark.slow
def test_the_ssp_validates_against_the_standards_schema_and_a_broken_one_does_not(ssps, tmp_path):
    assert validate(ssps["weak"]) == []
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(ssps["weak"]) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == SSD:
                data = data.replace(b'kind="output"', b'kind="outflow"', 1).replace(b'endConnector="pressure"',
                                                                                    b'endConnector="nowhere"', 1)
            dst.writestr(item, data)
    problems = validate(broken)
    assert any("kind" in p for p in problems) and any("nowhere" in p for p in problems), problems


@pytest.mark.consistency
@pytest.mark.slow
def test_the_engine_meets_the_monolithic_solve_at_1ms_and_weak_coupling(ssps):
    """ecos at 1 ms on the weakest dead volume of the measured table (1 L here too), against
    IDAS on the monolithic DAE: within twice the measured error."""
    table = measured()["cases"]["step_1000mL"]["runs"]["ecos_1ms"]
    spec = load_spec(CIRCUIT)
    assert spec.dead_volume_m3 == pytest.approx(1e-3)
    ref = monolithic.solve(spec, dt=1e-3)
    run = engine.run_ecos(ssps["weak"], 1e-3, 3.0)
    assert len(run["t_s"]) == len(ref["t_s"]) == 3001
    assert np.abs(run["supply.pressure"] - ref["pressure_Pa"]).max() <= 2 * table["pressure_Pa"]
    peak = np.abs(run["membrane.peak_deflection"] - ref["membrane.peak_m"]).max() / ref["membrane.peak_m"].max()
    assert peak <= 2 * table["peak_relative"]
    assert ref["pressure_Pa"][-1] > 190.0  # the chamber has followed the source most of the way


@pytest.mark.slow
def test_the_stiff_circuit_warns_fails_by_name_and_the_iterated_exchange_holds_it(ssps, tmp_path, capsys):
    status = main(["system", "run", str(ssps["stiff"]), "--step", "1e-3", "--until", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert "warning: the jacobi exchange is unstable at step 1 ms" in err and "a = p_abs dV/dp / V" in err
    assert status == 4 and "the exchange diverged" in err and not (tmp_path / "system.csv").exists()
    assert main(["system", "run", str(ssps["stiff"]), "--step", "1e-3", "--until", "1", "--coupling", "iterated",
                 "--out", str(tmp_path)]) == 0
    table = np.genfromtxt(tmp_path / "system.csv", delimiter=",", names=True)
    assert (tmp_path / "system.png").exists() and np.all(table["supplypressure_Pa"] > 99.0)


@pytest.mark.slow
def test_the_weak_circuit_runs_without_a_warning_and_writes_units(ssps, tmp_path, capsys):
    assert main(["system", "run", str(ssps["weak"]), "--step", "1e-3", "--until", "0.2", "--out", str(tmp_path)]) == 0
    assert "warning" not in capsys.readouterr().err
    header = (tmp_path / "system.csv").read_text().splitlines()[0]
    assert header.startswith("t_s [s],supply.pressure [Pa]") and "membrane.volume [m3]" in header


@pytest.mark.parametrize("coupling", ["ecos", "iterated"])
def test_a_system_run_leaves_nothing_in_the_temporary_folder(ssps, tmp_path, coupling):
    """`contractile system run` as a user runs it (the installed command, from a folder outside the
    clone), with TMPDIR an empty folder: it is empty afterwards (ecos unpacked the SSP there and left it)."""
    temp, work = tmp_path / "tmp", tmp_path / "work"
    temp.mkdir()
    work.mkdir()
    command = [str(Path(sys.executable).parent / "contractile"), "system", "run", str(ssps["weak"]), "--step", "1e-2",
               "--until", "0.1", "--coupling", coupling, "--out", "run"]
    proc = subprocess.run(command, cwd=work, env={**os.environ, "TMPDIR": str(temp)}, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (work / "run" / "system.csv").exists()
    assert sorted(p.name for p in temp.iterdir()) == []


def test_the_stability_estimate_is_the_growth_the_exchange_shows():
    """Jacobi with the valve shut: |μ| = √a, stable below a = 1; Gauss–Seidel: |μ| = a."""
    for a in (0.5, 2.0):
        assert stability.spectral_radius(a, 1.0, "jacobi") == pytest.approx(math.sqrt(a))
        assert stability.spectral_radius(a, 1.0, "gauss-seidel") == pytest.approx(a)
    assert stability.smallest_stable_step(0.5, 1e-9, 1.0, 1e5, 1e-4) == 0.0
    assert math.isinf(stability.smallest_stable_step(2.0, 1e-9, 0.0, 1e5, 1e-4))
    h = stability.smallest_stable_step(2.0, 1e-9, 1.0, 1e5, 1e-4)
    e = stability.relaxation(h, 1e-9, 1.0, 1e5, 1e-4)
    assert stability.spectral_radius(2.0, e * 0.99) < 1.0 < stability.spectral_radius(2.0, min(1.0, e * 1.01))


def test_a_bad_spec_is_refused_by_name(tmp_path):
    with pytest.raises(SystemSpecError, match="supply.dead_volume_mL is required"):
        parse_spec({"membrane": [{"scene": "circle-radial-fiber12"}],
                    "supply": {"restriction": {"diameter_mm": 1, "length_mm": 100}}})
    with pytest.raises(SystemSpecError, match="valve_opening: 2.0 at t = 0.5 s must lie in"):
        parse_spec({"membrane": [{"scene": "circle-radial-fiber12"}],
                    "supply": {"dead_volume_mL": 1, "restriction": {"diameter_mm": 1, "length_mm": 100}},
                    "protocol": {"valve_opening": [[0.0, 1.0], [0.5, 2.0]]}})
    assert main(["system", "build", str(tmp_path / "none.toml"), "--out", str(tmp_path / "x.ssp")]) == 2


@pytest.mark.slow
@pytest.mark.consistency
def test_two_fingers_on_one_supply_meet_the_monolithic_solve(tmp_path):
    """The gripper (two membrane FMUs of different scenes on one supply) in ecos at 1 ms, against
    the monolithic DAE of both membranes and the chamber: within twice the measured error."""
    table = measured()["gripper"]["ecos_1ms"]
    spec = load_spec(GRIPPER)
    ssp = build_ssp(spec, tmp_path / "gripper.ssp")
    assert validate(ssp) == []
    ref = monolithic.solve(spec, dt=1e-3)
    run = engine.run_ecos(ssp, 1e-3, 3.0)
    assert np.abs(run["supply.pressure"] - ref["pressure_Pa"]).max() <= 2 * table["pressure_Pa"]
    for m in ("finger1", "finger2"):
        error = np.abs(run[f"{m}.peak_deflection"] - ref[f"{m}.peak_m"]).max() / ref[f"{m}.peak_m"].max()
        assert error <= 2 * table["peak_relative"]


def test_a_sheet_membrane_and_a_file_that_is_no_ssp_are_refused_by_name(tmp_path, capsys):
    """The spec names why a sheet-rung membrane cannot be in the circuit (the monolithic reference is
    the 1D rungs' DAE), and `system run` names a file that is not an SSP, before any work."""
    spec = {"membrane": [{"scene": "circle-zones-a", "rung": "sheet", "nodes": 8}],
            "supply": {"dead_volume_mL": 1000.0, "restriction": {"diameter_mm": 1.5, "length_mm": 500.0}},
            "protocol": {"source_pressure_Pa": [[0.0, 100.0]], "valve_opening": [[0.0, 1.0]], "stop_s": 1.0}}
    with pytest.raises(SystemSpecError, match=r"membrane\[0\]: the system carries the 1D rungs"):
        parse_spec(spec)
    not_ssp = tmp_path / "circuit.toml"
    not_ssp.write_text("[supply]\n")
    assert main(["system", "run", str(not_ssp), "--out", str(tmp_path / "out")]) == 2
    assert "circuit.toml is not an SSP" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
