"""The time protocol of docs/theory.md §6 on the sheet rung: relaxed passive start, step, backward Euler.

1. The passive state under the bias pressure, relaxed (μ_fneq passed as 0), and each
   layer's viscous state there, q = ½ ln I4 (λv = λf: the branch carries nothing).
2. The instant response: the fields stepped on with q held (the full law), by
   continuation in the field from the passive state.
3. Backward Euler of the joint system (reduced/sheet.py's step_function, condensed per
   element) on a schedule growing by GROWTH from η̄/100 to at most η̄/10, to the end.
4. The relaxed steady state under the loads (the t63/t90 reference, w_final).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse.linalg import splu

from contractile import quantities
from contractile.reduced.sheet import LAYERS, SheetProblem, SheetRung
from contractile.reduced.sheet_steady import NoConvergence, follow

FIRST, LARGEST, GROWTH = 0.01, 0.1, 1.05  # the step schedule in units of η̄


def schedule(span_s: float, eta_bar_s: float) -> np.ndarray:
    """Times after the step: FIRST η̄ growing by GROWTH a step up to LARGEST η̄, ending at span_s."""
    times, t, h = [0.0], 0.0, FIRST * eta_bar_s
    while t < span_s * (1 - 1e-12):
        t = min(span_s, t + h)
        times.append(t)
        h = min(h * GROWTH, LARGEST * eta_bar_s)
    return np.array(times)


def step(rung: SheetRung, x, q_n, h, max_iter: int = 30):
    """One backward-Euler step of length h = Δt/η̄ from (x, q_n): Newton on the condensed system."""
    P = rung.problem
    tol = 1e-10 * max(abs(P.pressure), 1e-3) * P.mesh.half_length * P.thickness
    for _ in range(max_iter):
        r, K, q = rung.step_residual_and_jacobian(x, q_n, h)
        if np.abs(r).max() <= tol:
            return x, q
        dx = splu(K).solve(-r)
        x = x + dx
        if np.abs(dx).max() <= 1e-12 * P.mesh.half_length:
            return x, rung.step_residual_and_jacobian(x, q_n, h)[2]
    raise NoConvergence(f"a backward-Euler step did not converge in {max_iter} Newton iterations")


def peak(rung: SheetRung, x) -> float:
    return quantities.peak_deflection(rung.full(x)[:, 2])


def step_response(scene, resolution: int) -> dict:
    """The protocol's peak against time and t63, t90, instant_fraction (contractile.quantities.step_response)."""
    relaxed = SheetProblem.from_scene(scene, resolution, relaxed=True)
    passive_rung = SheetRung(dataclasses.replace(relaxed, matrix_field=0 * relaxed.matrix_field,
                                                 fiber_field=0 * relaxed.fiber_field))
    x_passive, _ = follow(passive_rung, None, "pressure")
    I4 = passive_rung.outputs(x_passive)["I4"]
    q_passive = 0.5 * np.log(np.where(I4 > 0, I4, 1.0))  # no fibers (a0 = 0, I4 = 0): q stays 0
    final_rung = SheetRung(relaxed)
    x_final, _ = follow(final_rung, x_passive, "field")
    full = SheetRung(dataclasses.replace(relaxed, params=scene.material.law_vector(scene.load.field_mode, relaxed=False)))
    x, _ = follow(full, x_passive, "field", q=q_passive)
    eta = scene.material.eta_bar_s
    on, end = scene.protocol.activation_on_s, scene.protocol.end_s
    times = schedule(end - on, eta)
    q = q_passive
    w = [peak(full, x)]
    for dt in np.diff(times):
        x, q = step(full, x, q, dt / eta)
        w.append(peak(full, x))
    w_before, w_final = peak(passive_rung, x_passive), peak(final_rung, x_final)
    metrics = quantities.step_response(on + times, w, on, w_before, w_final)
    return {"t_s": np.concatenate([[0.0, on], on + times]), "peak_m": np.concatenate([[w_before, w_before], w]),
            "w_before_m": w_before, "w_final_m": w_final, "rung": full, "x": x, "q": np.asarray(q).reshape(-1, LAYERS),
            "steps": len(times) - 1, **metrics}
