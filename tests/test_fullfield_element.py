"""Full-field element, load and solver verification on coarse meshes."""

import numpy as np
import pytest

from contractile.scene import load_scene
from contractile.verification import stresses
from contractile.fullfield.element import POINT_OUTPUTS, element_residual_and_stiffness, point_stiffness_sum
from contractile.fullfield.isochoric import MeanDilatation
from contractile.fullfield.mesh import DISC_LEVELS, mid_surface_columns, sheet_mesh
from contractile.fullfield.model import SolidSheet
from contractile.fullfield.solver import newton


@pytest.fixture(scope="module")
def passive():
    scene = load_scene("circle-passive")
    sheet = sheet_mesh(scene, "coarse")
    return scene, sheet, SolidSheet(scene, sheet, relaxed=True)


def test_disc_mesh_levels_are_valid_and_paper_has_the_seed_size():
    scene = load_scene("circle-passive")
    for level in DISC_LEVELS:
        if level == "paper":
            a, b, nz = DISC_LEVELS[level]
            assert (a * a + 4 * a * b) * nz >= 40460 and nz == 3
            continue
        model = SolidSheet(scene, sheet_mesh(scene, level), relaxed=True)
        assert model.w.min() > 0  # no inverted element
        volume = np.pi * scene.geometry.radius_m**2 * scene.geometry.thickness_m
        assert model.w.sum() == pytest.approx(volume, rel=0.03)


@pytest.mark.validation
def test_patch_test_homogeneous_deformation_gives_the_law_stress_and_no_interior_force(passive):
    """u = (F0 − I) X: every element's stress is the law's P(F0), interior nodes are in equilibrium.

    Source: the patch test (Irons & Razzaque 1972; Zienkiewicz & Taylor, The Finite Element Method, vol. 1, §9): a linear displacement field must give the homogeneous stress and no interior nodal force
    """
    scene, sheet, model = passive
    F0 = np.array([[1.1, 0.05, 0.02], [-0.03, 0.95, 0.04], [0.01, 0.02, 0.97]])
    u = ((model.X @ F0.T) - model.X).ravel()
    F, J, Jbar = model.kinematics(u)
    assert np.allclose(F, F0, atol=1e-12)
    R, _, _ = model.evaluate(u[model.free], np.zeros((model.n_el, model.n_qp)), 0.0, 0.0, 0.0, u_pinned=u)
    lo, hi, _ = mid_surface_columns(sheet)
    interior = np.zeros(model.n_nodes, dtype=bool)
    interior[lo] = True  # the middle node layer of the 2-layer coarse mesh
    interior[sheet.pinned_nodes] = False
    free_nodes = np.nonzero(model.free.reshape(-1, 3)[:, 0])[0]
    R_nodes = np.abs(R.reshape(-1, 3)).max(axis=1)
    P0 = stresses(model.material, F0, [0.0, 1.0, 0.0], relaxed=True)["P"]
    nodal_force_scale = np.abs(P0).max() * model.w.sum() / model.n_nodes ** (2 / 3)
    assert R_nodes[interior[free_nodes]].max() < 1e-9 * nodal_force_scale
    assert R_nodes[~interior[free_nodes]].max() > 1e-3 * nodal_force_scale  # boundary tractions exist


@pytest.mark.parametrize("scene_name, relaxed, h", [("circle-passive", True, 0.0), ("circle-fiber12", False, 0.0),
                                                     ("circle-fiber12", False, 0.3), ("circle-matrix10-voltage", True, 0.0)])
def test_tangent_is_the_exact_derivative_of_the_residual(scene_name, relaxed, h):
    scene = load_scene(scene_name)
    model = SolidSheet(scene, sheet_mesh(scene, "coarse"), relaxed=relaxed)
    rng = np.random.default_rng(0)
    r = np.hypot(model.X[:, 0], model.X[:, 1]) / scene.geometry.radius_m
    u = np.zeros_like(model.X)
    u[:, 2] = 2e-3 * (1 - r**2)
    u[:, 0] = 1e-4 * model.X[:, 0] / scene.geometry.radius_m
    uf = u.ravel()[model.free]
    q_n = 0.01 * rng.standard_normal((model.n_el, model.n_qp))
    _, K, _ = model.evaluate(uf, q_n, h, 100.0, 1.0)
    v = rng.standard_normal(model.n_free)
    eps = 1e-9
    fd = (model.evaluate(uf + eps * v, q_n, h, 100.0, 1.0, False)[0] - model.evaluate(uf - eps * v, q_n, h, 100.0, 1.0, False)[0]) / (2 * eps)
    assert np.abs(K @ v - fd).max() < 1e-6 * np.abs(fd).max()


@pytest.mark.consistency
def test_the_residual_alone_is_the_residual_of_the_evaluation_with_its_tangent():
    """need_tangent=False (the residual-only point kernel, fullfield/element.py) gives the residual and
    the viscous update of the full evaluation, on a viscous stage (h > 0) away from equilibrium."""
    scene = load_scene("circle-fiber12")
    model = SolidSheet(scene, sheet_mesh(scene, "coarse"), relaxed=False)
    rng = np.random.default_rng(3)
    u = 1e-4 * rng.standard_normal(model.n_free)
    q_n = 0.01 * rng.standard_normal((model.n_el, model.n_qp))
    R, K, q = model.evaluate(u, q_n, 0.3, 100.0, 1.0)
    R_alone, none, q_alone = model.evaluate(u, q_n, 0.3, 100.0, 1.0, need_tangent=False)
    assert none is None and K is not None
    assert np.abs(R_alone - R).max() <= 1e-14 * np.abs(R).max() and np.array_equal(q_alone, q)


@pytest.mark.parametrize("corrected", [False, True], ids=["plain", "second-order-correction"])
def test_newton_converges_quadratically(passive, corrected):
    """From a nearby state (the converged 90 Pa state) the residual at 100 Pa falls quadratically,
    with and without the volume constraint's second-order correction (fullfield/isochoric.py)."""
    scene, _, model = passive
    q0 = np.zeros((model.n_el, model.n_qp))
    scale = model.pressure_load_norm(100.0)
    cap = 0.05 * scene.geometry.radius_m
    correct = MeanDilatation(model).second_order_correction if corrected else None
    u = np.zeros(model.n_free)
    for p in (10.0, 20.0, 35.0, 50.0, 70.0, 90.0):
        u, _, _ = newton(lambda x, nt: model.evaluate(x, q0, 0.0, p, 0.0, nt), u, scale, cap, correct=correct)
    u, _, history = newton(lambda x, nt: model.evaluate(x, q0, 0.0, 100.0, 0.0, nt), u, scale, cap, correct=correct)
    r = np.array(history) / scale
    assert len(history) <= 6
    tail = r[r > 1e-10]  # above the round-off floor
    rates = np.log(tail[2:] / tail[1:-1]) / np.log(tail[1:-1] / tail[:-2])  # observed order
    assert rates.size and rates.max() > 1.8, r


def test_the_compiled_element_stiffness_sum_matches_numpys(passive):
    """fullfield/native/element_stiffness.c against the batched numpy products, on random point data."""
    _, _, model = passive
    rng = np.random.default_rng(1)
    A, d2J = rng.standard_normal((2, model.n_el, model.n_qp, 81))
    s_over_V = rng.standard_normal(model.n_el)
    compiled = point_stiffness_sum(model.G, model.w, A, d2J, s_over_V, backend="c")
    reference = point_stiffness_sum(model.G, model.w, A, d2J, s_over_V, backend="numpy")
    assert np.abs(compiled - reference).max() < 1e-13 * np.abs(reference).max()


def test_the_compiled_whole_element_matches_numpys(passive):
    """fullfield/native/element_stiffness.c's one pass (residual, point sum and the F-bar coupling)
    against element.py's numpy formulas, on random point data, with and without the stiffness."""
    _, _, model = passive
    rng = np.random.default_rng(2)
    sizes = {"P": 9, "pJ": 1, "A": 81, "mJ": 9, "mF": 9, "c": 1, "dJ": 9, "d2J": 81, "psi": 1}
    out = {name: rng.standard_normal((model.n_el, model.n_qp, sizes[name])) for name in POINT_OUTPUTS}
    R, K = element_residual_and_stiffness(model.G, model.w, out)
    R_np, K_np = element_residual_and_stiffness(model.G, model.w, out, backend="numpy")
    assert np.abs(R - R_np).max() < 1e-13 * np.abs(R_np).max()
    assert np.abs(K - K_np).max() < 1e-13 * np.abs(K_np).max()
    R_only, none = element_residual_and_stiffness(model.G, model.w, out, need_stiffness=False)
    assert none is None and np.array_equal(R_only, R)
