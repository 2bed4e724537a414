"""The closed loop: plant, estimator and NMPC, one sample of h at a time.

The estimate. The plant's viscous states are not measured, only its
outputs. The estimator runs the controller's model on the inputs actually
applied (an open-loop observer: the viscous branch relaxes, so its error
decays with η̄ whatever the start) and corrects it by the measured peak as
an output disturbance, d = y_measured − y_model, held constant over the
horizon. That is offset-free (DMC-style) feedback: a rung's mismatch to the
plant is smooth in the fields (an offset and a gain error), which d takes
up sample by sample as the fields move, while the model supplies the lag
the measurement cannot show. The pull-in margin is corrected the same way from
the FMU's `pullin_margin` output, through a first-order filter
(Tuning.offset_filter): near pull-in the margin falls steeply with the
field, and an offset taken whole each sample feeds the last sample's field
back through the constraint, which then alternates sample by sample. The
smallest principal stress (for Tuning.no_wrinkling) is corrected the same way.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from contractile.control.model import MM, SampledModel
from contractile.control.nmpc import RTIController


class ControlWarning(UserWarning):
    """The loop met something its user should know: saturation, a fallback to the last plan."""


@dataclass
class Estimator:
    sampled: SampledModel
    pressure_Pa: float
    x: np.ndarray = None
    zeta: np.ndarray = None
    disturbance_mm: float = 0.0

    def __post_init__(self):
        self.x, self.zeta = self.sampled.relaxed_passive()

    def model_peak_mm(self, fields_MV) -> float:
        return float(self.sampled.peak_mm(self.x, self.zeta, fields_MV, self.pressure_Pa))

    def model_stress_kPa(self, fields_MV) -> float:
        return float(self.sampled.stress_kPa(self.x, self.zeta, fields_MV, self.pressure_Pa))

    def correct(self, measured_peak_m: float, fields_MV) -> float:
        self.disturbance_mm = MM * measured_peak_m - self.model_peak_mm(fields_MV)
        return self.disturbance_mm

    def predict(self, fields_MV, fields_before_MV):
        self.x, self.zeta = self.sampled.step(self.x, self.zeta, fields_MV, self.pressure_Pa, fields_before_MV)


@dataclass
class LoopResult:
    t_s: np.ndarray  # sample times [s]
    reference_mm: np.ndarray
    peak_mm: np.ndarray  # measured, at t_s
    fields_MV: np.ndarray  # applied over [t_k, t_k+1), columns matrix, fiber [MV/m]
    margin: np.ndarray  # the plant's pull-in margin at t_s
    stress_kPa: np.ndarray  # the plant's smallest principal stress at t_s
    solve_s: np.ndarray  # the real-time iteration per sample [s]: linearise, condense, QP (not the estimator)
    accepted: np.ndarray  # the QP's step taken (False: the shifted last plan)
    messages: list = field(default_factory=list)

    def rms_error_mm(self, after_s: float = 1.0) -> float:
        keep = self.t_s >= after_s
        return float(np.sqrt(np.mean((self.peak_mm[keep] - self.reference_mm[keep]) ** 2)))

    def summary(self, after_s: float = 1.0) -> dict:
        span = float(np.ptp(self.reference_mm))
        return {"rms_error_mm": self.rms_error_mm(after_s), "reference_span_mm": span,
                "rms_error_of_span": self.rms_error_mm(after_s) / span if span > 0 else float("nan"),
                "min_margin": float(self.margin.min()), "min_stress_kPa": float(self.stress_kPa.min()),
                "solve_median_ms": 1e3 * float(np.median(self.solve_s)), "solve_worst_ms": 1e3 * float(self.solve_s.max()),
                "solve_worst_after_first_ms": 1e3 * float(self.solve_s[1:].max()),
                "fallbacks": int((~self.accepted).sum())}


def run_loop(controller: RTIController, plant, reference, duration_s: float, pressure_Pa: float,
             reachable_mm: tuple[float, float] | None = None) -> LoopResult:
    """Track `reference(t) -> peak [mm]` for `duration_s`: at each t_k read the plant, correct the
    estimate, solve, apply the fields over [t_k, t_k + h). `reachable_mm` (static_map.reachable) makes an
    unreachable reference a warning before the run."""
    s, t = controller.sampled, controller.tuning
    h = s.h
    samples = int(round(duration_s / h))
    times = np.arange(samples) * h
    reference_all = np.array([reference(time) for time in np.arange(samples + t.horizon) * h])
    messages = []

    def say(text):
        messages.append(text)
        warnings.warn(text, ControlWarning, stacklevel=3)

    if reachable_mm is not None:
        low, high = reachable_mm
        outside = (reference_all < low) | (reference_all > high)
        if outside.any():
            say(f"the reference leaves the reachable set [{low:.3f}, {high:.3f}] mm at {pressure_Pa:g} Pa "
                f"({int(outside[:samples].sum())} of {samples} samples, {reference_all.min():.3f} to "
                f"{reference_all.max():.3f} mm): the fields will saturate there")
    estimator = Estimator(s, pressure_Pa)
    fields = np.zeros(2)
    controller.start(estimator.x, estimator.zeta, fields)
    measured = plant.read()
    log = {k: [] for k in ("peak", "fields", "margin", "stress", "solve", "accepted")}
    margin_offset = stress_offset = None

    def filtered(old, new):
        return new if old is None else old + t.offset_filter * (new - old)

    for k in range(samples):
        d = estimator.correct(measured.peak_m, fields)
        model_margin, mode = s.margin(estimator.x, estimator.zeta, fields, pressure_Pa)
        margin_offset = filtered(margin_offset, measured.pullin_margin - model_margin)
        stress_offset = filtered(stress_offset, measured.min_principal_stress_Pa / 1e3 - estimator.model_stress_kPa(fields))
        fields, accepted, seconds = controller.solve(estimator.x, reference_all[k + 1:k + 1 + t.horizon], d, fields,
                                                     margin_offset, mode, pressure_Pa, stress_offset)
        if not accepted:
            say(f"t = {times[k]:.3f} s: the QP failed; applying the last feasible plan, shifted by one sample")
        for name, value in (("peak", measured.peak_m), ("fields", fields), ("margin", measured.pullin_margin),
                            ("stress", measured.min_principal_stress_Pa), ("solve", seconds), ("accepted", accepted)):
            log[name].append(value)
        measured = plant.advance(fields)
        estimator.predict(fields, log["fields"][-2] if k else np.zeros(2))
    result = LoopResult(times, reference_all[:samples], MM * np.array(log["peak"]), np.array(log["fields"]),
                        np.array(log["margin"]), np.array(log["stress"]) / 1e3, np.array(log["solve"]),
                        np.array(log["accepted"]), messages)
    _warn_saturation(result, t.field_max, say)
    return result


def _warn_saturation(result: LoopResult, field_max, say, tolerance=0.05):
    """Samples where the peak misses the reference by more than `tolerance` of its span with both
    fields at the limits that would close the gap (below: matrix at its maximum, fiber at zero; above:
    the reverse): the reference asked for more than the fields can give."""
    span = max(np.ptp(result.reference_mm), 1e-9)
    error = result.peak_mm - result.reference_mm
    matrix, fiber = result.fields_MV[:, 0], result.fields_MV[:, 1]
    raise_spent = (matrix >= field_max[0] - 1e-6) & (fiber <= 1e-6)
    lower_spent = (fiber >= field_max[1] - 1e-6) & (matrix <= 1e-6)
    both = (((error < -tolerance * span) & raise_spent) | ((error > tolerance * span) & lower_spent)) & (result.t_s >= 1.0)
    if both.sum() > 5:
        say(f"saturated: on {int(both.sum())} samples the fields sat at their limits while the peak missed the "
            f"reference by more than {tolerance:.0%} of its span (worst {np.abs(error[both]).max():.3f} mm)")
