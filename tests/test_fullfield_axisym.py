"""Axisymmetric solid mode: exact tangent, its own convergence, agreement with the 3D solver."""

import numpy as np
import pytest

from contractile.scene import load_scene
from contractile.fullfield.axisym import AxisymmetricSheet, axisymmetric_mesh
from contractile.fullfield.build import make_model
from contractile.fullfield.steady import solve_steady


@pytest.mark.parametrize("scene_name, mode_override", [("circle-spiral30-fiber12", []),
                                                       ("circle-isotropic-matrix10-voltage", [])])
def test_axisymmetric_tangent_is_exact(scene_name, mode_override):
    scene = load_scene(scene_name, mode_override)
    model = AxisymmetricSheet(scene, axisymmetric_mesh(scene, "axi-coarse"), relaxed=False)
    R = model.X[:, 0] / scene.geometry.radius_m
    u = np.zeros((model.n_nodes, 3))
    u[:, 0], u[:, 1], u[:, 2] = 1e-4 * R * (1 - R), 2e-3 * (1 - R**2), 0.05 * (1 - R)
    uf = u.ravel()[model.free]
    rng = np.random.default_rng(1)
    q = 0.01 * rng.standard_normal((model.n_el, model.n_qp))
    _, K, _ = model.evaluate(uf, q, 0.3, 100.0, 1.0)
    v = rng.standard_normal(model.n_free)
    eps = 1e-9
    fd = (model.evaluate(uf + eps * v, q, 0.3, 100.0, 1.0, False)[0] - model.evaluate(uf - eps * v, q, 0.3, 100.0, 1.0, False)[0]) / (2 * eps)
    assert np.abs(K @ v - fd).max() < 1e-6 * np.abs(fd).max()


@pytest.mark.slow
def test_axisymmetric_mode_converges_in_the_mesh():
    scene = load_scene("circle-isotropic-passive")
    peaks = [solve_steady(scene, level).peak_deflection_m for level in ("axi-coarse", "axi-medium", "axi-fine")]
    assert abs(peaks[2] - peaks[1]) < 0.5 * abs(peaks[1] - peaks[0])
    assert abs(peaks[2] - peaks[1]) < 1e-3 * peaks[2]


@pytest.mark.consistency
@pytest.mark.slow
def test_3d_solver_converges_toward_the_axisymmetric_solution():
    """The 3D solid converges toward the axisymmetric solid of the same equations as its mesh is refined.
    """
    scene = load_scene("circle-isotropic-passive")
    axi = solve_steady(scene, "axi-fine").peak_deflection_m
    coarse, medium = (solve_steady(scene, level).peak_deflection_m for level in ("coarse", "medium"))
    assert abs(medium - axi) < 0.5 * abs(coarse - axi)
    assert abs(medium - axi) < 0.02 * axi


def test_spiral_sheet_twists_more_when_activated_axisymmetric():
    from contractile.fullfield.post import state_quantities

    twist = {}
    for kind in ("passive", "fiber12"):
        state = solve_steady(load_scene(f"circle-spiral60-{kind}"), "axi-coarse")
        q = np.zeros((state.model.n_el, state.model.n_qp))
        twist[kind] = state_quantities(state.model, state.u, q)["twist_center_deg"]
    assert twist["passive"] > 1.0 and twist["fiber12"] > 1.5 * twist["passive"]


def test_non_axisymmetric_scene_is_refused():
    with pytest.raises(ValueError, match="does not serve scene 'circle-zones-a'"):
        make_model(load_scene("circle-zones-a"), "axi-fine", relaxed=True)


def test_a_negative_pressure_bulges_the_sheet_down_about_as_far():
    """Suction from below: the sheet bulges down. A uniform follower pressure's resultant is p times
    the area its face's rim encloses, the same up or down; only its distribution changes, by the
    faces' curvature difference Hκ ≈ 1 % here, which bounds the asymmetry (measured 1.9e-5)."""
    up, down = (solve_steady(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={p}"]), "axi-coarse")
                .peak_deflection_m for p in (10.0, -10.0))
    assert up > 0 > down
    assert -down == pytest.approx(up, rel=1e-2)
