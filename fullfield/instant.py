"""The time protocol's instantaneous response (docs/theory.md §6, its second step), mesh-sequenced.

When the fields step on, the viscous variables hold their relaxed values (h = 0): the solid is
hyperelastic for that instant, and its equilibrium under the full fields does not depend on the
path to it. A field continuation from the passive state reaches it in many Newton solves at the
target level, several of them cut and retried, each far dearer than at a coarser level. As the
steady state is (fullfield/sequence.py), each level of the passive state's sequence instead starts
from the next coarser level's instant, interpolated onto its nodes and moved onto J̄ = 1, and
solves the full fields at once; the coarsest walks the continuation. A level whose Newton solve
from the coarser instant fails, or whose coarser level meets a limit point, walks its own
continuation (docs/fullfield.md measures both).
"""

from __future__ import annotations

import numpy as np

from contractile.fullfield.sequence import transfer
from contractile.fullfield.solver import NewtonFailure, newton
from contractile.fullfield.steady import PROJECTIONS, SEQUENCED_NEWTON, LoadNotReached, SteadyState, follow, newton_options


def instantaneous(start: SteadyState, stall: int | None = None, sequenced: bool = True) -> np.ndarray:
    """The free dofs of the instant on start's level: the equilibrium under the full fields with
    q = ln λv held at the relaxed values of the passive state `start` (steady.solve_steady with
    include_fields=False). sequenced: from the coarser levels' instants where start was sequenced
    (start.coarser); otherwise, and where that Newton solve fails, the field continuation from
    start (steady.follow, stall its cut). Raises steady.LoadNotReached at a limit point."""
    model = start.model
    u_passive = start.u.reshape(-1)[model.free]
    q = model.relaxed_log_stretch(start.u.reshape(-1))
    if sequenced and start.coarser is not None:
        try:
            coarser = start.coarser.model
            u_coarser = coarser.full(instantaneous(start.coarser, stall)).reshape(-1, 3)
            guess = model.dilatation.project(transfer(coarser, u_coarser, model), 1.0, PROJECTIONS)
            pressure = model.scene.load.pressure_Pa
            u, _, _ = newton(lambda x, need_tangent: model.evaluate(x, q, 0.0, pressure, 1.0, need_tangent, relaxed=False),
                             guess, **newton_options(model), **SEQUENCED_NEWTON)
            return u
        except (NewtonFailure, FloatingPointError, LoadNotReached):  # a coarser level's limit point need not be this one's
            pass
    u, _ = follow(model, u_passive, q, 0.0, "field", False, stall=stall)
    return u
