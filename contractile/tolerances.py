"""The documented tolerances: how far each cheap model may be from the full-field reference.

Relative errors on the steady peak and on t90, and an absolute one on the twist at R/10
[degrees]. The validation tests hold the models to these, and `contractile report` judges
its lines by them (docs/validation.md). A quantity a model has no tolerance for is reported,
not judged: the membrane's peak, which it overestimates by design (no bending stiffness).
"""

from __future__ import annotations

TOLERANCES = {
    "shell": {"peak_deflection_m": 0.01, "t90_s": 0.03, "twist_center_deg": 1.0},
    "membrane": {"t90_s": 0.03, "twist_center_deg": 1.0},
    "fmu-default": {"peak_deflection_m": 0.01, "t90_s": 0.02},  # the default build on the default scene
}
ABSOLUTE = {"twist_center_deg"}  # the others are relative


def tolerance(model: str, quantity: str) -> float | None:
    """The documented tolerance of `model` on `quantity`, or None where none is documented."""
    return TOLERANCES.get(model, {}).get(quantity)


def meets(model: str, quantity: str, value: float, truth: float) -> bool | None:
    """Whether value is within the tolerance of truth; None where there is no tolerance to meet."""
    limit = tolerance(model, quantity)
    if limit is None:
        return None
    error = value - truth if quantity in ABSOLUTE else value / truth - 1
    return abs(error) <= limit
