"""The sheet rung (reduced/sheet.py) against closed forms, and against the 1D shell.

- The small-deflection circular plate, Reissner–Mindlin: with the director held
  at the rim (the scene's fixed lateral face) w0 = pR⁴/(64D)(1 + (16/3)(H/R)²);
  with it free (simply supported) w0 = pR⁴/(64D)(5 + ν)/(1 + ν) + pR²/(4μH), ν = 1/2,
  D = μH³/3, the shear stiffness μH (the 1D shell's test has the clamped one).
- The free equibiaxial sheet's pull-in from the element's own energy.
- The free sheet with uniform fibers under fiber activation: its stretch along the
  fibers from the law in closed form (transversely isotropic, λ_x = λ_z = λ^(−1/2)).
"""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from free_pull_in import ZHAO_SUO, element_pull_in

from contractile.params import Material
from contractile.results import LimitPointReached
from contractile.reduced.run import run_scene
from contractile.scene import load_scene
from contractile.reduced.sheet import NODE_DOFS, SheetProblem, SheetRung, element_function, step_function
from contractile.reduced.sheet_mesh import circle_mesh, rectangle_mesh
from contractile.reduced.sheet_outputs import peak_position
from contractile.reduced.sheet_run import run_sheet
from contractile.reduced.sheet_steady import newton
from contractile.reduced.sheet_transient import step_response
from contractile.reference import reference_dir
from contractile.reduced.steady import solve_steady

MU, H, R = 1e4, 0.5e-3, 0.01


def _free_except(problem: SheetProblem, held) -> SheetProblem:
    """The problem with exactly the (node, dof) pairs where `held` (n, 5) is True held."""
    return dataclasses.replace(problem, free=np.nonzero(~held.ravel())[0])


def _plate_centre(rings: int, director_held: bool, pressure: float) -> float:
    problem = SheetProblem.from_scene(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={pressure}"]), rings)
    if not director_held:
        held = np.ones((len(problem.mesh.nodes), NODE_DOFS), dtype=bool)
        held.ravel()[problem.free] = False
        held[problem.mesh.pinned, 3:] = False  # the rim's director free: simply supported
        problem = _free_except(problem, held)
    rung = SheetRung(problem)
    x, _, _ = newton(rung, np.zeros(problem.size), 1.0, 0.0)
    centre = int(np.argmin(np.hypot(*problem.mesh.nodes.T)))
    return rung.outputs(x)["u"][centre, 2]


def test_meshes_cover_the_outlines_and_cut_along_the_symmetry_lines():
    for part, copies in (("full", 1), ("half", 2), ("quarter", 4)):
        disc = circle_mesh(R, 16, part)
        assert disc.reference_areas.min() > 0
        # the rim is the regular 64-gon (4 × 16 segments): area (n/2) sin(2π/n) R²
        assert disc.reference_areas.sum() * copies == pytest.approx(32 * np.sin(2 * np.pi / 64) * R**2, rel=1e-12)
        assert disc.pinned.sum() == 64 // copies + (copies > 1) * (1 if copies == 2 else 1)
        plate = rectangle_mesh(0.04, 0.03, 6, 4, part)
        assert plate.reference_areas.sum() * copies == pytest.approx(0.04 * 0.03, rel=1e-12)
        assert plate.pinned.sum() == {"full": 18, "half": 10, "quarter": 5}[part]
    with pytest.raises(ValueError, match="multiple of 3"):
        rectangle_mesh(0.04, 0.03, 5, 4)


@pytest.mark.validation
@pytest.mark.parametrize("director_held", [True, False], ids=["director-held", "simply-supported"])
def test_small_deflection_is_mindlins_circular_plate(director_held):
    """At w/H ~ 1e-4 the sheet rung converges to the Reissner–Mindlin circular plate at second
    order in the element size: −0.65 % at 20 rings, −0.16 % at 40 (director held). Without
    MITC3's tied shear the linear triangle locked: −13.6 % and −3.7 % (docs/reduced.md).

    Source: the circular plate under uniform pressure, clamped w0 = pR⁴/(64D) and simply supported w0 = pR⁴/(64D)(5+ν)/(1+ν), with Reissner–Mindlin's shear deflection pR²/(4κGH) (Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, 1959, §15–16; Wang, Reddy & Lee, Shear Deformable Beams and Plates, 2000, ch. 5)
    """
    p, nu, D = 1e-4, 0.5, MU * H**3 / 3
    if director_held:
        exact = p * R**4 / (64 * D) * (1 + 16 / 3 * (H / R) ** 2)
    else:
        exact = p * R**4 / (64 * D) * (5 + nu) / (1 + nu) + p * R**2 / (4 * MU * H)
    coarse, fine = (_plate_centre(n, director_held, p) for n in (20, 40))
    assert abs(fine / exact - 1) < 2e-3
    assert (coarse / exact - 1) / (fine / exact - 1) > 3.5  # second order
    assert fine + (fine - coarse) / 3 == pytest.approx(exact, rel=3e-4)


@pytest.mark.validation
def test_a_homogeneous_free_sheet_of_sheet_elements_pulls_in_where_the_law_says():
    """One element fed a free equibiaxial stretch u = (λ − 1) X, director normal, in nominal mode:
    its energy is A(λ) + Ẽ² B(λ), free equilibrium Ẽ² = −A'(λ)/B'(λ), the pull-in its maximum.

    Source: the free equibiaxial sheet's closed-form pull-in, Ẽ sqrt(ε0 ε_mr/μ) = sqrt(3/4 · 4^(−1/3)) at λ = 4^(1/6) (Zhao & Suo 2007)
    """
    corners = np.array([0.001, 0.002, 0.004, 0.0025, 0.0015, 0.005])

    def energy(stretch, field, params):
        loc = ca.vertcat(*[v for i in range(3) for v in ((stretch - 1) * corners[2 * i], (stretch - 1) * corners[2 * i + 1], 0, 0, 0)])
        return element_function()(loc, corners, H, ca.DM.zeros(2), field, 0, ca.DM.zeros(2), params, 0)[0]

    stretch_at, field_at = element_pull_in(energy)
    assert stretch_at == pytest.approx(ZHAO_SUO[0], rel=1e-5)
    assert field_at == pytest.approx(ZHAO_SUO[1], rel=1e-6)


@pytest.mark.validation
def test_a_free_fiber_sheet_contracts_along_its_fibers_as_the_law_says():
    """A free rectangle (a quarter, on its symmetry lines; flat: u_z, a, b held) with y-fibers
    everywhere under a fiber field of 10 MV/m, relaxed: the mesh's stretch along y, across x and
    through the thickness are those of the homogeneous closed form
    μ(λ − λ⁻²) + μ_feq (λ² − 1) λ + ε0 ε_fr Ẽf² λ = 0, λ_x = λ_z = λ^(−1/2).

    Source: the incompressible transversely isotropic sheet in uniaxial free contraction (closed form of docs/theory.md §2's energy; Holzapfel, Nonlinear Solid Mechanics, 2000, §6.7)
    """
    scene = load_scene("rect-a")
    problem = SheetProblem.from_scene(scene, 6)
    m = len(problem.mesh.triangles)
    problem = dataclasses.replace(problem, a0=np.tile([0.0, 1.0], (m, 1)), fiber_field=np.full(m, 10e6),
                                  matrix_field=np.zeros(m), pressure=0.0)
    mesh = problem.mesh
    held = np.zeros((len(mesh.nodes), NODE_DOFS), dtype=bool)
    held[:, 2:] = True  # flat
    held[mesh.on_x_axis, 1] = True
    held[mesh.on_y_axis, 0] = True
    problem = _free_except(problem, held)
    rung = SheetRung(problem)
    x, _, _ = newton(rung, np.zeros(problem.size), 0.0, 1.0)
    out = rung.outputs(x, 0.0, 1.0)
    corner = int(np.argmax(mesh.nodes[:, 0] + mesh.nodes[:, 1]))
    stretch_y = 1 + out["u"][corner, 1] / mesh.nodes[corner, 1]
    stretch_x = 1 + out["u"][corner, 0] / mesh.nodes[corner, 0]
    mu, mu_f, tension = 1e4, 1e4, 8.85e-12 * 2.7 * 10e6**2
    exact = brentq(lambda s: mu * (s - s**-2) + mu_f * (s**2 - 1) * s + tension * s, 0.5, 1.0)
    assert exact < 0.97  # the fibers pull: a few per cent of contraction
    assert stretch_y == pytest.approx(exact, rel=1e-9)
    assert stretch_x == pytest.approx(exact**-0.5, rel=1e-9)
    assert out["stretch3"] == pytest.approx(np.full(m, exact**-0.5), rel=1e-9)


def test_the_peak_position_of_a_quadratic_dome_is_its_top():
    mesh = circle_mesh(R, 12, "half")
    x, y = mesh.nodes.T
    w = 1e-3 - ((x + 0.0021) ** 2 + 2 * y**2)  # the top at (−2.1 mm, 0), between nodes
    assert peak_position(mesh, w) == pytest.approx([-0.0021, 0.0], abs=1e-9)


@pytest.mark.consistency
def test_the_sheet_is_the_1d_shell_on_an_axisymmetric_scene():
    """The isotropic disc on 20 rings against the 1D shell at N = 80 (the goal: 0.5 %)."""
    scene = load_scene("circle-isotropic-passive")
    shell = solve_steady(scene, 80).x[0]
    assert run_sheet(scene, 20)["peak_deflection_m"] == pytest.approx(shell, rel=5e-3)


@pytest.mark.consistency
@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-isotropic-passive", "circle-radial-fiber12", "circle-circumferential-fiber12",
                                  "circle-radial-passive", "circle-spiral45-fiber12"])
def test_the_sheet_at_its_default_resolution_is_the_1d_shell(name):
    """Every axisymmetric kind of catalog scene (isotropic, radial, circumferential, spiral) on the sheet's default 40 rings within 0.5 % of the 1D shell at N = 80."""
    scene = load_scene(name)
    assert run_sheet(scene)["peak_deflection_m"] == pytest.approx(solve_steady(scene, 80).x[0], rel=5e-3)


@pytest.mark.consistency
@pytest.mark.slow
def test_the_sheet_pulls_in_where_the_1d_shell_does():
    """circle-isotropic-matrix10-voltage (nominal field): the sheet at its default 40 rings meets the
    pull-in within 0.5 % of the 1D shell at N = 80, and reports it as the 1D rungs do."""
    scene = load_scene("circle-isotropic-matrix10-voltage")
    with pytest.raises(LimitPointReached) as shell:
        run_scene(scene, None, rung="shell", nodes=80)
    with pytest.raises(LimitPointReached) as sheet:
        run_sheet(scene)
    assert sheet.value.kind == shell.value.kind == "pull-in"
    assert sheet.value.critical_load == pytest.approx(shell.value.critical_load, rel=5e-3)


@pytest.mark.validation
@pytest.mark.slow
@pytest.mark.parametrize("rings", [8, 20, None], ids=["8-rings-the-fmus", "20-rings", "default"])
def test_the_sheet_pulls_in_where_the_solid_does(rings):
    """circle-isotropic-matrix10-voltage: the sheet's pull-in field within 1 % of the committed
    full-field reference's (issue 31's goal) at the FMU's 8 rings, at 20 and at the default 40.
    With the director's gradient taken at the mean director, 16 and 20 rings stopped several per
    cent earlier (docs/reduced.md, docs/data/sheet_pull_in.json).

    Source: reference/fullfield/circle-isotropic-matrix10-voltage.json, the pull-in of the axisymmetric finite-strain solid (fullfield/, scikit-fem; another method: a solid through the thickness, no shell kinematics)
    """
    reference = json.loads((reference_dir() / "circle-isotropic-matrix10-voltage.json").read_text())["data"]
    with pytest.raises(LimitPointReached) as sheet:
        run_sheet(load_scene("circle-isotropic-matrix10-voltage"), rings)
    assert sheet.value.kind == reference["kind"] == "pull-in"
    assert sheet.value.critical_load == pytest.approx(reference["critical_load"], rel=1e-2)


def test_an_element_resists_every_motion_of_its_directors():
    """The flat element, its displacements held: the 6×6 tangent in its three directors (a, b) is
    positive definite, its smallest eigenvalue of the bending's order, above 0.1 (H/h)² of the
    largest (the shear's; h the element's size). Without the rotational part of MITC3's tied
    shear (reduced/sheet.py _rotational_shear_energy) the smallest is at round-off: one motion of
    the directors is free."""
    corners = np.array([0.001, 0.002, 0.004, 0.0025, 0.0015, 0.005])
    (ux, uy), (vx, vy) = corners[2:4] - corners[:2], corners[4:] - corners[:2]
    size = np.sqrt(abs(ux * vy - uy * vx))  # √(2 × area)
    params = Material().law_vector("nominal")
    jacobian = element_function()(np.zeros(15), corners, H, [1.0, 0.0], 0.0, 0.0, np.zeros(2), params, 0.0)[2]
    rotations = [5 * i + k for i in range(3) for k in (3, 4)]
    block = np.array(jacobian).reshape(15, 15, order="F")[np.ix_(rotations, rotations)]
    eigenvalues = np.linalg.eigvalsh((block + block.T) / 2)
    assert eigenvalues[0] > 0.1 * (H / size) ** 2 * eigenvalues[-1]


def test_the_backward_euler_step_with_h_zero_is_the_element_at_fixed_q():
    """step_function at h = 0 holds q = q_n, so its residual and Jacobian are element_function's."""
    rng = np.random.default_rng(4)
    loc = rng.normal(scale=2e-4, size=15)
    corners = np.array([0.001, 0.002, 0.004, 0.0025, 0.0015, 0.005])
    q_n = np.array([0.02, -0.01])
    params = Material().law_vector("true")
    args = (loc, corners, H, [0.6, 0.8], 5e6, 8e6)
    fixed = element_function()(*args, q_n, params, 50.0)
    stepped = step_function()(*args, q_n, params, 50.0, 0.0)
    assert np.array(stepped[2]).ravel() == pytest.approx(q_n, abs=1e-15)
    assert np.array(stepped[0]).ravel() == pytest.approx(np.array(fixed[1]).ravel(), rel=1e-12, abs=1e-18)
    assert np.array(stepped[1]).ravel() == pytest.approx(np.array(fixed[2]).ravel(), rel=1e-10, abs=1e-12)


@pytest.mark.consistency
@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-fiber12", "circle-matrix10"])
def test_the_sheets_time_response_is_the_3d_solids(name):
    """The time protocol on 20 rings against the committed 3D transient reference (the same law, another
    model): the instantaneous fraction within 0.5 %, the normalized response within 0.02 at every
    time of the reference (the issue's goals; measured 0.03-0.08 % and 1e-3, docs/reduced.md)."""
    scene = load_scene(name, ["protocol.steady=false"])
    run = step_response(scene, 20)
    ref = json.loads((reference_dir() / f"{name}-transient.json").read_text())["data"]
    t, w = np.array(ref["time"]["t_s"]), np.array(ref["time"]["peak_deflection_m"])
    before, final = w[1], ref["final_relaxed_peak_deflection_m"]
    mine = (np.interp(t[2:], run["t_s"][2:], run["peak_m"][2:]) - run["w_before_m"]) / (run["w_final_m"] - run["w_before_m"])
    assert run["instant_fraction"] == pytest.approx(ref["instant_fraction"], rel=5e-3)
    assert np.abs(mine - (w[2:] - before) / (final - before)).max() < 0.02
