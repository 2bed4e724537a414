"""Mesh sequencing of the 3D steady state: the transfer, the volume projection,
and the same answer as the load path at a fraction of its Newton iterations."""

import numpy as np
import pytest

from contractile.scene import load_scene
from contractile.fullfield.build import make_model
from contractile.fullfield.isochoric import MeanDilatation
from contractile.fullfield.post import negative_eigenvalue_count
from contractile.fullfield.sequence import plane_interpolation, transfer
from contractile.fullfield.steady import LoadNotReached, solve_steady


def _trilinear(X):
    """A field that is trilinear in every hexahedron of an extruded quad mesh (bilinear terms only in (x, z), (y, z))."""
    return np.stack([2 * X[:, 0] + 3 * X[:, 2], X[:, 1] - 40 * X[:, 0] * X[:, 2], X[:, 2] + 7 * X[:, 1] * X[:, 2]], axis=1)


@pytest.mark.parametrize("scene_name", ["circle-passive", "rect-a"])
def test_the_transfer_reproduces_a_trilinear_field_exactly(scene_name):
    scene = load_scene(scene_name)
    coarse, medium = make_model(scene, "coarse", True), make_model(scene, "medium", True)  # 2 and 3 layers
    moved = transfer(coarse, _trilinear(coarse.X), medium)
    assert np.abs(moved - _trilinear(medium.X).reshape(-1)[medium.free]).max() < 1e-15


def test_a_point_outside_the_coarser_mesh_is_refused_by_its_coordinates():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"\(1\.5, 0\.5\) m lies outside"):
        plane_interpolation(points, np.array([[0, 1, 2, 3]]), np.array([[0.5, 0.5], [1.5, 0.5]]))


@pytest.fixture(scope="module")
def moved_state():
    scene = load_scene("circle-passive")
    coarse = solve_steady(scene, "coarse")
    medium = make_model(scene, "medium", True)
    return scene, medium, transfer(coarse.model, coarse.u, medium)


def _negative_pivots(model, u, scene):
    q = np.zeros((model.n_el, model.n_qp))
    _, K, _ = model.evaluate(u, q, 0.0, scene.load.pressure_Pa, 0.0)
    return negative_eigenvalue_count(0.5 * (K + K.T))


def test_the_projection_onto_unit_dilatation_makes_the_interpolated_tangent_positive_definite(moved_state):
    """Interpolated, the rim's bending layer has J̄ = 1 ± 3 %: a hydrostatic stress of ±30 μ and
    an indefinite tangent. Three Gauss–Newton moves put J̄ at 1 to round-off and the tangent is
    positive definite again."""
    scene, medium, u = moved_state
    volume = MeanDilatation(medium)
    assert np.abs(volume.jacobian(u)[0] - 1).max() > 0.01
    assert _negative_pivots(medium, u, scene) > 100
    projected = volume.project(u, 1.0, iterations=3)
    assert np.abs(volume.jacobian(projected)[0] - 1).max() < 1e-12
    assert _negative_pivots(medium, projected, scene) == 0
    assert np.abs(projected - u).max() < 0.02 * np.abs(u).max()  # a small move


def test_the_second_order_correction_keeps_the_linearised_dilatation(moved_state):
    """J̄(correct(u, du)) = J̄(u) + B du to second order in du, where J̄(u + du) is off by O(du²)."""
    _, medium, u = moved_state
    volume = MeanDilatation(medium)
    Jbar, B = volume.jacobian(u)
    du = 1e-2 * np.abs(u).max() * np.sin(np.arange(u.size))
    linearised = Jbar + B @ du
    plain = np.abs(volume.jacobian(u + du)[0] - linearised).max()
    corrected = np.abs(volume.jacobian(volume.second_order_correction(u, du))[0] - linearised).max()
    assert corrected < 1e-3 * plain


@pytest.mark.slow
def test_the_sequenced_steady_state_is_the_load_path_state_in_one_newton_solve():
    scene = load_scene("circle-zones-a")  # zones: pressure and field stages, no symmetry
    walked = solve_steady(scene, "medium", sequence=False)
    sequenced = solve_steady(scene, "medium")
    assert [(r.level, r.start) for r in sequenced.levels] == [("coarse", "load path"), ("medium", "from coarse")]
    assert sequenced.levels[-1].load_steps == 1 and sequenced.levels[-1].newton_iterations <= 6
    assert walked.levels[-1].newton_iterations > 4 * sequenced.levels[-1].newton_iterations
    assert np.abs(sequenced.u - walked.u).max() < 1e-8 * np.abs(walked.u).max()


@pytest.mark.slow
def test_a_limit_point_on_the_coarser_mesh_leaves_the_target_to_find_its_own():
    """At 1200 Pa the coarse sheet snaps through; the medium level then walks its own load path
    and stops at its own maximum (fullfield/limit.py reports it)."""
    scene = load_scene("circle-isotropic-passive", ["load.pressure_Pa=1200"])
    with pytest.raises(LoadNotReached) as stop:
        solve_steady(scene, "medium")
    assert stop.value.stage == "pressure" and stop.value.state.model.sheet.level == "medium"
    assert 0.7 < stop.value.tau < 0.85  # the maximum is near 960 Pa


@pytest.mark.slow
def test_pseudo_transient_continuation_takes_over_where_newton_from_the_coarser_state_diverges():
    """rect-a, medium → fine: the interpolated tangent is indefinite (free edges, a thin sheet),
    Newton diverges, and pseudo-transient continuation converges to a stable state (the load
    path's to 4e-13, measured; docs/fullfield.md)."""
    from contractile.fullfield.post import stability

    state = solve_steady(load_scene("rect-a"), "fine")
    assert "by pseudo-transient (Newton from medium failed" in state.levels[-1].start
    assert state.levels[-1].load_steps == 1 and state.levels[-1].newton_iterations <= 20
    q = np.zeros((state.model.n_el, state.model.n_qp))
    assert stability(state.model, state.u, q)["negative_pivots"] == 0
