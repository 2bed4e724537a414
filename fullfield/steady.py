"""The relaxed steady state of a scene: the pressure stage, then the field stage.

As the protocol of MODEL.md §6 does, the sheet is first inflated to the bias
pressure with no field, then the zone fields are switched on at full
pressure. The field stage follows τ with fields √τ·E, so the field stresses
(∝ E²) grow linearly in τ. The viscous branch is fully relaxed (μ_fneq
passed as 0, docs/model.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.mesh import SheetMesh, mid_surface_columns, sheet_mesh
from fullfield.model import SolidSheet
from fullfield.solver import NewtonStats, continuation, newton

MAX_MOVE_FRACTION = 0.05  # Newton step cap, fraction of the half size (fullfield/solver.py)


class LoadNotReached(RuntimeError):
    """The continuation stopped before the full load (a limit point or a failure);
    `state` is the last converged state, `field_scale` its fraction of the fields."""

    def __init__(self, stage: str, tau: float, state: "SteadyState", field_scale: float):
        self.stage, self.tau, self.state, self.field_scale = stage, tau, state, field_scale
        super().__init__(f"the {stage} stage stopped at {tau:.4f} of its load")


@dataclass
class SteadyState:
    model: SolidSheet
    u: np.ndarray  # all nodal displacements (n_nodes, 3) [m]
    stats: list[NewtonStats]

    def mid_surface_displacement(self) -> np.ndarray:
        """Displacement of the mid-surface (z = H/2) above each in-plane node (n, 3) [m]."""
        lo, hi, weight = mid_surface_columns(self.model.sheet)
        return (1 - weight) * self.u[lo] + weight * self.u[hi]


def solve_steady(scene, level: str = "coarse", sheet: SheetMesh | None = None, progress=None) -> SteadyState:
    """progress(stage, tau, residual_history) is called after every converged load step."""
    sheet = sheet or sheet_mesh(scene, level)
    model = SolidSheet(scene, sheet, relaxed=True)
    q = np.zeros((model.n_el, model.n_qp))
    pressure = scene.load.pressure_Pa
    force_scale = model.pressure_load_norm(pressure)
    cap = MAX_MOVE_FRACTION * scene.geometry.half_width_m

    def pressure_stage(tau, guess):
        return newton(lambda u, nt: model.evaluate(u, q, 0.0, tau * pressure, 0.0, nt), guess, force_scale, cap)

    def field_stage(tau, guess):
        return newton(lambda u, nt: model.evaluate(u, q, 0.0, pressure, np.sqrt(tau), nt), guess, force_scale, cap)

    def report(stage):
        return None if progress is None else (lambda tau, history: progress(stage, tau, history))

    u, _, stats_p, tau = continuation(pressure_stage, np.zeros(model.n_free), on_step=report("pressure"))
    if tau < 1.0:
        raise LoadNotReached("pressure", tau, SteadyState(model, model.full(u).reshape(-1, 3), [stats_p]), 0.0)
    stats = [stats_p]
    if scene.is_active:
        u, _, stats_f, tau = continuation(field_stage, u, on_step=report("field"))
        stats.append(stats_f)
        if tau < 1.0:
            raise LoadNotReached("field", tau, SteadyState(model, model.full(u).reshape(-1, 3), stats), np.sqrt(tau))
    return SteadyState(model, model.full(u).reshape(-1, 3), stats)
