"""The reduced DAE objects: only what the scene needs, and time integration checked
two ways (IDAS against the FMU's fixed-step backward Euler)."""

import numpy as np
import pytest

from contractile.scene import load_scene
from contractile.reduced.dae import build, step_response
from contractile.reduced.transient import solve_transient


def test_builder_includes_only_what_the_scene_needs():
    spiral = build(load_scene("circle-spiral45-fiber12", ["protocol.steady=false"]), nodes=20, rung="membrane")
    assert spiral.layout.twist and spiral.n_x == 20 and spiral.input_names == ("pressure", "matrix_field", "fiber_field")
    radial = build(load_scene("circle-radial-fiber12", ["protocol.steady=false"]), nodes=20, rung="membrane")
    assert not radial.layout.twist and radial.n_z == 2 * 20 - 1
    passive = build(load_scene("circle-isotropic-passive"), nodes=20, rung="membrane")
    assert passive.n_x == 0 and passive.input_names == ("pressure",)
    steady = build(load_scene("circle-spiral45-fiber12"), nodes=20, rung="membrane")
    assert steady.n_x == 0  # steady: the viscous branch is relaxed, no differential states
    with pytest.raises(ValueError, match="no differential states"):
        steady.integrator([0.0, 1.0])


def test_outputs_at_the_initial_state_match_the_steady_solve():
    model = build(load_scene("circle-spiral30-passive"), nodes=20, rung="membrane")
    y = np.array(model.outputs(model.x0, model.z0, model.u0)).ravel()
    assert y[0] == pytest.approx(model.z0[0])  # peak = apex height
    assert 0.5 < y[3] < 1.0  # the inflated sheet thins
    assert y[4] > 0  # tension everywhere in a passive inflated membrane


@pytest.fixture(scope="module")
def idas():
    return step_response(load_scene("circle-spiral45-fiber12", ["protocol.steady=false"]), nodes=20, rung="membrane")


@pytest.mark.consistency
def test_backward_euler_converges_to_idas_at_first_order(idas):
    """Backward Euler on the reduced DAE converges to IDAS's solution of the same DAE at first order.
    """
    scene = load_scene("circle-spiral45-fiber12", ["protocol.steady=false"])
    coarse = solve_transient(scene, 20)["metrics"]["t90_s"]
    fine = solve_transient(scene, 20, first_step=0.005, largest_step=0.05, growth=1.05**0.5)["metrics"]["t90_s"]
    exact = idas["metrics"]["t90_s"]
    assert abs(fine - exact) < 0.65 * abs(coarse - exact)  # the error falls with the step (first order: ~1/2)
    assert abs(coarse - exact) < 0.015 * exact
    assert abs((2 * fine - coarse) - exact) < 0.003 * exact  # Richardson in time recovers IDAS


def test_idas_response_relaxes_to_the_steady_state(idas):
    final, before = idas["metrics"]["final_relaxed_peak_deflection_m"], idas["peak_m"][0]
    assert abs(idas["peak_m"][-1] - final) < 1e-3 * abs(final - before)  # 12 η̄ after the step
    assert 0.5 < idas["metrics"]["instant_fraction"] < 1.0


@pytest.mark.validation
@pytest.mark.parametrize("rung", ["membrane", "shell"])
@pytest.mark.slow
def test_the_response_scales_with_eta_bar_whatever_its_size(rung):
    """Quasi-static, η̄ is the protocol's only time scale: t90/η̄ is the same at 1e-4 s as at the
    default 0.25 s, to the sampling's resolution (quantities.response_times refines it near the step;
    on the default grid alone t90 came out 10x too long at 1e-4 s).

    Source: dimensional analysis: quasi-static, η̄ is the protocol's only time scale, so t90/η̄ does not depend on η̄
    """
    def t90_over_eta(eta):
        scene = load_scene("circle-spiral45-fiber12", ["protocol.steady=false", f"material.eta_bar_s={eta}"])
        return step_response(scene, 12, rung=rung)["metrics"]["t90_s"] / eta

    assert t90_over_eta(1e-4) == pytest.approx(t90_over_eta(0.25), rel=2e-4)  # measured 3.3e-5 / 3.6e-5
