"""The shell rung (reduced/shell.py) against closed forms and its own limits.

- Linear plate theory: a simply supported disc under p deflects
  w0 = (5 + ν)/(1 + ν) p R⁴ / (64 D), and a clamped one p R⁴ / (64 D), with
  D = μH³/3 and ν = 1/2 for the incompressible plane-stress law.
- As H → 0 at fixed p/H the bending and the thickness of the loaded face vanish
  and the shell becomes the membrane.
"""

from __future__ import annotations

import numpy as np
import pytest

from contractile.scene import load_scene
from reduced.membrane import MembraneScene
from reduced.shell import ShellLayout, ShellRung
from reduced.steady import follow, solve_steady

MU, H, R = 1e4, 0.5e-3, 0.01


def _peak(scene, layout) -> float:
    data = MembraneScene.from_scene(scene, relaxed=True)
    x, _ = follow(ShellRung.of(layout), data, None, "pressure", np.zeros(layout.nodes))
    return x[0]


@pytest.mark.parametrize("clamped,coefficient", [(False, 5.5 / 1.5), (True, 1.0)])
def test_small_deflection_is_linear_plate_theory(clamped, coefficient):
    p = 1e-4  # w/H ~ 3e-4: linear
    peak = _peak(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={p}"]), ShellLayout(10, False, clamped=clamped))
    assert peak == pytest.approx(coefficient * p * R**4 / (64 * MU * H**3 / 3), rel=1e-4)


def test_a_thin_shell_becomes_the_membrane():
    """At fixed p/H (the membrane state of 0.5 mm at 100 Pa) the bending (∝ H³) vanishes,
    and the bottom-face load differs from the mid-surface's by O(H κ): the difference
    from the membrane (Richardson-extrapolated in N) shrinks in proportion to H."""
    differences = []
    for thickness_mm in (0.05, 0.025):
        scene = load_scene("circle-isotropic-passive", [f"geometry.thickness_mm={thickness_mm}",
                                                         f"load.pressure_Pa={200 * thickness_mm}"])
        coarse, fine = (solve_steady(scene, n, rung="membrane").x[0] for n in (80, 160))
        membrane = fine + (fine - coarse) / 3
        differences.append(_peak(scene, ShellLayout(10, False, clamped=False)) / membrane - 1)
    assert abs(differences[1]) < 2e-4
    assert differences[0] / differences[1] == pytest.approx(2.0, rel=0.25)


def test_bending_stiffens_the_sheet_and_the_clamp_more():
    """At 100 Pa the clamped rim (MODEL.md's fixed lateral face) is stiffer than the pinned one."""
    scene = load_scene("circle-isotropic-passive")
    clamped = _peak(scene, ShellLayout(10, False))
    pinned = _peak(scene, ShellLayout(10, False, clamped=False))
    assert clamped < pinned
