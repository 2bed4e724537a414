"""The full-field time protocol on the coarse disc."""

import numpy as np
import pytest

from contractile import cli
from contractile.results import read_result
from contractile.scene import load_scene
from contractile.fullfield.steady import solve_steady
from contractile.fullfield.transient import solve_transient


@pytest.fixture(scope="module")
def matrix_step():
    return solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse")


def test_step_response_relaxes_to_the_steady_state(matrix_step):
    steady = solve_steady(load_scene("circle-matrix10"), "coarse").peak_deflection_m
    assert matrix_step.metrics["final_relaxed_peak_deflection_m"] == pytest.approx(steady, rel=1e-8)
    # 12 η̄ after the step the response has relaxed to within e^-12 of the change
    change = steady - matrix_step.peak_m[0]
    assert abs(matrix_step.peak_m[-1] - steady) < 1e-4 * abs(change)


def test_matrix_step_is_partly_instantaneous_then_viscous(matrix_step):
    m = matrix_step.metrics
    assert 0.5 < m["instant_fraction"] < 1.0
    assert m["t90_s"] > 0 and m["t90_s"] >= m["t63_s"]
    w = np.array(matrix_step.peak_m[2:])
    assert np.all(np.diff(w) > -1e-12)  # a monotone approach: no overshoot


def test_time_protocol_converges_in_the_step_size(matrix_step):
    fine = solve_transient(load_scene("circle-matrix10", ["protocol.steady=false"]), "coarse",
                           first_step=0.0025, largest_step=0.0625)
    assert fine.metrics["t90_s"] == pytest.approx(matrix_step.metrics["t90_s"], rel=0.03)
    assert fine.metrics["instant_fraction"] == pytest.approx(matrix_step.metrics["instant_fraction"], rel=1e-9)


def test_transient_run_writes_a_time_series(tmp_path):
    assert cli.main(["run", "circle-fiber12", "--model", "fullfield", "--set", "protocol.steady=false",
                     "--out", str(tmp_path)]) == 0
    result = read_result(tmp_path)
    assert result["time"]["t_s"][0] == 0.0 and result["time"]["t_s"][-1] == pytest.approx(3.5)
    assert result["peak_deflection_m"] < result["time"]["peak_deflection_m"][0]  # fiber activation flattens
    assert (tmp_path / "fields.xdmf").stat().st_size > 0
