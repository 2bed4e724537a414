"""The full field's SDIRK2 viscous integration against the exact relaxation at fixed stretch."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from contractile.scene import load_scene
from contractile.fullfield import sdirk2
from contractile.fullfield.build import make_model

STRETCH = 1.2  # along the y-fibers, held: x = I4 e^(−2q) starts at 1.44 and relaxes to 1
END = 2.0  # in units of η̄


def relaxed_x(t_over_eta: float, x0: float) -> float:
    """The exact x(t) at fixed I4: dx/dt = −x² (x − 1)/η̄ separates into G(x) = G(x0) − t/η̄,
    G(x) = ln((x − 1)/x) + 1/x (for x > 1; at small strain x − 1 ∝ e^(−t/η̄))."""
    G = lambda x: math.log((x - 1) / x) + 1 / x  # noqa: E731
    target = G(x0) - t_over_eta
    return brentq(lambda x: G(x) - target, 1 + 1e-15, x0, xtol=1e-16, rtol=1e-15)


@pytest.fixture(scope="module")
def stretched_sheet():
    """The coarse 3D sheet of circle-fiber12 (a0 = e_y) held at F = diag(1/λ, λ, 1), every node
    moved by (F − I) X: I4 = λ² at every point, so each point relaxes by the same scalar ODE."""
    model = make_model(load_scene("circle-fiber12"), "coarse", relaxed=False)
    F = np.diag([1 / STRETCH, STRETCH, 1.0])
    u = ((model.X @ F.T) - model.X).reshape(-1)
    return model, u


def integrate(model, u, h: float, scheme: str) -> np.ndarray:
    """q at END from q = 0 (λv = 1) by steps h, each stage solved by the model's own residual
    evaluation (the update inside it) at the fixed displacement."""
    u_free = u[model.free]
    q = np.zeros((model.n_el, model.n_qp))

    def solve(q_base, h_stage, fraction):
        return None, model.evaluate(u_free, q_base, h_stage, 0.0, 0.0, False, u_pinned=u)[2]

    for _ in range(round(END / h)):
        if scheme == "sdirk2":
            q = sdirk2.step(q, h, solve)[1]
        else:  # backward Euler: one update of h
            q = solve(q, h, 1.0)[1]
    return q


@pytest.mark.validation
def test_sdirk2_relaxation_at_fixed_stretch_converges_at_second_order(stretched_sheet):
    """At fixed stretch the viscous variable of every point follows the exact relaxation; the
    error of SDIRK2 at t = 2 η̄ falls 4x per halving of the step (observed order 2) and is far
    below backward Euler's, whose order is 1.
    Source: the exact solution of the separable flow rule dx/dt = −x²(x − 1)/η̄ at fixed I4, ln((x − 1)/x) + 1/x = const − t/η̄ (at small strain the exponential e^(−t/η̄))."""
    model, u = stretched_sheet
    exact_q = 0.5 * math.log(STRETCH**2 / relaxed_x(END, STRETCH**2))  # x = I4 e^(−2q)
    steps = [0.2, 0.1, 0.05, 0.025]
    errors = {}
    for scheme in ("sdirk2", "backward-euler"):
        q = [integrate(model, u, h, scheme) for h in steps]
        assert all(np.ptp(qi) < 1e-14 for qi in q)  # homogeneous: every point the same
        errors[scheme] = np.array([abs(qi.flat[0] - exact_q) for qi in q])
    order = np.log2(errors["sdirk2"][:-1] / errors["sdirk2"][1:])
    assert np.all((order > 1.9) & (order < 2.1)), order
    order_be = np.log2(errors["backward-euler"][:-1] / errors["backward-euler"][1:])
    assert np.all((order_be > 0.9) & (order_be < 1.1)), order_be
    assert errors["sdirk2"][0] < 0.05 * errors["backward-euler"][0]


@pytest.mark.validation
def test_one_long_step_lands_on_the_relaxed_state(stretched_sheet):
    """L-stability: one step of 10⁴ η̄ damps the transient to the relaxed state, as backward
    Euler does (TR-BDF2 does not: fullfield/sdirk2.py).
    Source: the exact solution's limit at fixed stretch, x → 1 (q → ln λ) as t → ∞."""
    model, u = stretched_sheet
    q0 = np.zeros((model.n_el, model.n_qp))
    q = sdirk2.step(q0, 1e4, lambda q_base, h_stage, fraction: (
        None, model.evaluate(u[model.free], q_base, h_stage, 0.0, 0.0, False, u_pinned=u)[2]))[1]
    assert q.flat[0] == pytest.approx(math.log(STRETCH), rel=1e-3)
