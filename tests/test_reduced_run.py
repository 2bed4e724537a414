"""`contractile run --model reduced`: results, limit points, refusals."""

import json

import pytest

from classical_membrane import classical_pull_in_V_per_m

from contractile.app import cli
from contractile.results import read_result


@pytest.mark.slow
def test_spiral_scene_gives_a_valid_result(tmp_path):
    """The volume is the one the rung's own meridian encloses: by Pappus, 2π times the first moment
    about the axis of the polygon (axis, meridian (r, z), base), from Green's theorem, a formula
    the rung does not use (it sums frustums). Both are exact for a polygon: equal to round-off.
    (No closed form exists for this activated spiral sheet; against the classical membrane the
    rung's volume is checked on the isotropic sheet: 4.2856e-7 m³ at N = 40, classical 4.2860e-7.)"""
    import numpy as np

    from contractile.scene import load_scene
    from contractile.reduced.steady import solve_steady

    assert cli.main(["run", "circle-spiral30-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert result["model"] == "reduced" and result["size"] == {"count": 3 * 40 - 1, "unit": "states"}
    assert result["twist_center_deg"] > 1.0
    profile = solve_steady(load_scene("circle-spiral30-fiber12"), 40, rung="membrane").profile()
    r, z = (np.concatenate([[0.0], profile[key], [0.0]]) for key in ("r", "z"))
    assert r[1] == 0.0 and z[-2] == 0.0  # the meridian runs from the axis to the rim
    moment = np.sum((r[:-1] + r[1:]) * (r[:-1] * z[1:] - r[1:] * z[:-1])) / 6
    assert result["volume_m3"] == pytest.approx(2 * np.pi * abs(moment), rel=1e-12)
    assert result["centerline"]["x_m"][0] == pytest.approx(-0.01)


@pytest.mark.slow
def test_circumferential_activation_leaves_almost_no_hoop_stress(tmp_path):
    """The membrane becomes a cone whose smallest principal (hoop) stress is ~0."""
    assert cli.main(["run", "circle-circumferential-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)]) == 0
    passive_dir = tmp_path / "passive"
    assert cli.main(["run", "circle-circumferential-passive", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(passive_dir)]) == 0
    active, passive = read_result(tmp_path), read_result(passive_dir)
    assert abs(active["min_principal_stress_Pa"]) < 0.05 * passive["min_principal_stress_Pa"]


@pytest.mark.validation
@pytest.mark.slow
def test_voltage_scene_pulls_in_at_the_classical_membranes_field(tmp_path, capsys):
    """The membrane rung at N = 40 against the classical membrane's pull-in, 9.7174 MV/m
    (tests/classical_membrane.py): measured −5e-5, its second-order discretisation error.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law (its pull-in field, 9.7174 MV/m)
    """
    status = cli.main(["run", "circle-isotropic-matrix10-voltage", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)])
    assert status == 3
    assert any(line.startswith("limit point: pull-in at ") for line in capsys.readouterr().out.splitlines())
    limit = json.loads((tmp_path / "limit.json").read_text())
    assert limit["critical_load"] == pytest.approx(classical_pull_in_V_per_m(), rel=1e-4)
    assert limit["last_state"]["peak_deflection_m"] > 3e-3


@pytest.mark.parametrize("scene, override, message", [
    ("circle-fiber12", ["--rung", "shell"], "the reduced model is axisymmetric"),
    ("rect-a", ["--rung", "membrane"], "the reduced model is axisymmetric"),
    ("rect-a", ["--nodes", "3"], "must be an integer >= 4"),
    ("circle-zones-a", ["--past-limit", "3"], "options of the 1D rungs, not of the sheet rung"),
    ("circle-spiral45-fiber12", ["--rung", "plate"], "--rung must be one of cap, membrane, shell"),
    ("circle-isotropic-passive", ["--rung", "membrane", "--set", "load.pressure_Pa=0"],
     "load.pressure_Pa = 0 Pa must be >= 1e-06 Pa for the membrane rung: without bending stiffness"),
    ("circle-isotropic-passive", ["--rung", "cap", "--set", "load.pressure_Pa=1e-7"],
     "load.pressure_Pa = 1e-07 Pa must be >= 1e-06 Pa for the cap rung: without bending stiffness"),
    ("circle-isotropic-passive", ["--rung", "membrane", "--set", "load.pressure_Pa=-10"],
     "a suction -p is the mirror image of +p"),
])
def test_what_the_reduced_model_cannot_do_is_refused(scene, override, message, tmp_path, capsys):
    assert cli.main(["run", scene, "--model", "reduced", *override, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "result.json").exists()


@pytest.mark.parametrize("scene, nodes, part", [("circle-zones-a", "8", "half"), ("rect-c", "12", "full")])
def test_a_scene_that_is_not_axisymmetric_runs_on_the_sheet_rung(scene, nodes, part, tmp_path):
    assert cli.main(["run", scene, "--model", "reduced", "--nodes", nodes, "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert result["solver"]["rung"] == "sheet" and result["solver"]["mesh"]["part"] == part
    assert result["peak_deflection_m"] > 0 and result["volume_m3"] > 0
    assert result["centerline"]["x_m"][0] == pytest.approx(-result["centerline"]["x_m"][-1])


@pytest.mark.slow
def test_time_protocol_gives_a_step_response(tmp_path):
    assert cli.main(["run", "circle-spiral45-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40",
                     "--set", "protocol.steady=false", "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert 0.5 < result["instant_fraction"] < 1 and result["t90_s"] > 0
    assert result["time"]["peak_deflection_m"][-1] == pytest.approx(result["final_relaxed_peak_deflection_m"], rel=1e-4)
    assert result["size"]["count"] == (3 * 40 - 1) + 40  # membrane unknowns + one viscous state per element


def test_the_generated_model_takes_the_laws_parameter_vector_from_params():
    """reduced.codegen builds the law's p with params.law_parameters, so the scene's kappa_ratio and the
    material's ε0 reach it (it had 10³ μ and the default ε0). κ cannot act there (every rung has J = 1,
    Ψ_vol ≡ 0), so the check is that p equals Material.law_vector."""
    import numpy as np

    from contractile.law import FIELD_MODES, field_mode_flag
    from contractile.reduced.codegen import PARAMETERS, law_vector_of, theta_of
    from contractile.scene import load_scene

    scene = load_scene("circle-spiral45-fiber12", ["material.kappa_ratio=50"])
    material = scene.material.replace(eps0_F_per_m=9e-12)
    theta = dict(zip((p.name for p in PARAMETERS), theta_of(scene)))
    for mode in FIELD_MODES:
        p = np.array(law_vector_of(theta, material, field_mode_flag(mode))).ravel()
        assert np.array_equal(p, material.law_vector(mode)) and p[3] == 50 * material.mu_Pa


def test_inputs_and_outputs_are_named_once_for_the_dae_the_generated_c_and_the_fmu(tmp_path):
    from contractile.fmu.interface import INPUTS, OUTPUTS
    from contractile.reduced.codegen import generate, write_sources
    from contractile.reduced.dae import build
    from contractile.reduced.ladder import INPUT_NAMES, OUTPUT_NAMES
    from contractile.scene import load_scene

    scene = load_scene("circle-radial-fiber12")
    model = generate(scene, rung="cap")
    write_sources(model, tmp_path)
    header = (tmp_path / "model_data.h").read_text()
    assert model.function("gen_outputs").numel_out(0) == len(OUTPUT_NAMES)
    assert '#define CX_INPUT_NAMES {"pressure", "matrix_field", "fiber_field"}' in header
    assert "#define CX_OUT_MIN_PRINCIPAL_STRESS 4" in header and "#define CX_IN_PRESSURE 0" in header
    assert tuple(name for name, *_ in INPUTS) == INPUT_NAMES == build(scene, rung="cap").input_names
    assert tuple(name for name, *_ in OUTPUTS[:len(OUTPUT_NAMES)]) == OUTPUT_NAMES
