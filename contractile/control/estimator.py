"""An extended Kalman filter on the controller's sampled model, from the measured peak only.

The filter's state is θ = (x, p): the viscous states and the pressure, whose unknown part is a
random walk (an input disturbance: offset-free, since the innovation can only settle at zero).
Over one sample under the held fields E (model.py, backward Euler), with ζ the shape that the
equilibrium gives:

    x_{k+1} = f(x_k, E_k, p_k) + w_x,   p_{k+1} = p_k + w_p,   y_k = peak(x_k, ζ_k, E_{k-1}, p_k) + v

    predict:   θ⁻ = f(θ⁺),  P⁻ = Φ P⁺ Φᵀ + Q,    Φ = dθ_{k+1}/dθ_k = −A⁻¹ B (implicit function theorem on
               the step residual R(x, x+, ζ+, E, p) = 0: A = ∂R/∂(x+, ζ+), B = ∂R/∂(x, p))
    gain:      H = dy/dθ along alg = 0 (dζ/dθ = −alg_ζ⁻¹ alg_θ),  K = P⁻ Hᵀ / (H P⁻ Hᵀ + R)
    update:    θ⁺ = θ⁻ + K (y − ŷ⁻),  P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ (Joseph form)

Everything but the update needs no measurement, so it runs in the controller's preparation
(Controller.prepare); the update is one scalar innovation times K. Nothing of the plant is read
but its peak: the pull-in margin and the stress come from the model at θ.
"""

from __future__ import annotations

import numpy as np

from contractile.control.model import SampledModel


class PressureEKF:
    def __init__(self, model: SampledModel, pressure_Pa: float, tuning):
        self.model, self.tuning = model, tuning
        self.nominal_pressure_Pa = pressure_Pa
        x, self.zeta = model.relaxed_passive()
        self.theta = np.r_[x, pressure_Pa]
        n = model.n_x + 1
        self.P = np.diag(np.r_[np.full(model.n_x, tuning.state_walk**2), tuning.pressure_prior_Pa**2])
        self.Q = np.diag(np.r_[np.full(model.n_x, tuning.state_walk**2), tuning.pressure_walk_Pa**2])
        self.R = tuning.peak_noise_mm**2
        self.K = np.zeros(n)
        self.predicted_peak_mm = float("nan")
        self.margin, self.mode = model.margin(x, self.zeta, np.zeros(2), pressure_Pa)
        self._dzeta = np.zeros((model.n_z, n))

    @property
    def x(self) -> np.ndarray:
        return self.theta[: self.model.n_x]

    @property
    def pressure_Pa(self) -> float:
        return float(self.theta[-1])

    def predict(self, fields_MV, fields_before_MV):
        """θ⁻ and P⁻ one sample on under `fields_MV` (held), from θ⁺; the margin and its mode there."""
        s, nx = self.model, self.model.n_x
        x, p = self.x, self.pressure_Pa
        xn, zn, self.margin, self.mode = s.stable_step(x, self.zeta, fields_MV, p, fields_before_MV)
        A, B = s.step_sensitivity(x, xn, zn, fields_MV, p)
        Phi = np.eye(nx + 1)
        Phi[:nx] = -np.linalg.solve(A, B)[:nx]
        self.theta, self.zeta = np.r_[xn, p], zn
        self.P = Phi @ self.P @ Phi.T + self.Q

    def prepare_gain(self, fields_MV):
        """ŷ⁻, H, the gain K and P⁺ for the measurement at the end of a sample under `fields_MV`."""
        y, Hy, Hz, Ay, Az = self.model.output_sensitivity(self.x, self.zeta, fields_MV, self.pressure_Pa)
        self._dzeta = -np.linalg.solve(Az, Ay)
        H = (Hy + Hz @ self._dzeta).ravel()
        PH = self.P @ H
        self.K = PH / (H @ PH + self.R)
        IKH = np.eye(len(H)) - np.outer(self.K, H)
        self.P = IKH @ self.P @ IKH.T + self.R * np.outer(self.K, self.K)
        self.predicted_peak_mm = float(y.ravel()[0])

    def update(self, peak_mm: float) -> np.ndarray:
        """θ⁺ from the measured peak [mm]: returns the correction dθ = K (y − ŷ⁻)."""
        dtheta = self.K * (peak_mm - self.predicted_peak_mm)
        self.theta = self.theta + dtheta
        self.zeta = self.zeta + self._dzeta @ dtheta  # first order; the next predict's Newton starts from it
        return dtheta
