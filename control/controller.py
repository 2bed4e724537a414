"""The controller a user drives: the NMPC with its estimator, one call per sample.

    c = Controller(scene, rung="membrane", nodes=8, sample_s=0.02, tuning=Tuning())
    every sample:  fields = c.step(measured_peak_mm, reference_ahead_mm)   # measurement in, fields out
                   (apply the fields to the plant)
                   c.prepare()                                            # before the next measurement

A non-axisymmetric scene with zones gets the shape controller: its model the sheet's map behind
a viscous lag (shape_model.py, rung "sheet", `nodes` the map's resolution), its inputs every
zone's (matrix, fiber) fields, its measurement and reference the shape (height [mm], peak
position x [mm], centre slope), reference_ahead an (N, 3) array. It refuses a reference target
outside the map's reachable set (UnreachableTarget, with the nearest reachable shape and its fields);
a target not seen before costs one recipe solve in the step that first sees it (check() clears
targets ahead).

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
from contractile.control.shape_estimator import ShapeEKF
from contractile.control.shape_model import sampled_shape


class ControlWarning(UserWarning):
    """Something the controller's user should know: a fallback to the last plan, saturation."""


class PlantLost(RuntimeError):
    """Tuning.max_fallbacks QPs in a row failed: the controller no longer has a plan that fits the plant."""


class UnreachableTarget(ValueError):
    """A reference target outside the controller model's reachable set (its map, bounds and margin floor)."""



def shape_model(scene, sample_s: float, nodes: int, tuning: Tuning):
    """The shape controller's own model of a scene: its identified map and lag at the tuning's field bounds."""
    return sampled_shape(scene, sample_s, nodes, matrix_max_MV=tuning.matrix_max_MV, fiber_max_MV=tuning.fiber_max_MV)

class Controller:
    def __init__(self, scene, rung: str | None = None, nodes: int = 8, sample_s: float = 0.02,
                 tuning: Tuning | None = None, model=None):
        """`model`: the shape controller's model if not the scene's own identified one (sampled_shape
        at `nodes` and `sample_s`): one whose lag is off, say (shape_model.SampledShapeModel)."""
        self.tuning = tuning or Tuning()
        self.shape = not scene.is_axisymmetric
        rung = ("sheet" if self.shape else "membrane") if rung is None else rung
        if self.shape != (rung == "sheet"):
            raise ValueError(f"scene {scene.name!r} is {'not ' if self.shape else ''}axisymmetric: its controller's "
                             f"rung is {'sheet' if self.shape else 'cap, membrane or shell'}, got {rung!r}")
        if model is not None and not (self.shape and model.h == sample_s):
            raise ValueError(f"a model of one's own is the shape controller's, at the sample time {sample_s!r} s")
        if self.shape:
            self.model = model or shape_model(scene, sample_s, nodes, self.tuning)
            self.estimator = ShapeEKF(self.model, scene.load.pressure_Pa, self.tuning)
        else:
            self.model = sampled(scene, rung, nodes, sample_s)
            self.estimator = PressureEKF(self.model, scene.load.pressure_Pa, self.tuning)
        self.sample_s = sample_s
        self.n_outputs, n_fields = self.model.n_y, self.model.n_fields
        self.nmpc = RTIController(self.model, self.tuning)
        self.nmpc.start(self.estimator.x, self.estimator.zeta, np.zeros(n_fields))
        self.applied = np.zeros(n_fields)  # the fields on the plant over the current sample [MV/m]
        self.committed = np.zeros(n_fields) if self.tuning.delay_samples else None  # on their way (delay)
        self.cleared: dict[tuple, object] = {}  # reference targets checked against the reachable set: their recipes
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

    def check(self, targets) -> list:
        """Each target (height mm, position mm, slope) checked against the reachable set (the shape
        controller only): its recipe (shape_map.Recipe); UnreachableTarget for the first outside it."""
        recipes = []
        for target in np.atleast_2d(np.asarray(targets, dtype=float)):
            key = tuple(np.round(target, 9))
            if key not in self.cleared:
                recipe = self.model.fit.recipe(target, self.tuning.margin_min)
                if not recipe.reachable:
                    miss = ", ".join(f"{100 * m:.1f} %" for m in recipe.miss_of_span)
                    raise UnreachableTarget(
                        f"the target (height {target[0]:.3f} mm, position {target[1]:+.3f} mm, slope {target[2]:+.4f}) "
                        f"is outside the reachable set of {self.model.scene.name!r} with fields up to "
                        f"{self.tuning.matrix_max_MV:g} (matrix) and {self.tuning.fiber_max_MV:g} MV/m (fiber) and the "
                        f"margin above {self.tuning.margin_min:g}: the nearest reachable shape is ({recipe.shape[0]:.3f} "
                        f"mm, {recipe.shape[1]:+.3f} mm, {recipe.shape[2]:+.4f}), off by {miss} of each output's span, "
                        f"at fields {np.round(recipe.fields_MV, 2).tolist()} MV/m (margin {recipe.margin:.2f})")
                self.cleared[key] = recipe
            recipes.append(self.cleared[key])
        return recipes

    def step(self, measured, reference_ahead, volume_mm3: float | None = None) -> np.ndarray:
        """Measurement in, fields out: (matrix, fiber) [MV/m] (per zone for the shape controller), to
        apply now (or at the next sample with Tuning.delay_samples = 1). `measured`: the peak [mm], or
        the shape (height mm, position mm, slope); `reference_ahead` the same at t + h … t + N h. The
        measured volume [mm³] too where Tuning.volume_noise_mm3 says the sensor gives it. Raises
        PlantLost after Tuning.max_fallbacks failed QPs in a row, UnreachableTarget for a target
        outside the reachable set (the shape controller)."""
        start = time.perf_counter()
        if not self._prepared:
            raise RuntimeError("call prepare() between two steps (it runs while the plant moves)")
        ny = self.n_outputs
        ref = np.asarray(reference_ahead, dtype=float)
        if ref.size != self.horizon * ny or (ny > 1 and ref.shape != (self.horizon, ny)) or not np.all(np.isfinite(ref)):
            what = "peaks [mm]" if ny == 1 else "rows (height mm, position mm, slope)"
            raise ValueError(f"the reference ahead must hold {self.horizon} finite {what} (t + h … t + N h), "
                             f"got {ref.shape}")
        measured = np.atleast_1d(np.asarray(measured, dtype=float))
        if measured.shape != (ny,) or not np.all(np.isfinite(measured)):
            what = "peak" if ny == 1 else "shape (height mm, position mm, slope)"
            raise ValueError(f"the measured {what} must be finite ({ny} value(s)), got {measured!r}")
        if self.shape:
            for row in ref:
                if tuple(np.round(row, 9)) not in self.cleared:
                    self.check(row)
        ref = ref.ravel()
        if (volume_mm3 is not None) != self.estimator.measures_volume:
            raise ValueError("a measured volume needs Tuning.volume_noise_mm3, and that tuning needs the volume at "
                             f"every step (volume_noise_mm3 = {self.tuning.volume_noise_mm3}, volume_mm3 = {volume_mm3})")
        if volume_mm3 is not None and not np.isfinite(volume_mm3):
            raise ValueError(f"the measured volume must be finite, got {volume_mm3!r}")
        dtheta = self.estimator.update(measured if volume_mm3 is None else [*measured, volume_mm3])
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
        ny = self.n_outputs
        self._prepare(np.r_[self._ref[ny:], self._ref[-ny:]], start, start_cpu)

    def _prepare(self, ref_guess, start, start_cpu):
        e = self.estimator
        if self.samples:
            try:
                e.predict(self.applied, self._applied_before, self.nmpc.first_state(self.nmpc.plan))
            except RuntimeError as err:  # the model finds no stable state where the estimate says the plant is
                raise PlantLost(f"the estimator lost the plant at sample {self.samples}: {err}") from None
        e.prepare_gain(self.applied)
        if ref_guess is None:  # the first sample: no reference seen yet (it enters linearly: the feedback is exact)
            ref_guess = np.tile(e.predicted_output, self.horizon)
        self.nmpc.prepare(e.model_theta, e.mode, ref_guess, self.applied)
        self._prepared = True
        self.prepare_s.append(time.perf_counter() - start)
        self.prepare_cpu_s.append(time.process_time() - start_cpu)

    def _say(self, text: str):
        self.messages.append(text)
        warnings.warn(text, ControlWarning, stacklevel=3)
