"""The time protocol of docs/theory.md §6 on the membrane rung with fixed-schedule
backward Euler: the implicit step the FMU carries (one Newton solve of the
joint system per step), checked against IDAS (reduced/dae.py) in the tests.

1. The relaxed passive state under the bias pressure; λv² = I4 per element.
2. The instantaneous response to the field step: equilibrium with q held.
3. Backward-Euler steps to end_s, each one Newton solve of the joint system
   (∇Π(x, q) = 0, q − q_n − (h/2)(x_e − 1)x_e = 0), Jacobian by AD; steps
   start at η̄/100 and grow 5 % per step up to η̄/10 (the full field's schedule).
4. The fully relaxed state under the new loads as the t63/t90 reference.
"""

from __future__ import annotations

import numpy as np

from contractile import quantities
from contractile.reduced.membrane import MembraneLayout, MembraneRung, MembraneScene
from contractile.reduced.steady import MembraneState, follow, newton, newton_loop
from contractile.viscous import relaxed_log_viscous_stretch

FIRST_STEP, GROWTH, LARGEST_STEP = 1e-2, 1.05, 0.1  # in units of η̄


def _step(rung, data, w, q_n, h, tol=1e-10, xtol=1e-12):
    """One backward-Euler step of the joint system (x, q)."""
    f = rung.functions

    def args(w):
        return (w, q_n, h, data.radius, data.thickness, data.pressure, data.a0, data.matrix_field, data.fiber_field,
                data.params)

    w_new, _ = newton_loop(lambda w: np.array(f["step_residual"](*args(w))).ravel(), lambda w: f["step_jacobian"](*args(w)).sparse(),
                           w, tol * data.pressure * data.radius * data.thickness, xtol * data.radius)
    return w_new


def solve_transient(scene, nodes: int = 80, first_step: float = FIRST_STEP, largest_step: float = LARGEST_STEP,
                    growth: float = GROWTH) -> dict:
    """Time series of the peak deflection and the step-response metrics."""
    relaxed = MembraneScene.from_scene(scene, relaxed=True)
    viscous = MembraneScene.from_scene(scene, relaxed=False)
    layout = MembraneLayout(nodes, relaxed.twist)
    rung = MembraneRung.of(layout)
    protocol, eta = scene.protocol, scene.material.eta_bar_s
    x, _ = follow(rung, relaxed, None, "pressure", np.zeros(nodes))
    I4 = np.array(rung.functions["fiber_invariant"](x, relaxed.radius, relaxed.thickness, relaxed.a0)).ravel()
    q = relaxed_log_viscous_stretch(I4)
    w_before = x[0]
    t_s, peak = [0.0, protocol.activation_on_s], [w_before, w_before]
    if scene.is_active:
        x, _ = follow(rung, viscous, x, "field", q)
    t, dt_eta = protocol.activation_on_s, first_step
    t_s.append(t)
    peak.append(x[0])
    w = np.concatenate([x, q])
    while t < protocol.end_s - 1e-12 * protocol.end_s:
        dt = min(dt_eta * eta, protocol.end_s - t)
        w = _step(rung, viscous, w, w[-nodes:].copy(), dt / eta)
        t += dt
        t_s.append(t)
        peak.append(w[0])
        dt_eta = min(dt_eta * growth, largest_step)
    x_final = w[:-nodes]
    x_relaxed, _ = newton(rung, relaxed, x_final, relaxed.pressure, 1.0, np.zeros(nodes))
    w_final = x_relaxed[0]
    metrics = {"t63_s": None, "t90_s": None, "instant_fraction": None, "viscous_tau_s": None}
    if scene.is_active and w_final != w_before:
        metrics = quantities.step_response(t_s[2:], peak[2:], protocol.activation_on_s, w_before, w_final)
    return {"t_s": t_s, "peak_m": peak, "metrics": {**metrics, "final_relaxed_peak_deflection_m": w_final},
            "state": MembraneState(layout, viscous, x_final, 0), "q": w[-nodes:]}
