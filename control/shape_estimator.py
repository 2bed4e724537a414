"""An extended Kalman filter on the shape model (shape_model.py), from the measured shape.

θ = (x, p, d_x, d_s): the lag states, the pressure and the offsets on the peak's position and
the centre's slope, the last three random walks (input and output disturbances: offset-free
on all three outputs, the innovation settling at zero). Over a sample under the held fields:

    x+ = (x + c ∘ a) / (1 + c)   (linear: Φ = diag(1 / (1 + c)) on x, the identity on the rest)
    y  = (height, position, slope)(x+, a, θ) + v

with the gain, covariance and update PressureEKF's (estimator.py, PressureState): all but the update θ⁺ =
θ⁻ + K (y − ŷ⁻) runs before the measurement (Controller.prepare).
"""

from __future__ import annotations

import numpy as np

from contractile.control.estimator import PressureState
from contractile.control.shape_model import SampledShapeModel


class ShapeEKF(PressureState):
    measures_volume = False

    def __init__(self, model: SampledShapeModel, pressure_Pa: float, tuning):
        self.model, self.tuning = model, tuning
        nx = model.n_x
        self.theta = np.r_[np.zeros(nx), pressure_Pa, 0.0, 0.0]
        state = np.full(nx, tuning.state_walk**2)
        self.P = np.diag(np.r_[state, tuning.pressure_prior_Pa**2, tuning.position_prior_mm**2, tuning.slope_prior**2])
        self.Q = np.diag(np.r_[state, tuning.pressure_walk_Pa**2, tuning.position_walk_mm**2, tuning.slope_walk**2])
        self.R = np.diag([tuning.peak_noise_mm**2, tuning.position_noise_mm**2, tuning.slope_noise**2])
        self.K = np.zeros((len(self.theta), 3))
        self.zeta, self.mode = np.zeros(0), np.zeros(0)
        self.predicted = np.full(3, np.nan)
        self._fields = np.zeros(model.n_fields)
        self.margin = float(model.outputs(self.x, self._fields, self.theta[nx:])[2])

    @property
    def model_theta(self) -> np.ndarray:
        return self.theta

    @property
    def predicted_output(self) -> np.ndarray:
        return self.predicted

    def predict(self, fields_MV, fields_before_MV=None, guess=None):
        """θ⁻, P⁻ one sample on under `fields_MV` held; the model's margin there (RuntimeError where the
        fitted margin says the sheet has no stable state: the controller reports the plant lost)."""
        s, nx = self.model, self.model.n_x
        self.theta = np.r_[s.step(self.x, fields_MV), self.theta[nx:]]
        Phi = np.eye(len(self.theta))
        Phi[:nx, :nx] = np.diag(1 / (1 + s.c))
        self.P = Phi @ self.P @ Phi.T + self.Q
        self.margin = float(s.outputs(self.x, fields_MV, self.theta[nx:])[2])
        if not self.margin > 0:
            raise RuntimeError(f"the shape model's margin is {self.margin:.3g} at fields {np.round(fields_MV, 3)} MV/m "
                               f"and {self.pressure_Pa:.4g} Pa: past its pull-in")

    def prepare_gain(self, fields_MV):
        y, H, self.margin = self.model.outputs(self.x, fields_MV, self.theta[self.model.n_x:])
        self.predicted, H = np.array(y).ravel(), np.array(H)
        self.margin = float(self.margin)
        self._gain(H)

    def update(self, measured) -> np.ndarray:
        return self._innovate(measured)
