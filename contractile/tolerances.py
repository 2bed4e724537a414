"""The documented tolerances: how far each cheap model may be from the full-field reference.

Relative errors on the steady peak, on t90 and on the viscous remainder's time constant
(viscous_tau_s); absolute ones on the twist at R/10 [degrees], on the instantaneous fraction
and on the normalized response's largest distance from the reference's (response_distance,
fractions of the step's change: docs/theory.md §7). t90 is judged only where the reference's
is well conditioned (quantities.poorly_conditioned: an instantaneous fraction above 0.765
makes it time a sliver of the viscous change), and reported otherwise. The validation tests
hold the models to these, and `contractile report` judges its lines by them
(docs/validation.md). A quantity a model has no tolerance for is reported, not judged: the
membrane's peak, which it overestimates by design (no bending stiffness). The sheet rung's
(reduced/sheet.py, at its default resolution) are the goals of issue 31 that its measured data
(docs/data/sheet.json, docs/validation.md) meets on the ten scenes it was built for: the peak, the
centerline's largest deviation over |peak| (centerline_deviation) and the centerline peak's position
over the radius or half-width (peak_position_x), each a fraction taken by the caller; the time
response on the two 3D time protocols. Its FMU at the FMU's default resolution (fmu-sheet), coarser so
that a step runs in real time, has a peak tolerance of its own, and holds the pull-in field
(critical_load, relative) to issue 31's goal, since its margin and its Discard depend on it (docs/fmu.md).
"""

from __future__ import annotations

TIME = {"viscous_tau_s": 0.03, "instant_fraction": 0.01, "response_distance": 0.01}
TOLERANCES = {
    "shell": {"peak_deflection_m": 0.01, "t90_s": 0.03, "twist_center_deg": 1.0, **TIME},
    "membrane": {"t90_s": 0.03, "twist_center_deg": 1.0, **TIME},
    "sheet": {"peak_deflection_m": 0.01, "centerline_deviation": 0.02, "peak_position_x": 0.02,
              "instant_fraction": 0.005, "response_distance": 0.02},
    # the sheet rung's FMU at its default resolution (coarser than the rung's: a step in real time)
    "fmu-sheet": {"peak_deflection_m": 0.02, "critical_load": 0.01, "instant_fraction": 0.005, "response_distance": 0.02},
    # the default build on the default scene
    "fmu-default": {"peak_deflection_m": 0.01, "t90_s": 0.02, "viscous_tau_s": 0.02, "instant_fraction": 0.005,
                    "response_distance": 0.005},
}
ABSOLUTE = {"twist_center_deg", "instant_fraction", "response_distance", "centerline_deviation",
            "peak_position_x"}  # the others are relative


def tolerance(model: str, quantity: str) -> float | None:
    """The documented tolerance of `model` on `quantity`, or None where none is documented."""
    return TOLERANCES.get(model, {}).get(quantity)


def meets(model: str, quantity: str, value: float, truth: float) -> bool | None:
    """Whether value is within the tolerance of truth (response_distance: the distance itself, truth 0);
    None where there is no tolerance to meet."""
    limit = tolerance(model, quantity)
    if limit is None:
        return None
    error = value - truth if quantity in ABSOLUTE else value / truth - 1
    return abs(error) <= limit


def within(model: str, quantity: str, error: float | None) -> bool | None:
    """Whether an error already taken (relative, or a difference for ABSOLUTE quantities) is within
    the tolerance; None where there is none; False where the model gave no value to judge."""
    limit = tolerance(model, quantity)
    if limit is None:
        return None
    return error is not None and abs(error) <= limit
