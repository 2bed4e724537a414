"""A rung of the reduced DAE discretised at the controller's sample time.

Backward Euler over one sample h, inputs held (zero-order hold, as the plant sees them):

    x+ = x + h · ode(x+, z+, u),    alg(x+, z+, u) = 0,    y+ = peak(x+, z+, u)

Backward Euler is L-stable, so one step per sample is stable for the stiff
equilibrium; on a decay of time η̄ = 0.25 s its relative error is about
h / (2 η̄) = 4 % at h = 20 ms, on the lagging part of the response only,
which the feedback absorbs.
The shape unknowns z are scaled by the radius (positions) so that every
decision variable is O(1e-1 .. 1); the fields are in MV/m, the peak in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from contractile.reduced.dae import PEAK, ReducedModel, build

STRESS = 4  # the smallest principal stress in model.outputs
VOLUME = 1  # the displaced volume
MV = 1e6  # V/m per MV/m
MM = 1e3  # mm per m
MM3 = 1e9  # mm³ per m³


class Buffered:
    """A CasADi Function evaluated in place on numpy buffers (Function.buffer): no conversion of its
    inputs and outputs, which costs more than the evaluation for the condensed QP's dense matrices.
    Calls return fresh numpy arrays (dense, shaped as the Function's outputs)."""

    def __init__(self, function: ca.Function):
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self._args = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        # CasADi stores column-major: a C-ordered (columns, rows) array is its transpose
        self._results = [np.zeros((function.size2_out(i), function.size1_out(i))) for i in range(function.n_out())]
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._results):
            if function.nnz_out(i) != r.size:
                raise ValueError(f"{function.name()}: output {i} is sparse; densify it to evaluate in place")
            self._buffer.set_res(i, memoryview(r))

    def __call__(self, *args) -> list[np.ndarray]:
        for buffer, value in zip(self._args, args):
            buffer[:] = np.ravel(value)
        self._evaluate()
        return [r.T.copy() for r in self._results]


@dataclass
class SampledModel:
    """`model` (reduced.dae) stepped by backward Euler at `h` [s], in scaled variables
    (x, ζ = z / D, fields in MV/m), with the pressure [Pa] a parameter."""

    model: ReducedModel
    h: float
    scene: object

    def __post_init__(self):
        m = self.model
        if m.n_x == 0 or len(m.input_names) != 3:
            raise ValueError("the controller needs an active scene with a viscous fiber branch (three inputs, "
                             "viscous states): set protocol.steady = false and give the scene fibers")
        self.n_x, self.n_z = m.n_x, m.n_z
        # the NMPC's view (nmpc.py): two fields, one disturbance parameter (the pressure), one tracked output
        self.n_fields, self.n_d, self.n_y, self.output_scale = 2, 1, 1, np.ones(1)
        self.expandable = True  # its Functions have an SX form
        self.z_scale = np.where(m.layout.is_position, m.radius, 1.0)
        x, xn, zeta = ca.MX.sym("x", self.n_x), ca.MX.sym("xn", self.n_x), ca.MX.sym("zeta", self.n_z)
        fields, pressure = ca.MX.sym("fields", 2), ca.MX.sym("pressure")
        z = zeta * self.z_scale
        u = ca.vertcat(pressure, MV * fields)
        residual = ca.vertcat(xn - x - self.h * m.ode(xn, z, u), m.alg(xn, z, u))
        y = m.outputs(xn, z, u)
        self.step_residual = ca.Function("step_residual", [x, xn, zeta, fields, pressure], [residual])
        self.peak_mm = ca.Function("peak_mm", [xn, zeta, fields, pressure], [MM * y[PEAK]])
        self.tracked = self.peak_mm
        self.stress_kPa = ca.Function("stress_kPa", [xn, zeta, fields, pressure], [y[STRESS] / 1e3])
        # the margin's Rayleigh quotient at a fixed mode v (normalised v' M v = 1): vᵀ K(x, z, u) v, K scaled as
        # ReducedModel.pullin_margin. It bounds the smallest eigenvalue from above and has its gradient
        # (Hellmann-Feynman) where v is that eigenvalue's mode: the margin to first order about the estimate.
        v = ca.MX.sym("v", self.n_z)
        D = ca.DM(self.z_scale)
        K = m.stiffness(xn, z, u) / (m.mu * m.thickness * m.radius**2)
        self.rayleigh = ca.Function("rayleigh", [xn, zeta, fields, pressure, v], [ca.bilin(K, D * v, D * v)])
        unknown = ca.vertcat(xn, zeta)
        # the sensitivities an extended Kalman filter needs (estimator.py), θ = (x, pressure):
        # of the step residual to its unknowns and to θ, and of the peak and alg at the step's end
        theta, theta_n = ca.vertcat(x, pressure), ca.vertcat(xn, pressure)
        alg = residual[self.n_x:]
        self.step_sensitivity = Buffered(ca.Function("step_sensitivity", [x, xn, zeta, fields, pressure], [
            ca.densify(ca.jacobian(residual, unknown)), ca.densify(ca.jacobian(residual, theta))]).expand())
        measured = ca.vertcat(MM * y[PEAK], MM3 * y[VOLUME])  # what a sensor can give: peak [mm], volume [mm³]
        self.output_sensitivity = Buffered(ca.Function("output_sensitivity", [xn, zeta, fields, pressure], [
            measured, ca.densify(ca.jacobian(measured, theta_n)), ca.densify(ca.jacobian(measured, zeta)),
            ca.densify(ca.jacobian(alg, theta_n)), ca.densify(ca.jacobian(alg, zeta))]).expand())
        step = ca.Function("g", [unknown, ca.vertcat(x, fields, pressure)], [residual]).expand()  # SX: faster
        self._newton = ca.rootfinder("be_step", "newton", step, {"abstol": 1e-10, "max_iter": 30, "error_on_fail": True})

    def step(self, x, zeta, fields_MV, pressure_Pa, fields_before_MV=None):
        """One backward-Euler sample from (x, ζ) under the held fields: (x+, ζ+), a stable state
        (stable_step without its margin)."""
        return self.stable_step(x, zeta, fields_MV, pressure_Pa, fields_before_MV)[:2]

    def stable_step(self, x, zeta, fields_MV, pressure_Pa, fields_before_MV=None, guess=None):
        """One backward-Euler sample: (x+, ζ+, margin, mode) with the margin > 0 there.
        Newton from `guess` (x+, ζ+) if given (the NMPC's plan has one), else from (x, ζ); where it
        fails, or lands on an unstable equilibrium (pull-in margin < 0: a bare Newton solve after a
        large field jump can, reduced.dae.instant_state), the jump from `fields_before_MV` is taken in
        eighths from (x, ζ), each from the last (continuation)."""
        def newton(guess, fields):
            try:
                sol = np.array(self._newton(guess, np.concatenate([x, fields, [pressure_Pa]]))).ravel()
            except RuntimeError:
                return None
            if not np.all(np.isfinite(sol)):
                return None
            margin, mode = self.margin(sol[: self.n_x], sol[self.n_x:], fields, pressure_Pa)
            return (sol, margin, mode) if margin > 0 else None

        start = np.concatenate([x, zeta])
        found = newton(start if guess is None else np.concatenate(guess), fields_MV)
        if found is None and guess is not None:
            found = newton(start, fields_MV)
        if found is None and fields_before_MV is not None:
            found = (start,)
            for tau in np.linspace(0.125, 1.0, 8):
                found = newton(found[0], (1 - tau) * np.asarray(fields_before_MV) + tau * np.asarray(fields_MV))
                if found is None:
                    break
        if found is None:
            raise RuntimeError(f"the controller model's step to fields {np.round(fields_MV, 3)} MV/m at "
                               f"{pressure_Pa:g} Pa found no stable state (past its pull-in?)")
        sol, margin, mode = found
        return sol[: self.n_x], sol[self.n_x:], margin, mode

    def margin(self, x, zeta, fields_MV, pressure_Pa) -> tuple[float, np.ndarray]:
        """The pull-in margin (ReducedModel.pullin_margin) and its mode v, normalised v' M v = 1."""
        m = self.model
        u = np.concatenate([[pressure_Pa], MV * np.asarray(fields_MV)])
        K = np.array(m.stiffness(x, zeta * self.z_scale, u).full())
        D = np.diag(self.z_scale)
        K = D @ K @ D / (m.mu * m.thickness * m.radius**2)
        values, vectors = scipy.linalg.eigh(K, np.diag(m.layout.area_weights()))
        return float(values[0]), vectors[:, 0]

    def relaxed_passive(self):
        """(x0, ζ0): the relaxed passive state under the scene's pressure."""
        return np.asarray(self.model.x0, dtype=float), np.asarray(self.model.z0, dtype=float) / self.z_scale


def sampled(scene, rung: str, nodes: int, h: float) -> SampledModel:
    """The controller's model: `rung` with `nodes` elements of `scene`, at sample time h [s]."""
    if not h > 0:
        raise ValueError(f"the sample time must be > 0 s, got {h!r}")
    return SampledModel(build(scene, nodes=nodes, steady=False, rung=rung), h, scene)
