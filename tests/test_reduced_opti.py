"""The casadi.Opti recipe of docs/control.md (examples/opti_fiber_field.py) does what it says."""

import numpy as np
import pytest
from sources import load_script


@pytest.fixture(scope="module")
def example():
    return load_script("examples/opti_fiber_field.py")


def test_the_steady_design_hits_the_target_as_the_steady_solver_confirms(example):
    found = example.steady_field("membrane", 8)
    assert 0 < found["field_V_per_m"] < 1e6 * example.FIELD_MAX_MV_PER_M
    assert found["opti_peak_m"] == pytest.approx(example.TARGET_M, rel=1e-6)
    assert found["steady_peak_m"] == pytest.approx(example.TARGET_M, rel=1e-6)
    assert found["pullin_margin"] > 0


def test_the_field_trajectory_holds_the_target_and_idas_agrees_to_the_discretisation(example):
    times, fields, opti_peaks, replay = example.field_trajectory("membrane", 8, intervals=12, substeps=4)
    held = times >= 0.5
    assert np.abs(opti_peaks[held] - example.TARGET_M).max() < 1e-3 * example.TARGET_M
    assert np.abs(replay - opti_peaks).max() < 2e-3 * example.TARGET_M  # backward Euler at h = 12.5 ms
    assert fields[-1] < fields[0]  # the viscous branch relaxes: the field eases off
