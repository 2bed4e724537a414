"""The rules on the loads, one per input, the same in every model (docs/theory.md §8.1).

A scene's `load.pressure_Pa` and zone fields, the reduced model's Python API and
the FMU's inputs all take their rule and their message from here: the same bad
value is refused everywhere with the same reason, worded with the input's name
where it is given (a scene key, an FMU variable). Where the physics differs
between models the rule says so by model: a sheet without bending stiffness
(the cap and membrane rungs) has no stiffness when flat, so it carries a pressure
only bulged, and cannot pass through the flat state to a suction; the shell rung
and the full field have bending stiffness and take any pressure.
"""

from __future__ import annotations

import math

PRESSURE_MIN_PA = 1e-6  # below it a sheet without bending stiffness is flat to round-off
FIELD_MAX_V_PER_M = 1e10  # 10,000 MV/m: far beyond any dielectric breakdown
RUNGS_WITHOUT_BENDING = ("cap", "membrane")


def pressure_rule(model: str) -> str | None:
    """The reason a model refuses a pressure below PRESSURE_MIN_PA, or None where it takes any
    finite pressure. model: a rung name, or "fullfield"."""
    if model not in RUNGS_WITHOUT_BENDING:
        return None
    return (f"must be >= {PRESSURE_MIN_PA:g} Pa for the {model} rung: without bending stiffness a flat sheet has no "
            "stiffness, so it carries a pressure only bulged and cannot pass through the flat state (a suction -p "
            "is the mirror image of +p: deflection negated, stresses the same; the shell rung and the full field "
            "take any pressure)")


def pressure_problem(pressure_Pa: float, model: str) -> str | None:
    """The rule this pressure breaks for this model, or None; callers say `{name} = {value} {rule}`."""
    if not math.isfinite(pressure_Pa):
        return "must be finite"
    rule = pressure_rule(model)
    return rule if rule is not None and not pressure_Pa >= PRESSURE_MIN_PA else None


FIELD_RULE = (f"must lie in [0, {FIELD_MAX_V_PER_M:g}] V/m (0 to 10,000 MV/m): a magnitude, as the law depends on "
              "the field squared, bounded far beyond any dielectric breakdown")


def field_problem(field_V_per_m: float) -> str | None:
    """The rule a matrix or fiber field breaks, or None; callers say `{name} = {value} {rule}`."""
    if not math.isfinite(field_V_per_m):
        return "must be finite"
    return None if 0.0 <= field_V_per_m <= FIELD_MAX_V_PER_M else FIELD_RULE
