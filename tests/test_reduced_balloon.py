"""The membrane rung's pressure–height curve against the classical balloon analysis.

The independent solution is tests/classical_membrane.py's shooting of the
inflated neo-Hookean disc (Adkins & Rivlin's problem, in Yang & Feng's form),
here with no field: for each pole stretch λ0, the pressure that closes
r(R) = R; the curve p(λ0) has its maximum where the inflation snaps through.
Nothing here comes from contractile.law.
"""

from __future__ import annotations

import numpy as np
import pytest
from classical_membrane import shoot
from scipy.optimize import brentq, minimize_scalar

from contractile.results import LimitPointReached
from contractile.scene import load_scene
from contractile.reduced.run import run_scene
from contractile.reduced.steady import solve_steady


MU, H, R = 1e4, 0.5e-3, 0.01


def _shoot(l0, p):
    """(λ1, λ2, φ, h) at the rim of the passive membrane."""
    return shoot(l0, p, 0.0, MU, H, R)[:4]


def _pressure(l0):
    return brentq(lambda p: _shoot(l0, p)[1] - 1.0, 1e-3, 5e3, xtol=1e-12)


@pytest.fixture(scope="module")
def classical():
    best = minimize_scalar(lambda l0: -_pressure(l0), bounds=(1.5, 5.0), method="bounded", options={"xatol": 1e-7})
    at_100 = brentq(lambda l0: _pressure(l0) - 100.0, 1.0001, 1.5, xtol=1e-13)
    return {"p_max": -best.fun, "h_at_max": _shoot(best.x, -best.fun)[3], "h_at_100": _shoot(at_100, 100.0)[3]}


@pytest.mark.validation
@pytest.mark.slow
def test_the_shooting_solution_and_the_rung_agree_at_the_bias_pressure(classical):
    """The membrane rung's height at 100 Pa, Richardson-extrapolated from N = 80 and 160, is the classical membrane's to 2e-5.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law
    """
    scene = load_scene("circle-isotropic-passive")
    coarse, fine = (solve_steady(scene, n, rung="membrane").x[0] for n in (80, 160))
    assert fine + (fine - coarse) / 3 == pytest.approx(classical["h_at_100"], rel=2e-5)


@pytest.mark.validation
def test_the_rung_snaps_through_at_the_classical_pressure_maximum(classical, tmp_path):
    """939.59 Pa (p R/(μ H) = 1.879) at a pole stretch of 2.2: the rung at N = 80 stops
    within 1e-4 of it, at the height of the maximum within 1 % (dp/dh = 0 there).

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law
    """
    with pytest.raises(LimitPointReached) as limit:
        run_scene(load_scene("circle-isotropic-passive", ["load.pressure_Pa=1200"]), tmp_path, rung="membrane", nodes=80)
    assert limit.value.kind == "snap-through"
    assert limit.value.critical_load == pytest.approx(classical["p_max"], rel=1e-4)
    assert limit.value.last_state["peak_deflection_m"] == pytest.approx(classical["h_at_max"], rel=0.01)


def _branch_error(nodes: int, tmp_path) -> np.ndarray:
    """Relative pressure error, against the shooting curve at the same apex height, of the
    states the rung traces past the maximum (--past-limit 6), checking their shape on the way."""
    with pytest.raises(LimitPointReached) as limit:
        run_scene(load_scene("circle-isotropic-passive", ["load.pressure_Pa=1200"]), tmp_path, rung="membrane",
                  nodes=nodes, past_limit=6)
    path = limit.value.last_state["past_limit"]
    heights, pressures = np.array(path["peak_deflection_m"]), np.array(path["load"])
    assert path["load_unit"] == "Pa" and not any(path["stable_under_load_control"])
    assert np.all(np.diff(heights) > 0) and np.all(np.diff(pressures) < 0)  # it grows as the pressure falls
    error = []
    for h, p in zip(heights, pressures):
        pole = brentq(lambda l0: _shoot(l0, _pressure(l0))[3] - h, 1.5, 5.0, xtol=1e-12)
        error.append(p / _pressure(pole) - 1)
    return np.array(error)


@pytest.mark.validation
@pytest.mark.slow
def test_past_the_pressure_maximum_the_continued_path_converges_to_the_classical_unstable_branch(tmp_path):
    """Arc-length continuation (reduced/path.py) beyond the maximum, up to 16 % above its height:
    the error against the shooting curve falls 4x from N = 40 to 80 at every point
    (measured 1.4e-4…4.2e-4 and 3.5e-5…1.1e-4): second order, as at the maximum itself.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law
    """
    coarse, fine = _branch_error(40, tmp_path), _branch_error(80, tmp_path)
    order = np.log2(np.abs(coarse) / np.abs(fine))
    assert np.all(order > 1.8), order
    assert np.abs(fine).max() < 2e-4
