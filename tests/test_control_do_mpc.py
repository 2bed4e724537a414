"""contractile.control.do_mpc_model: a rung in do-mpc's convention, named as in the FMU.

do-mpc is optional (pip install "contractile[control]"): without it these tests skip, saying so.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

with warnings.catch_warnings():  # do-mpc warns at import about its optional features (ONNX, opcua, torch)
    warnings.simplefilter("ignore")
    do_mpc = pytest.importorskip("do_mpc", reason="do-mpc is not installed: pip install \"contractile[control]\"")

from contractile.control.do_mpc_model import (default_parameters, do_mpc_model, initial_state,  # noqa: E402
                                              shape_in_model_order)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model(scene):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return do_mpc_model(scene, "membrane", 8)


def test_the_names_are_the_fmus(scene, model):
    """States q[i], inputs and parameters: the names and order of the FMU's modelDescription variables
    (fmu.description.variables, which writes it), the outputs as do-mpc expressions."""
    from contractile.fmu.description import variables
    from contractile.reduced.codegen import generate

    fmu = variables(generate(scene, 8, "membrane"))
    assert [v for v in model.x.keys()] == [v["name"] for v in fmu if v.get("state")]
    assert [v for v in model.u.keys() if v != "default"] == [v["name"] for v in fmu if v["causality"] == "input"]
    assert [v for v in model.p.keys() if v != "default"] == [v["name"] for v in fmu if v["causality"] == "parameter"]
    assert {"peak_deflection", "volume", "min_principal_stress"} <= set(model.aux.keys())
    assert default_parameters(scene)["radius"] == pytest.approx(scene.geometry.radius_m)


@pytest.mark.consistency
def test_the_do_mpc_dae_is_the_reduced_dae(scene, model):
    """do_mpc_model (from the FMU's generated Functions, reduced.codegen) against reduced.dae's
    ReducedModel (another assembly of the same equations): at the relaxed passive state its rates and
    equilibrium vanish, and one sample under fields of (6, 4) MV/m later (the state of a backward-Euler
    step of the controller's model) its rates are the ReducedModel's ode to 1e-8 and its equilibrium
    holds to 1e-8."""
    from contractile.control.model import sampled

    p = np.array([default_parameters(scene)[k] for k in model.p.keys() if k != "default"])
    dae = ca.Function("dae", [model.x, model.z, model.u, model.p], [model._rhs, model._alg])
    x0, z0 = initial_state(scene)
    rhs, alg = (np.array(v).ravel() for v in dae(x0, z0, [100.0, 0.0, 0.0], p))
    assert np.abs(rhs).max() < 1e-10 and np.abs(alg).max() < 1e-10
    s = sampled(scene, "membrane", 8, 0.02)
    fields = np.array([6.0, 4.0])
    x, zeta = s.step(*s.relaxed_passive(), fields, 100.0, np.zeros(2))
    reference_rate = np.array(s.model.ode(x, zeta * s.z_scale, np.r_[100.0, 1e6 * fields])).ravel()
    rhs, alg = (np.array(v).ravel() for v in dae(x, shape_in_model_order(scene, "membrane", 8, zeta),
                                                   np.r_[100.0, 1e6 * fields], p))
    assert np.abs(reference_rate).max() > 1e-3  # the sheet is relaxing: a real rate to compare
    assert rhs == pytest.approx(reference_rate, abs=1e-8)
    assert np.abs(alg).max() < 1e-8


@pytest.mark.slow
def test_the_example_runs_do_mpcs_mpc_on_the_fmu(tmp_path):
    """examples/control_do_mpc.py for 1 s (it builds the membrane FMU): do-mpc's MPC tracks the demo's
    first step within 20 um RMS over the run."""
    out = tmp_path / "do_mpc.json"
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "control_do_mpc.py"), "--duration", "1.0",
                           "--out", str(out)], capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import json

    figures = json.loads(out.read_text())
    assert figures["rms_error_mm"] < 0.02
