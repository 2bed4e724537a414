"""The controller a user drives: the NMPC with its estimator, one call per sample.

    c = Controller(scene, rung="membrane", nodes=8, sample_s=0.02, tuning=Tuning())
    every sample:  fields = c.step(measured_peak_mm, reference_ahead_mm)   # measurement in, fields out
                   (apply the fields to the plant)
                   c.prepare()                                            # before the next measurement

step is the feedback phase only (the estimator's update by the innovation and one prepared QP:
nmpc.py, estimator.py); prepare does everything that needs no measurement (the estimator's
prediction and gain, the margin's mode, the linearisation and condensing at the predicted
estimate). reference_ahead_mm holds the reference at the next `horizon` samples, t + h … t + N h
(the controller previews the reference). With Tuning.delay_samples = 1 the fields that step
returns are applied one sample later, and the controller plans with the fields already on their way.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from contractile.control.estimator import PressureEKF
from contractile.control.model import sampled
from contractile.control.nmpc import RTIController, Tuning


class ControlWarning(UserWarning):
    """Something the controller's user should know: a fallback to the last plan, saturation."""


class PlantLost(RuntimeError):
    """Tuning.max_fallbacks QPs in a row failed: the controller no longer has a plan that fits the plant."""


class Controller:
    def __init__(self, scene, rung: str = "membrane", nodes: int = 8, sample_s: float = 0.02,
                 tuning: Tuning | None = None):
        self.tuning = tuning or Tuning()
        self.model = sampled(scene, rung, nodes, sample_s)
        self.sample_s = sample_s
        self.estimator = PressureEKF(self.model, scene.load.pressure_Pa, self.tuning)
        self.nmpc = RTIController(self.model, self.tuning)
        self.nmpc.start(self.estimator.x, self.estimator.zeta, np.zeros(2))
        self.applied = np.zeros(2)  # the fields on the plant over the current sample [MV/m]
        self.committed = np.zeros(2) if self.tuning.delay_samples else None  # on their way (delay)
        self.fallbacks_in_row = 0
        self.messages: list[str] = []
        self.feedback_s: list[float] = []  # per sample: step()
        self.prepare_s: list[float] = []  # per sample: prepare() (the first one inside the constructor)
        self.prepare_cpu_s: list[float] = []  # the same in the process's CPU time
        self.samples = 0
        self._ref = None
        self._prepared = False
        self._prepare(None, time.perf_counter(), time.process_time())

    @property
    def horizon(self) -> int:
        return self.tuning.horizon

    @property
    def estimated_pressure_Pa(self) -> float:
        return self.estimator.pressure_Pa

    @property
    def model_margin(self) -> float:
        """The controller model's pull-in margin at the predicted estimate, under the applied fields."""
        return self.estimator.margin

    def step(self, peak_mm: float, reference_ahead_mm, volume_mm3: float | None = None) -> np.ndarray:
        """Measurement in, fields out: (matrix, fiber) [MV/m], to apply now (or at the next sample
        with Tuning.delay_samples = 1). The measured volume [mm³] too where Tuning.volume_noise_mm3 says
        the sensor gives it. Raises PlantLost after Tuning.max_fallbacks failed QPs in a row."""
        start = time.perf_counter()
        if not self._prepared:
            raise RuntimeError("call prepare() between two steps (it runs while the plant moves)")
        ref = np.asarray(reference_ahead_mm, dtype=float).ravel()
        if ref.shape != (self.horizon,) or not np.all(np.isfinite(ref)):
            raise ValueError(f"reference_ahead_mm must hold {self.horizon} finite peaks [mm] (t + h … t + N h), "
                             f"got {np.asarray(reference_ahead_mm).shape}")
        if not np.isfinite(peak_mm):
            raise ValueError(f"the measured peak must be finite, got {peak_mm!r}")
        if (volume_mm3 is not None) != self.estimator.measures_volume:
            raise ValueError("a measured volume needs Tuning.volume_noise_mm3, and that tuning needs the volume at "
                             f"every step (volume_noise_mm3 = {self.tuning.volume_noise_mm3}, volume_mm3 = {volume_mm3})")
        if volume_mm3 is not None and not np.isfinite(volume_mm3):
            raise ValueError(f"the measured volume must be finite, got {volume_mm3!r}")
        dtheta = self.estimator.update([peak_mm] if volume_mm3 is None else [peak_mm, volume_mm3])
        a_prev = self.nmpc.prepared.a_prev
        fields, accepted = self.nmpc.feedback(dtheta, ref, self.committed)
        if self.tuning.converged:
            fields, _ = self.nmpc.converge(self.estimator.model_theta, ref, a_prev, self.estimator.mode,
                                           self.committed)
        self._ref, self._prepared = ref, False
        self.fallbacks_in_row = 0 if accepted else self.fallbacks_in_row + 1
        if not accepted:
            self._say(f"sample {self.samples} (t = {self.samples * self.sample_s:.3f} s): the QP failed; applying the "
                      f"last feasible plan, shifted by one sample")
        if self.fallbacks_in_row >= self.tuning.max_fallbacks:
            raise PlantLost(f"{self.fallbacks_in_row} QPs in a row failed (Tuning.max_fallbacks): the controller has "
                            f"lost the plant at sample {self.samples}; hold the plant safe and restart it")
        self._applied_before = self.applied
        if self.committed is not None:  # the fields planned for the next sample go out; this sample's are on
            self.applied, self.committed = self.committed, fields
        else:
            self.applied = fields
        self.samples += 1
        self.feedback_s.append(time.perf_counter() - start)
        return fields

    def prepare(self):
        """The estimator's prediction over the sample now running and the NMPC's preparation for the next."""
        start, start_cpu = time.perf_counter(), time.process_time()
        if self._prepared:
            raise RuntimeError("prepare() runs once after each step()")
        self._prepare(np.r_[self._ref[1:], self._ref[-1]], start, start_cpu)

    def _prepare(self, ref_guess, start, start_cpu):
        e = self.estimator
        if self.samples:
            try:
                e.predict(self.applied, self._applied_before, self.nmpc.first_state(self.nmpc.plan))
            except RuntimeError as err:  # the model finds no stable state where the estimate says the plant is
                raise PlantLost(f"the estimator lost the plant at sample {self.samples}: {err}") from None
        e.prepare_gain(self.applied)
        if ref_guess is None:  # the first sample: no reference seen yet (it enters linearly: the feedback is exact)
            ref_guess = np.full(self.horizon, e.predicted_peak_mm)
        self.nmpc.prepare(e.model_theta, e.mode, ref_guess, self.applied)
        self._prepared = True
        self.prepare_s.append(time.perf_counter() - start)
        self.prepare_cpu_s.append(time.process_time() - start_cpu)

    def _say(self, text: str):
        self.messages.append(text)
        warnings.warn(text, ControlWarning, stacklevel=3)
