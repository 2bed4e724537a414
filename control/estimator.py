"""An extended Kalman filter on the controller's sampled model, from the measured peak (and volume).

The filter's state is θ = (x, p[, d_V]): the viscous states and the pressure, whose unknown part is
a random walk (an input disturbance: offset-free, since the innovation can only settle at zero),
and where the volume is measured, an offset d_V on it (a random walk too: the model's volume error
is its own, not the pressure's). Over one sample under the held fields E (model.py, backward
Euler), with ζ the shape that the equilibrium gives:

    x_{k+1} = f(x_k, E_k, p_k) + w_x,   p_{k+1} = p_k + w_p,   d_V,k+1 = d_V,k + w_V
    y_k = (peak, volume + d_V)(x_k, ζ_k, E_{k-1}, p_k) + v

    predict:   θ⁻ = f(θ⁺),  P⁻ = Φ P⁺ Φᵀ + Q,    Φ = dθ_{k+1}/dθ_k, its (x, p) block −A⁻¹ B (implicit
               function theorem on the step residual R(x, x+, ζ+, E, p) = 0: A = ∂R/∂(x+, ζ+), B = ∂R/∂(x, p))
    gain:      H = dy/dθ along alg = 0 (dζ/dθ = −alg_ζ⁻¹ alg_θ),  K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹
    update:    θ⁺ = θ⁻ + K (y − ŷ⁻),  P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ (Joseph form)

Everything but the update needs no measurement, so it runs in the controller's preparation
(Controller.prepare); the update is the innovation times K. Nothing of the plant is read but its
peak (and volume): the pull-in margin and the stress come from the model at θ.
"""

from __future__ import annotations

import numpy as np

from contractile.control.model import SampledModel


class PressureState:
    """What both filters share: θ starts with the model's states x, then the pressure p; the gain K
    and the Joseph-form P⁺ of a linearised measurement H, and the update θ⁺ = θ⁻ + K (y − ŷ⁻)."""

    @property
    def x(self) -> np.ndarray:
        return self.theta[: self.model.n_x]

    @property
    def pressure_Pa(self) -> float:
        return float(self.theta[self.model.n_x])

    def _gain(self, H):
        """K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹ and P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ."""
        PH = self.P @ H.T
        self.K = np.linalg.solve(H @ PH + self.R, PH.T).T
        IKH = np.eye(len(self.theta)) - self.K @ H
        self.P = IKH @ self.P @ IKH.T + self.K @ self.R @ self.K.T

    def _innovate(self, measured) -> np.ndarray:
        """θ⁺ = θ⁻ + K (y − ŷ⁻); the correction K (y − ŷ⁻)."""
        dtheta = self.K @ (np.asarray(measured, dtype=float) - self.predicted)
        self.theta = self.theta + dtheta
        return dtheta


class PressureEKF(PressureState):
    def __init__(self, model: SampledModel, pressure_Pa: float, tuning):
        self.model, self.tuning = model, tuning
        self.measures_volume = tuning.volume_noise_mm3 is not None
        nx = model.n_x
        x, self.zeta = model.relaxed_passive()
        volume = [0.0] if self.measures_volume else []
        self.theta = np.r_[x, pressure_Pa, volume]
        state = np.full(nx, tuning.state_walk**2)
        self.P = np.diag(np.r_[state, tuning.pressure_prior_Pa**2, [tuning.volume_prior_mm3**2] * len(volume)])
        self.Q = np.diag(np.r_[state, tuning.pressure_walk_Pa**2, [tuning.volume_walk_mm3**2] * len(volume)])
        self.R = np.diag([tuning.peak_noise_mm**2] + ([tuning.volume_noise_mm3**2] if volume else []))
        self.K = np.zeros((len(self.theta), len(self.R)))
        self.predicted = np.full(len(self.R), np.nan)
        self.margin, self.mode = model.margin(x, self.zeta, np.zeros(2), pressure_Pa)
        self._dzeta = np.zeros((model.n_z, nx + 1))

    @property
    def model_theta(self) -> np.ndarray:
        """(x, p): the part of θ the controller's model takes."""
        return self.theta[: self.model.n_x + 1]

    @property
    def predicted_peak_mm(self) -> float:
        return float(self.predicted[0])

    @property
    def predicted_output(self) -> np.ndarray:
        """What the NMPC tracks, predicted: the peak [mm]."""
        return self.predicted[:1]

    def predict(self, fields_MV, fields_before_MV, guess=None):
        """θ⁻ and P⁻ one sample on under `fields_MV` (held), from θ⁺; the margin and its mode there.
        `guess`: (x+, ζ+) to start the model's step from (model.stable_step)."""
        s, nx = self.model, self.model.n_x
        x, p = self.x, self.pressure_Pa
        xn, zn, self.margin, self.mode = s.stable_step(x, self.zeta, fields_MV, p, fields_before_MV, guess)
        A, B = s.step_sensitivity(x, xn, zn, fields_MV, p)
        Phi = np.eye(len(self.theta))
        Phi[:nx, :nx + 1] = -np.linalg.solve(A, B)[:nx]
        self.theta, self.zeta = np.r_[xn, self.theta[nx:]], zn
        self.P = Phi @ self.P @ Phi.T + self.Q

    def prepare_gain(self, fields_MV):
        """ŷ⁻, H, the gain K and P⁺ for the measurement at the end of a sample under `fields_MV`."""
        y, Hy, Hz, Ay, Az = self.model.output_sensitivity(self.x, self.zeta, fields_MV, self.pressure_Pa)
        self._dzeta = -np.linalg.solve(Az, Ay)
        H = Hy + Hz @ self._dzeta  # rows peak, volume; columns (x, p)
        y = y.ravel()
        if self.measures_volume:
            H = np.hstack([H, [[0.0], [1.0]]])  # the volume offset d_V
            self.predicted = y + np.r_[0.0, self.theta[-1]]
        else:
            H, self.predicted = H[:1], y[:1]
        self._gain(H)

    def update(self, measured) -> np.ndarray:
        """θ⁺ from the measurement, (peak [mm]) or (peak [mm], volume [mm³]): the correction of (x, p)."""
        dtheta = self._innovate(measured)
        n = self.model.n_x + 1
        self.zeta = self.zeta + self._dzeta @ dtheta[:n]  # first order; the next predict's Newton starts from it
        return dtheta[:n]
