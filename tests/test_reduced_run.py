"""`contractile run --model reduced`: results, limit points, refusals."""

import json

import pytest

from contractile import cli
from contractile.results import read_result


def test_spiral_scene_gives_a_valid_result(tmp_path):
    assert cli.main(["run", "circle-spiral30-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert result["model"] == "reduced" and result["size"] == {"count": 3 * 40 - 1, "unit": "states"}
    assert result["twist_center_deg"] > 1.0
    assert 1e-7 < result["volume_m3"] < 1e-6
    assert result["centerline"]["x_m"][0] == pytest.approx(-0.01)


def test_circumferential_activation_leaves_almost_no_hoop_stress(tmp_path):
    """The membrane becomes a cone whose smallest principal (hoop) stress is ~0 (issue 4's known fact)."""
    assert cli.main(["run", "circle-circumferential-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)]) == 0
    passive_dir = tmp_path / "passive"
    assert cli.main(["run", "circle-circumferential-passive", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(passive_dir)]) == 0
    active, passive = read_result(tmp_path), read_result(passive_dir)
    assert abs(active["min_principal_stress_Pa"]) < 0.05 * passive["min_principal_stress_Pa"]


def test_voltage_scene_pulls_in_below_10_MV_per_m(tmp_path, capsys):
    status = cli.main(["run", "circle-isotropic-matrix10-voltage", "--model", "reduced", "--rung", "membrane", "--nodes", "40", "--out", str(tmp_path)])
    assert status == 3
    assert any(line.startswith("limit point: pull-in at ") for line in capsys.readouterr().out.splitlines())
    limit = json.loads((tmp_path / "limit.json").read_text())
    assert 8e6 < limit["critical_load"] < 10e6
    assert limit["last_state"]["peak_deflection_m"] > 3e-3


@pytest.mark.parametrize("scene, override, message", [
    ("circle-fiber12", [], "the reduced model is axisymmetric"),
    ("rect-a", [], "the reduced model is axisymmetric"),
    ("circle-spiral45-fiber12", ["--rung", "plate"], "--rung must be one of cap, membrane, shell"),
    ("circle-spiral45-fiber12", ["--set", "protocol.inertia=true"], "quasi-static"),
])
def test_what_the_reduced_model_cannot_do_is_refused(scene, override, message, tmp_path, capsys):
    assert cli.main(["run", scene, "--model", "reduced", *override, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "result.json").exists()


def test_time_protocol_gives_a_step_response(tmp_path):
    assert cli.main(["run", "circle-spiral45-fiber12", "--model", "reduced", "--rung", "membrane", "--nodes", "40",
                     "--set", "protocol.steady=false", "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert 0.5 < result["instant_fraction"] < 1 and result["t90_s"] > 0
    assert result["time"]["peak_deflection_m"][-1] == pytest.approx(result["final_relaxed_peak_deflection_m"], rel=1e-4)
    assert result["size"]["count"] == (3 * 40 - 1) + 40  # membrane unknowns + one viscous state per element
