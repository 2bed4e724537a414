"""result.json / limit.json: complete, finite, atomic."""

import json
import math
import re

import numpy as np
import pytest

from contractile import results


def a_result(**changes):
    result = {
        "scene": "circle-passive", "model": "reduced",
        "peak_deflection_m": 2.1e-3, "volume_m3": 3.3e-7, "twist_center_deg": 0.0,
        "min_principal_stress_Pa": 120.0,
        "centerline": {"x_m": np.linspace(-0.01, 0.01, 5), "w_m": np.zeros(5)},
        "time": None, "t63_s": None, "t90_s": None, "instant_fraction": None,
        "wall_s": 0.01, "size": {"count": 42, "unit": "states"}, "versions": results.versions(),
    }
    result.update(changes)
    return result


def test_result_round_trips(tmp_path):
    path = results.write_result(tmp_path, a_result())
    back = results.read_result(tmp_path)
    assert path.name == "result.json"
    assert back["peak_deflection_m"] == 2.1e-3
    assert back["centerline"]["x_m"][0] == -0.01
    assert "casadi" in back["versions"]


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"peak_deflection_m": math.nan}, "peak_deflection_m is nan"),
        ({"centerline": {"x_m": [0.0], "w_m": [math.inf]}}, "centerline.w_m[0] is inf"),
        ({"volume_m3": None}, "volume_m3 must not be null"),
        ({"size": {"count": 3.5, "unit": "dofs"}}, "size must be"),
        ({"time": {"t_s": [0.0]}}, "time.peak_deflection_m is missing"),
        ({"model": 3}, "model must be a string"),
    ],
)
def test_bad_result_is_refused_and_nothing_is_written(tmp_path, changes, message):
    with pytest.raises(results.ResultError, match=re.escape(message)):
        results.write_result(tmp_path, a_result(**changes))
    assert list(tmp_path.iterdir()) == []


def test_missing_key_is_named(tmp_path):
    result = a_result()
    del result["t63_s"]
    with pytest.raises(results.ResultError, match="t63_s is missing"):
        results.write_result(tmp_path, result)


def test_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    results.write_result(tmp_path, a_result())
    before = (tmp_path / "result.json").read_text()

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(results.os, "replace", fail)
    with pytest.raises(OSError):
        results.write_result(tmp_path, a_result(peak_deflection_m=5e-3))
    assert (tmp_path / "result.json").read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_limit_point_line_and_file(tmp_path):
    limit = results.LimitPointReached("pull-in", 8.734e6, {"peak_deflection_m": 3e-3}, "det of the tangent changed sign")
    assert limit.line() == "limit point: pull-in at 8.734 MV/m"
    assert results.LimitPointReached("snap-through", 512.5, {}).line() == "limit point: snap-through at 512.5 Pa"
    data = json.loads(results.write_limit(tmp_path, "circle-matrix10-voltage", "reduced", limit).read_text())
    assert data["critical_load"] == 8.734e6 and data["critical_load_unit"] == "V/m"
    assert data["last_state"]["peak_deflection_m"] == 3e-3
    with pytest.raises(ValueError, match="limit point kind"):
        results.LimitPointReached("buckling", 1.0, {})
