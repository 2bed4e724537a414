"""The shape controller's closed loop: a sheet plant and a Controller, one sample of h at a time.

As loop.py's, with the shape (height, peak position, centre slope) measured and tracked: each
sample read the plant's shape (plus Gaussian noise per output, if asked), step the controller
with the reference ahead, apply its fields (one sample late with a delay), advance the plant,
prepare the controller. The plant's pull-in margin and smallest stress are logged, never given
to the controller; its pressure may follow a schedule the controller is not told.

The score: per output, the RMS error over the samples after each step's first SETTLE_S (the
reference's steps and, where a condition has one, the disturbance's: the step itself and its
transient left out), as a fraction of that output's span in the reference.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from contractile.control.controller import Controller
from contractile.control.loop import constant

SETTLE_S = 0.3
NAMES = ("height", "position", "slope")


@dataclass
class ShapeLoopResult:
    t_s: np.ndarray
    reference: np.ndarray  # (samples, 3): height mm, position mm, slope
    shape: np.ndarray  # the plant's, noise-free
    fields_MV: np.ndarray  # applied over [t_k, t_k+1), per zone (matrix, fiber)
    margin: np.ndarray  # the plant's (logged only)
    stress_kPa: np.ndarray
    model_margin: np.ndarray
    pressure_Pa: np.ndarray
    estimated_pressure_Pa: np.ndarray
    feedback_s: np.ndarray  # per sample, wall time: Controller.step
    sample_s: np.ndarray  # per sample, wall time: step and the preparation before it
    sample_cpu_s: np.ndarray  # the same in the process's CPU time (which a busy machine's preemption does not inflate)
    feedback_cpu_s: np.ndarray
    accepted: np.ndarray
    messages: list = field(default_factory=list)
    disturbance_s: tuple = ()  # times of the disturbance's steps (the pressure's)

    def scored(self, settle_s: float = SETTLE_S, disturbance: bool = True) -> np.ndarray:
        """The samples outside the first settle_s after each change of the reference (and after each
        disturbance step, unless `disturbance` is False)."""
        changed = np.flatnonzero(np.any(np.abs(np.diff(self.reference, axis=0)) > 1e-12, axis=1)) + 1
        starts = list(self.t_s[changed]) + (list(self.disturbance_s) if disturbance else [])
        keep = np.ones(len(self.t_s), dtype=bool)
        for start in starts:
            keep &= ~((self.t_s >= start - 1e-9) & (self.t_s < start + settle_s))
        return keep

    def rms_of_span(self, settle_s: float = SETTLE_S, disturbance: bool = True) -> np.ndarray:
        keep = self.scored(settle_s, disturbance)
        span = np.ptp(self.reference, axis=0)
        rms = np.sqrt(np.mean((self.shape[keep] - self.reference[keep]) ** 2, axis=0))
        return rms / np.where(span > 0, span, np.nan)

    def summary(self) -> dict:
        fb, sample = 1e3 * self.feedback_s, 1e3 * self.sample_s
        fb_cpu, sample_cpu = 1e3 * self.feedback_cpu_s, 1e3 * self.sample_cpu_s
        rms = self.rms_of_span()
        return {**{f"rms_{n}_of_span": float(r) for n, r in zip(NAMES, rms)},
                **{f"reference_span_{n}": float(s) for n, s in zip(NAMES, np.ptp(self.reference, axis=0))},
                "worst_rms_of_span": float(np.nanmax(rms)),
                "worst_rms_of_span_disturbance_scored": float(np.nanmax(self.rms_of_span(disturbance=False))),
                "min_margin": float(self.margin.min()), "min_model_margin": float(self.model_margin.min()),
                "min_stress_kPa": float(self.stress_kPa.min()),
                "feedback_median_ms": float(np.median(fb)), "feedback_max_ms": float(fb.max()),
                "sample_median_ms": float(np.median(sample)), "sample_max_ms": float(sample.max()),
                "feedback_cpu_median_ms": float(np.median(fb_cpu)), "feedback_cpu_max_ms": float(fb_cpu.max()),
                "sample_cpu_median_ms": float(np.median(sample_cpu)), "sample_cpu_max_ms": float(sample_cpu.max()),
                "fallbacks": int((~self.accepted).sum()), "samples": len(self.t_s)}


def run(controller: Controller, plant, reference, duration_s: float, pressure=None, noise=(0.0, 0.0, 0.0),
        delay_samples: int = 0, seed: int = 0, disturbance_s: tuple = ()) -> ShapeLoopResult:
    """Track `reference(t) -> (height mm, position mm, slope)` for `duration_s` on a sheet plant
    (sheet_plant.py). `pressure(t) -> Pa` the plant's (unknown to the controller); `noise` the RMS of the
    noise on each measured output; `delay_samples` = 1: the plant gets each sample's fields one sample late; `disturbance_s`
    the times of the pressure's steps, scored as the reference's are.
    Every target of the reference is checked against the reachable set first (Controller.check)."""
    h, N = controller.sample_s, controller.horizon
    samples = int(round(duration_s / h))
    times = np.arange(samples) * h
    reference_all = np.array([reference(t) for t in np.arange(samples + N + 1) * h])
    controller.check(np.unique(reference_all, axis=0))
    pressure = pressure or constant(plant.pressure)
    rng = np.random.default_rng(seed)
    noise = np.asarray(noise, dtype=float)
    log = {k: [] for k in ("shape", "fields", "margin", "stress", "model_margin", "pressure", "estimate", "sample",
                           "sample_cpu", "feedback_cpu", "accepted")}
    measured, late = plant.read(), np.zeros(controller.model.n_fields)
    prepare_s, prepare_cpu_s = controller.prepare_s[-1], controller.prepare_cpu_s[-1]
    for k in range(samples):
        noisy = measured.shape + noise * rng.standard_normal(3)
        start, start_cpu = time.perf_counter(), time.process_time()
        fallbacks = controller.fallbacks_in_row
        fields = controller.step(noisy, reference_all[k + 1:k + 1 + N])
        step_s, step_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
        applied, late = (late, fields) if delay_samples else (fields, None)
        for name, value in (("shape", measured.shape), ("fields", applied), ("margin", measured.pullin_margin),
                            ("stress", measured.min_principal_stress_Pa), ("model_margin", controller.model_margin),
                            ("pressure", pressure(times[k])), ("estimate", controller.estimated_pressure_Pa),
                            ("sample", step_s + prepare_s), ("sample_cpu", step_cpu_s + prepare_cpu_s),
                            ("feedback_cpu", step_cpu_s), ("accepted", controller.fallbacks_in_row <= fallbacks)):
            log[name].append(value)
        measured = plant.advance(applied, pressure(times[k]))
        start, start_cpu = time.perf_counter(), time.process_time()
        controller.prepare()
        prepare_s, prepare_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
    return ShapeLoopResult(times, reference_all[:samples], np.array(log["shape"]), np.array(log["fields"]),
                           np.array(log["margin"]), np.array(log["stress"]) / 1e3, np.array(log["model_margin"]),
                           np.array(log["pressure"]), np.array(log["estimate"]),
                           np.array(controller.feedback_s[-samples:]), np.array(log["sample"]),
                           np.array(log["sample_cpu"]), np.array(log["feedback_cpu"]), np.array(log["accepted"]),
                           list(controller.messages), tuple(disturbance_s))
