"""The shape controller's model: the sheet's relaxed map (shape_map.py) behind a viscous lag per input,
identified from the sheet's own step responses, sampled at h by backward Euler.

With a the squared fields (E / E_ref)², one lag state x_j per input:

    x_j+ = (x_j + c_j a_j) / (1 + c_j),     c_j = h / τ_j                      (backward Euler of τ ẋ = a − x)
    y_k = g_k(α_k ∘ a + (1 − α_k) ∘ x+, p) + (0, d_x, d_s)_k

g the fitted relaxed map (height mm, position mm, slope; margin, stress kPa), α_kj the instant
fraction of output k's response to input j (the part of a field step the sheet takes at once,
with its viscous branch held; above 1 where the instant response overshoots the relaxed one, as
the margin's does) and τ_j the time of the rest; at rest x = a and y is the relaxed map. The disturbances
d = (p, d_x, d_s): the unknown pressure and offsets on the position and the slope, random walks
in the estimator (estimator_shape.py), three for three outputs, so that the tracking is offset-free.

`fit_lag` finds α_kj, τ_j from the sheet rung stepped in Python (control/sheet_plant.py), one
input stepped at a time from the relaxed passive state, by least squares on the responses
normalised by their own amplitudes (the map's error left out of the lag's fit).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from contractile.control.nmpc import FIELD_REF_MV, ROUND_OFF
from contractile.control.shape_map import SHAPE, ShapeFit, ShapeMap, shape_map
from contractile.control.sheet_plant import SheetPlant, ShapeMeasurement
from contractile.kernels import cache_dir
from contractile.reduced.native_sheet import sheet_source_key

IDENTIFY_S = 1.5  # each step response's length [s]
MARGIN, STRESS = 3, 4  # in the map's OUTPUTS


@dataclass
class Lag:
    instant: np.ndarray  # α (outputs, inputs)
    tau_s: np.ndarray  # τ per input [s]
    fit_rms: float  # of the normalised responses


def step_responses(scene, resolution: int, h: float, field_max_MV, duration_s: float = IDENTIFY_S) -> list:
    """Per input: the sheet's (height, position, slope, margin, stress kPa) over time after that input
    steps to half its squared bound, the others at zero (rows: samples; the first row the passive state)."""
    def row(y):
        return np.r_[y.shape, y.pullin_margin, 1e-3 * y.min_principal_stress_Pa]

    responses = []
    for j, limit in enumerate(field_max_MV):
        plant = SheetPlant(scene, resolution, h)
        fields = np.zeros(len(field_max_MV))
        fields[j] = limit / np.sqrt(2)
        rows = [row(plant.read())]
        for _ in range(int(round(duration_s / h))):
            rows.append(row(plant.advance(fields)))
        responses.append(np.array(rows))
    return responses


def fit_lag(responses, h: float) -> Lag:
    """Per input j, τ_j and each output's α_kj by least squares on its step response, the relaxed end
    value a free amplitude A_k (the response at its last sample has not quite settled):
    y_k − y_k(0) = A_k (α_kj + (1 − α_kj)(1 − (1 + c_j)^−k)), residuals normalised by each output's
    change. An output that moves by less than 1e-3 of its largest move over the inputs keeps α = 1."""
    outputs = responses[0].shape[1]
    largest = np.max([np.abs(y[-1] - y[0]) for y in responses], axis=0)
    instant, tau, errors = np.ones((outputs, len(responses))), [], []
    for j, y in enumerate(responses):
        change = y[-1] - y[0]
        moved = np.flatnonzero(np.abs(change) > 1e-3 * largest)
        r = (y[1:, moved] - y[0, moved]) / change[moved]
        k = np.arange(1, len(r) + 1)[:, None]
        m = len(moved)

        def residual(v):
            alpha, amplitude, c = v[1:1 + m], v[1 + m:], h / v[0]
            return (amplitude * (alpha + (1 - alpha) * (1 - (1 + c) ** -k)) - r).ravel()

        start = np.r_[0.25, np.full(m, 0.9), np.ones(m)]
        sol = least_squares(residual, start, bounds=(np.r_[1e-3, np.full(m, -1.0), np.full(m, 0.5)],
                                                     np.r_[10.0, np.full(m, 3.0), np.full(m, 2.0)]),
                            xtol=1e-14, ftol=1e-14, gtol=1e-14)
        tau.append(sol.x[0])
        instant[moved, j] = sol.x[1:1 + m]
        errors.append(sol.fun)
    return Lag(instant, np.array(tau), float(np.sqrt(np.mean(np.concatenate(errors) ** 2))))


def lag_of(scene, resolution: int, h: float, field_max_MV) -> Lag:
    """fit_lag of step_responses, cached on disk by the sheet's source key, h and the bounds."""
    key = repr(("lag", 3, sheet_source_key(scene, resolution), h, np.asarray(field_max_MV).tolist(), IDENTIFY_S))
    path = cache_dir() / f"shape_lag_{hashlib.sha256(key.encode()).hexdigest()[:16]}.json"
    if path.exists():
        found = json.loads(path.read_text())
        return Lag(np.array(found["instant"]), np.array(found["tau_s"]), found["fit_rms"])
    lag = fit_lag(step_responses(scene, resolution, h, field_max_MV), h)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"instant": lag.instant.tolist(), "tau_s": lag.tau_s.tolist(), "fit_rms": lag.fit_rms}))
    return lag


class SampledShapeModel:
    """The identified model at sample time h, in the NMPC's view (nmpc.py): inputs the fields [MV/m],
    states the lags (no algebraic states), disturbances d = (p [Pa], d_x [mm], d_s), outputs the shape."""

    def __init__(self, fit: ShapeFit, lag: Lag, h: float, scene, resolution: int):
        self.fit, self.lag, self.h, self.scene, self.resolution = fit, lag, h, scene, resolution
        self.n_fields = self.n_x = fit.inputs
        self.n_z, self.n_d, self.n_y = 0, 3, SHAPE
        self.output_scale = fit.spans / fit.spans[0]  # an error of a fraction of each span costs alike
        self.c = h / lag.tau_s
        x, xn, zeta, fields, d = (ca.MX.sym("x", self.n_x), ca.MX.sym("xn", self.n_x), ca.MX.sym("zeta", 0),
                                  ca.MX.sym("fields", self.n_fields), ca.MX.sym("d", 3))
        a = (fields / FIELD_REF_MV) ** 2 - ROUND_OFF
        c = ca.DM(self.c)
        y = ca.vertcat(*[fit.symbolic(ca.DM(alpha) * a + ca.DM(1 - alpha) * xn, d[0])[k]
                         for k, alpha in enumerate(lag.instant)])  # output k at its own effective fields
        shape = y[:SHAPE] + ca.vertcat(0, d[1], d[2])
        self.step_residual = ca.Function("step_residual", [x, xn, zeta, fields, d], [(1 + c) * xn - x - c * a])
        self.tracked = ca.Function("tracked", [xn, zeta, fields, d], [shape])
        self.stress_kPa = ca.Function("stress_kPa", [xn, zeta, fields, d], [y[STRESS]])
        v = ca.MX.sym("v", 0)
        self.rayleigh = ca.Function("margin", [xn, zeta, fields, d, v], [y[MARGIN]])  # the fitted margin itself
        self.outputs = ca.Function("outputs", [xn, fields, d], [shape, ca.jacobian(shape, ca.vertcat(xn, d)),
                                                               y[MARGIN]])
        self.expandable = False  # the map's B-spline has no SX form

    def lag_off_by(self, relative: float) -> "SampledShapeModel":
        """The same model with every identified τ times (1 + relative): a model error on purpose."""
        lag = replace(self.lag, tau_s=self.lag.tau_s * (1.0 + relative))
        return SampledShapeModel(self.fit, lag, self.h, self.scene, self.resolution)

    def step(self, x, fields_MV):
        """x+ under the fields held over a sample."""
        a = (np.asarray(fields_MV, dtype=float) / FIELD_REF_MV) ** 2
        return (x + self.c * a) / (1 + self.c)

    def relaxed_passive(self):
        return np.zeros(self.n_x), np.zeros(0)

    def shape(self, x, fields_MV, d) -> np.ndarray:
        return np.array(self.outputs(x, fields_MV, d)[0]).ravel()


def sampled_shape(scene, h: float, resolution: int = 8, points: int = 5, matrix_max_MV: float = 10.0,
                  fiber_max_MV: float = 15.0) -> SampledShapeModel:
    """The shape controller's model of `scene`: the map at `resolution` on `points` per input, its lag."""
    if not h > 0:
        raise ValueError(f"the sample time must be > 0 s, got {h!r}")
    found: ShapeMap = shape_map(scene, resolution, points, matrix_max_MV, fiber_max_MV)
    return SampledShapeModel(found.fit(), lag_of(scene, resolution, h, found.field_max_MV), h, scene, resolution)


class ModelShapePlant:
    """The shape model itself as the plant (at its own sample time): the quick plant of the tests."""

    def __init__(self, model: SampledShapeModel, pressure_Pa: float):
        self.model, self.pressure = model, pressure_Pa
        self.x, self.fields, self.now = np.zeros(model.n_x), np.zeros(model.n_fields), pressure_Pa

    def read(self) -> ShapeMeasurement:
        shape, _, margin = self.model.outputs(self.x, self.fields, [self.now, 0.0, 0.0])
        stress = self.model.stress_kPa(self.x, np.zeros(0), self.fields, [self.now, 0.0, 0.0])
        h, x, s = np.array(shape).ravel()
        return ShapeMeasurement(1e-3 * h, 1e-3 * x, 0.0, np.nan, s, 1e3 * float(stress), float(margin))

    def advance(self, fields_MV, pressure_Pa: float | None = None) -> ShapeMeasurement:
        self.fields = np.asarray(fields_MV, dtype=float)
        self.now = self.pressure if pressure_Pa is None else pressure_Pa
        self.x = self.model.step(self.x, self.fields)
        return self.read()

    def close(self):
        pass
