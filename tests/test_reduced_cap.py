"""The cap rung (reduced/cap.py) against its own closed forms, written out by hand here.

For the isotropic neo-Hookean cap, W = μ/2 (2λ² + λ⁻⁴ − 3) with λ² = 1 + h²/R², and
dΠ/dh = 0 gives p(h) = π R² H (dW/dh) / (dV/dh), V = π h (3R² + h²)/6: a scalar
equation solved by brentq, and its maximum by a bounded scalar search.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from contractile.results import LimitPointReached
from contractile.scene import load_scene
from contractile.reduced.cap import small_pressure_height
from contractile.reduced.run import run_scene
from contractile.reduced.steady import solve_steady

MU, H, R = 1e4, 0.5e-3, 0.01


def pressure_of_height(h: float) -> float:
    stretch2 = 1 + h * h / R**2
    dW_dstretch2 = MU / 2 * (2 - 2 * stretch2**-3)
    return np.pi * R**2 * H * dW_dstretch2 * (2 * h / R**2) / (np.pi * (R**2 + h * h) / 2)


def pressure_maximum() -> tuple[float, float]:
    best = minimize_scalar(lambda h: -pressure_of_height(h), bounds=(1e-4, 0.05), method="bounded",
                           options={"xatol": 1e-12})
    return -best.fun, best.x


@pytest.mark.validation
@pytest.mark.parametrize("pressure", [10.0, 100.0, 500.0])
def test_cap_height_is_the_closed_form_equilibrium(pressure):
    """The cap rung's height is the closed-form equilibrium of a spherical cap.

    Source: the spherical cap's closed-form equilibrium, derived by hand in docs/theory.md §7 (uniform equibiaxial stretch of a neo-Hookean sheet)
    """
    scene = load_scene("circle-isotropic-passive", [f"load.pressure_Pa={pressure}"])
    h = solve_steady(scene, rung="cap").x[0]
    expected = brentq(lambda x: pressure_of_height(x) - pressure, 1e-7, pressure_maximum()[1])
    assert h == pytest.approx(expected, rel=1e-10)


@pytest.mark.validation
def test_cap_small_pressure_limit():
    """h → (p R⁴ / (12 μ H))^(1/3); the relative difference shrinks like (h/R)².

    Source: the small-pressure limit of the cap's closed form, h = (p R⁴/(12 μ H))^(1/3)
    """
    errors = []
    for pressure in (1.0, 0.01):
        scene = load_scene("circle-isotropic-passive", [f"load.pressure_Pa={pressure}"])
        h = solve_steady(scene, rung="cap").x[0]
        errors.append(abs(h / small_pressure_height(pressure, R, H, MU) - 1))
    assert errors[1] < 3e-4 and errors[0] / errors[1] > 15  # (100)^(2/3) = 21.5


@pytest.mark.validation
def test_cap_snap_through_at_the_closed_form_pressure_maximum(tmp_path):
    """The cap rung meets its snap-through at the closed form's pressure maximum.

    Source: the maximum of the cap's closed-form pressure–height curve
    """
    p_max, h_at = pressure_maximum()
    scene = load_scene("circle-isotropic-passive", ["load.pressure_Pa=1200"])
    with pytest.raises(LimitPointReached) as limit:
        run_scene(scene, tmp_path, rung="cap")
    assert limit.value.kind == "snap-through"
    assert limit.value.critical_load == pytest.approx(p_max, rel=1e-3)
    assert limit.value.last_state["peak_deflection_m"] == pytest.approx(h_at, rel=0.05)


def test_cap_sees_the_stretch_not_the_fiber_direction():
    """Its uniform equibiaxial stretch gives every fiber the same I4: radial and
    circumferential fibers give one answer (why its error is large; docs/validation.md)."""
    radial = solve_steady(load_scene("circle-radial-fiber12"), rung="cap").x[0]
    circumferential = solve_steady(load_scene("circle-circumferential-fiber12"), rung="cap").x[0]
    assert radial == pytest.approx(circumferential, rel=1e-12)
