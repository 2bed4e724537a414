"""The closed loop: a plant and a Controller, one sample of h at a time, as a user's loop runs it.

Each sample: read the plant's peak (plus noise, if asked; and its volume where the controller's
Tuning says a sensor gives it), step the controller with the
reference ahead, apply its fields (one sample late with a delay), advance the plant, prepare the
controller. The plant's pull-in margin and smallest stress are logged to verify the controller,
never given to it. The plant's pressure may follow its own schedule (an unknown disturbance).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from contractile.control.controller import Controller, ControlWarning
from contractile.control.model import MM, MM3

SCORED_AFTER_S = 1.0  # the second score leaves out the first second


@dataclass
class LoopResult:
    t_s: np.ndarray  # sample times [s]
    reference_mm: np.ndarray
    peak_mm: np.ndarray  # the plant's peak at t_s, without the measurement noise
    fields_MV: np.ndarray  # applied over [t_k, t_k+1), columns matrix, fiber [MV/m]
    margin: np.ndarray  # the plant's pull-in margin at t_s (logged only)
    stress_kPa: np.ndarray  # the plant's smallest principal stress at t_s (logged only)
    model_margin: np.ndarray  # the controller model's margin at its estimate (what the constraint sees)
    pressure_Pa: np.ndarray  # the plant's pressure over [t_k, t_k+1)
    estimated_pressure_Pa: np.ndarray  # the controller's estimate after the sample's measurement
    feedback_s: np.ndarray  # per sample: measurement in, fields out (Controller.step)
    sample_s: np.ndarray  # per sample: step and prepare (the first sample's preparation is the constructor's)
    accepted: np.ndarray  # the QP's step taken (False: the shifted last plan)
    messages: list = field(default_factory=list)

    def rms_error_mm(self, after_s: float = 0.0) -> float:
        keep = self.t_s >= after_s
        return float(np.sqrt(np.mean((self.peak_mm[keep] - self.reference_mm[keep]) ** 2)))

    def summary(self) -> dict:
        span = float(np.ptp(self.reference_mm))
        fb, sample = 1e3 * self.feedback_s, 1e3 * self.sample_s
        return {"rms_error_mm": self.rms_error_mm(), "rms_error_after_1s_mm": self.rms_error_mm(SCORED_AFTER_S),
                "reference_span_mm": span, "rms_error_of_span": self.rms_error_mm() / span,
                "rms_error_after_1s_of_span": self.rms_error_mm(SCORED_AFTER_S) / span,
                "min_margin": float(self.margin.min()), "min_model_margin": float(self.model_margin.min()),
                "min_stress_kPa": float(self.stress_kPa.min()),
                "feedback_median_ms": float(np.median(fb)), "feedback_max_ms": float(fb.max()),
                "sample_median_ms": float(np.median(sample)), "sample_max_ms": float(sample.max()),
                "fallbacks": int((~self.accepted).sum()), "samples": len(self.t_s)}


def constant(value):
    return lambda t: value


def run(controller: Controller, plant, reference, duration_s: float, pressure=None, noise_mm: float = 0.0,
        delay_samples: int = 0, reachable_mm: tuple[float, float] | None = None, seed: int = 0) -> LoopResult:
    """Track `reference(t) -> peak [mm]` for `duration_s` on `plant` (plant.py). `pressure(t) -> Pa`: the
    plant's pressure (default its own, constant), unknown to the controller; `noise_mm`: the RMS of
    Gaussian noise on the measured peak; `delay_samples`: the plant receives each sample's fields one
    sample late. `reachable_mm` (static_map.reachable) makes an unreachable reference a warning first."""
    h, N = controller.sample_s, controller.horizon
    samples = int(round(duration_s / h))
    times = np.arange(samples) * h
    reference_all = np.array([reference(t) for t in np.arange(samples + N + 1) * h])
    pressure = pressure or constant(plant.pressure)
    rng = np.random.default_rng(seed)
    messages = []

    def say(text):
        messages.append(text)
        warnings.warn(text, ControlWarning, stacklevel=3)

    if reachable_mm is not None:
        low, high = reachable_mm
        outside = (reference_all < low) | (reference_all > high)
        if outside.any():
            say(f"the reference leaves the reachable set [{low:.3f}, {high:.3f}] mm ({int(outside[:samples].sum())} "
                f"of {samples} samples, {reference_all.min():.3f} to {reference_all.max():.3f} mm): the fields will "
                f"saturate there")
    log = {k: [] for k in ("peak", "fields", "margin", "stress", "model_margin", "pressure", "estimate", "sample",
                           "accepted")}
    measured, late, prepare_s = plant.read(), np.zeros(2), controller.prepare_s[-1]
    for k in range(samples):
        start = time.perf_counter()
        fallbacks = controller.fallbacks_in_row
        volume = MM3 * measured.volume_m3 if controller.tuning.volume_noise_mm3 is not None else None
        fields = controller.step(MM * measured.peak_m + noise_mm * rng.standard_normal(),
                                 reference_all[k + 1:k + 1 + N], volume)
        step_s = time.perf_counter() - start
        applied, late = (late, fields) if delay_samples else (fields, None)
        for name, value in (("peak", measured.peak_m), ("fields", applied), ("margin", measured.pullin_margin),
                            ("stress", measured.min_principal_stress_Pa), ("model_margin", controller.model_margin),
                            ("pressure", pressure(times[k])), ("estimate", controller.estimated_pressure_Pa),
                            ("sample", step_s + prepare_s), ("accepted", controller.fallbacks_in_row <= fallbacks)):
            log[name].append(value)
        measured = plant.advance(applied, pressure(times[k]))
        start = time.perf_counter()
        controller.prepare()
        prepare_s = time.perf_counter() - start
    messages.extend(controller.messages)
    result = LoopResult(times, reference_all[:samples], MM * np.array(log["peak"]), np.array(log["fields"]),
                        np.array(log["margin"]), np.array(log["stress"]) / 1e3, np.array(log["model_margin"]),
                        np.array(log["pressure"]), np.array(log["estimate"]), np.array(controller.feedback_s[-samples:]),
                        np.array(log["sample"]), np.array(log["accepted"]), messages)
    _warn_saturation(result, controller.tuning.field_max, say)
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
