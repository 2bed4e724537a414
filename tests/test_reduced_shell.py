"""The shell rung (reduced/shell.py) against closed forms and its own limits.

- Mindlin's clamped plate: the small-deflection centre deflection of a disc
  whose director is held at the rim is w0 = p R⁴ / (64 D) (1 + (16/3)(H/R)²),
  with D = μH³/3 (the plane-stress incompressible modulus is 4μ) and the shear
  stiffness μH (the director stays straight, so no shear correction factor).
- As H → 0 at fixed p/H the bending and the thickness of the loaded face vanish
  and the shell becomes the membrane.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from free_pull_in import ZHAO_SUO, element_pull_in

from contractile.scene import load_scene
from contractile.reduced.membrane import MembraneScene
from contractile.reduced.shell import ShellLayout, ShellRung
from contractile.reduced.steady import follow, solve_steady

MU, H, R = 1e4, 0.5e-3, 0.01


def _peak(scene, nodes: int) -> float:
    data = MembraneScene.from_scene(scene, relaxed=True)
    layout = ShellLayout(nodes, False)
    x, _ = follow(ShellRung.of(layout), data, None, "pressure", np.zeros(layout.viscous_states))
    return x[0]


@pytest.mark.validation
@pytest.mark.slow
def test_small_deflection_is_mindlins_clamped_plate():
    """At small deflection the shell rung is Mindlin's clamped plate.

    Source: the clamped circular plate with shear deformation, w0 = pR⁴/(64D)(1 + (16/3)(H/R)²) (Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, 1959; Reissner–Mindlin)
    """
    p = 1e-4  # w/H ~ 1e-4: linear
    peaks = [_peak(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={p}"]), n) for n in (40, 80)]
    exact = p * R**4 / (64 * MU * H**3 / 3) * (1 + 16 / 3 * (H / R) ** 2)
    errors = [abs(w / exact - 1) for w in peaks]
    assert errors[1] < 3e-4 and errors[0] / errors[1] > 3.5  # second order in the element size


@pytest.mark.slow
def test_a_thin_shell_becomes_the_membrane():
    """At fixed p/H (the membrane state of 0.5 mm at 100 Pa) the bending (∝ H³) vanishes,
    and the bottom-face load differs from the mid-surface's by O(H κ): the difference
    from the membrane (both Richardson-extrapolated in N) shrinks in proportion to H."""
    differences = []
    for thickness_mm in (0.025, 0.0125):
        scene = load_scene("circle-isotropic-passive", [f"geometry.thickness_mm={thickness_mm}",
                                                         f"load.pressure_Pa={200 * thickness_mm}"])
        coarse, fine = (solve_steady(scene, n, rung="membrane").x[0] for n in (80, 160))
        shell_coarse, shell_fine = (_peak(scene, n) for n in (80, 160))
        differences.append((shell_fine + (shell_fine - shell_coarse) / 3) / (fine + (fine - coarse) / 3) - 1)
    assert abs(differences[1]) < 5e-4  # measured −6.7e-4 at 25 µm, −3.3e-4 at 12.5 µm
    assert differences[0] / differences[1] == pytest.approx(2.0, rel=0.1)


@pytest.mark.slow
def test_bending_and_the_bottom_face_load_make_the_sheet_stiffer_than_the_membrane():
    scene = load_scene("circle-isotropic-passive")
    assert _peak(scene, 40) < solve_steady(scene, 80, rung="membrane").x[0]


@pytest.mark.validation
def test_a_homogeneous_free_sheet_of_shell_elements_pulls_in_where_the_law_says():
    """The shell's element Function fed a freely, equibiaxially stretched flat state
    (r = λρ, z = 0, β = 0) in nominal mode: its energy is A(λ) + Ẽ² B(λ), so free
    equilibrium is Ẽ² = −A'(λ)/B'(λ), whose maximum is the pull-in. The law's own
    value (contractile.verification): Ẽ sqrt(ε0 ε_mr/μ) = sqrt(3/4 · 4^(−1/3))
    at λ = 4^(1/6). The pinned rungs cannot stretch freely; the element can.

    Source: the free equibiaxial sheet's closed-form pull-in, sqrt(3/4 · 4^(−1/3)) at λ = 4^(1/6) (Zhao & Suo 2007)
    """
    ends = ca.DM([0.004, 0.005])

    def energy(stretch, field, params):
        local = ca.vertcat(0, stretch * ends[0], 0, 0, 0, stretch * ends[1], 0, 0)
        return ShellRung.element()(local, ends, H, ca.DM.zeros(2), field, 0, ca.DM.zeros(2), params)[0]

    stretch_at, field_at = element_pull_in(energy)
    assert stretch_at == pytest.approx(ZHAO_SUO[0], rel=1e-5)
    assert field_at == pytest.approx(ZHAO_SUO[1], rel=1e-6)


@pytest.mark.validation
@pytest.mark.slow
def test_a_suction_bulges_the_shell_down_as_far_as_the_pressure_lifts_it():
    """The solid is symmetric under p → −p to 2e-5 (tests/test_fullfield_axisym.py): pushing its
    bottom face and pulling its top face are one load, as J = 1 keeps the volume between them.
    The shell's faces enclose a volume conserved only to order (Hκ)²: 0.20 % at 10 Pa. Without
    the bottom face's closure at the rim it was 0.94 % (docs/reduced.md).

    Source: the symmetry of the clamped sheet's problem under p → −p (a reflection through its mid-plane)
    """
    up, down = (solve_steady(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={p}"]), 40, rung="shell").x[0]
                for p in (10.0, -10.0))
    assert down < 0 < up
    assert abs(-down / up - 1) < 0.005
