"""NMPC of the peak deflection with both fields, by real-time iteration split into preparation and feedback.

The optimal control problem over N samples of h (multiple shooting: the
sampled model's backward-Euler steps are equality constraints, states and
inputs all decision variables):

    min  Σ_k  q (ŷ_k − r_k)² + r_Δ |a_k − a_{k−1}|² + r_a Σ a_k + w_s (s_k² + s_k)
    s.t. x_{k+1}, ζ_{k+1} = one backward-Euler sample of (x_k, E_k) at the pressure p
         x_0, p = the estimate θ (estimator.py)
         0 ≤ a_k ≤ (E_max / E_ref)²                        (field limits)
         margin_k + s_k ≥ m_min,  s_k ≥ 0                  (pull-in margin, soft)
         [σ_min,k + s'_k ≥ 0]                              (optional: no wrinkling, soft; kPa)

y is the peak [mm], r_k the reference at t + (k+1) h: the controller sees
the reference ahead (preview). The decision variables are the squared
fields a = (E / E_ref)², E_ref = 10 MV/m: the law depends on E² only, so
∂y/∂E = 0 at E = 0 and a Gauss-Newton step linearised at zero field would
see no gain, while y is smooth and nearly linear in a. r_a prices a, the
electrostatic energy density, and decides between the two fields (one
output, two inputs: without it the plan is not unique). margin_k is the
Rayleigh quotient of the model's scaled stiffness at the estimate's softest
mode (its value and gradient at first order, SampledModel.rayleigh), the
stress the model's: both from the estimate, nothing read from the plant.
The soft constraints keep every QP feasible, so an unreachable reference
saturates the fields instead of failing.

Each sample makes one Gauss-Newton SQP step from the shifted previous plan
(Diehl's real-time iteration), in two phases, its QP's Hessian JᵀJ + ρ I
(Tuning.damping = ρ, Levenberg-Marquardt: the step's size priced, the
fixed point unchanged; 0 for the peak controller):

- prepare (before the measurement): the residuals, constraints and their
  sparse Jacobians at the shifted plan and the predicted estimate θ⁻, and
  the condensing: the linearised steps J_s δs + J_u δu + J_θ Δθ = −g give
  δs = S₀ + S δu + T Δθ (one sparse LU of J_s), which leaves a dense QP in
  the inputs and slacks only (3N unknowns whatever the rung), Hessian
  (J_F,u + J_F,s S)ᵀ(…), with its gradient and constraints affine in Δθ
  and in the reference (exactly in x_0, which enters the first step
  linearly; to first order in p);
- feedback (measurement in, fields out): Δθ = θ⁺ − θ⁻ from the estimator,
  the QP's vectors updated by two matrix-vector products, one QP solve by
  the dual active-set solver DAQP, called through its own interface
  (CasADi's conic plugins, qpOASES say, through Tuning.qp_solver).

The same problem serves the shape controller (shape_model.py): its model has every zone's fields
as inputs (n_fields), the shape as its tracked outputs (n_y, each scaled by output_scale in the
cost), three disturbance parameters in θ (n_d) and no algebraic states; the peak controller's
model has 2, 1 and 1.

A QP that fails, or a step that is not finite, keeps the last accepted
plan, shifted by a sample (the controller says so). `converge` iterates
the full SQP to convergence instead: the fully converged NMPC, the yardstick
for the real-time iteration.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import casadi as ca
import daqp
import numpy as np

from contractile.control.model import Buffered, SampledModel

FIELD_REF_MV = 10.0  # E_ref: a = (E / E_ref)²
ROUND_OFF = 1e-12  # E = E_ref √(a + ε): finite dE/da at a = 0, and E² = E_ref² a to 1e-10 (MV/m)²


@dataclass
class Tuning:
    """The controller's weights, limits and noise levels; fields in MV/m, peak in mm."""

    horizon: int = 10  # samples
    matrix_max_MV: float = 10.0
    fiber_max_MV: float = 15.0
    margin_min: float = 5.0  # the controller model's pull-in margin at its estimate kept above this (soft)
    no_wrinkling: bool = False  # also keep the model's smallest principal stress >= 0 (soft)
    tracking: float = 1.0 / 0.01**2  # per mm²: a 0.01 mm error costs 1
    move: float = 1e-1  # per unit of a = (E / 10 MV/m)², squared
    effort: float = 1e-1  # per unit of a, linear
    slack: float = 1e4
    damping: float = 0.0  # Levenberg-Marquardt: the price of a Gauss-Newton step's size, per unit of a (or slack), squared
    qp_solver: str = "daqp"  # DAQP called directly; another name: that casadi.conic plugin
    jit: bool = False  # compile the residuals and Jacobians to C (CasADi jit, the system C compiler)
    # the estimator (estimator.py): standard deviations
    peak_noise_mm: float = 0.001  # of the peak measurement
    pressure_walk_Pa: float = 2.0  # of the unknown pressure's change per sample
    pressure_prior_Pa: float = 10.0  # of the pressure at the start, about the scene's
    state_walk: float = 1e-4  # of the viscous states' model error per sample
    volume_noise_mm3: float | None = None  # of the volume measurement [mm³]; None: the volume is not measured
    volume_walk_mm3: float = 1.0  # of the change per sample of the model's volume offset
    volume_prior_mm3: float = 20.0  # of that offset at the start
    # the shape controller's estimator (shape_estimator.py): the position [mm] and slope sensors' noise,
    # the walks and priors of their offsets
    position_noise_mm: float = 0.005
    slope_noise: float = 0.0005
    position_walk_mm: float = 0.005
    slope_walk: float = 0.0005
    position_prior_mm: float = 0.2
    slope_prior: float = 0.02
    delay_samples: int = 0  # 1: the fields computed at t_k are applied from t_k+1 (one sample of computation delay)
    max_fallbacks: int = 5  # consecutive failed QPs after which the controller reports the plant lost
    converged: bool = False  # iterate the SQP to convergence at every sample (the yardstick; not real time)

    def __post_init__(self):
        if self.horizon < 1 + self.delay_samples:
            raise ValueError(f"the horizon must be >= {1 + self.delay_samples} samples, got {self.horizon}")
        if self.delay_samples not in (0, 1):
            raise ValueError(f"delay_samples must be 0 or 1, got {self.delay_samples!r}")
        for name in ("matrix_max_MV", "fiber_max_MV"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 MV/m, got {getattr(self, name)!r}")
        for name in ("peak_noise_mm", "pressure_walk_Pa", "pressure_prior_Pa", "state_walk", "volume_walk_mm3",
                     "volume_prior_mm3", "position_noise_mm", "slope_noise", "position_walk_mm", "slope_walk",
                     "position_prior_mm", "slope_prior"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.volume_noise_mm3 is not None and not self.volume_noise_mm3 > 0:
            raise ValueError(f"volume_noise_mm3 must be > 0 (or None: no volume measured), got {self.volume_noise_mm3!r}")
        if not self.damping >= 0:
            raise ValueError(f"damping must be >= 0 (0: a full Gauss-Newton step), got {self.damping!r}")
        if self.max_fallbacks < 1:
            raise ValueError(f"max_fallbacks must be >= 1, got {self.max_fallbacks}")

    @property
    def field_max(self) -> np.ndarray:
        return np.array([self.matrix_max_MV, self.fiber_max_MV])


def squared(fields_MV) -> np.ndarray:
    return (np.asarray(fields_MV, dtype=float) / FIELD_REF_MV) ** 2


def fields_of(a) -> np.ndarray:
    return FIELD_REF_MV * np.sqrt(np.maximum(np.asarray(a, dtype=float), 0.0))


class DaqpQP:
    """min ½ uᵀHu + gᵀu s.t. lbx ≤ u ≤ ubx, lba ≤ A u ≤ uba by DAQP's own Python interface, called as a
    casadi.conic Function is: CasADi's wrapper costs more per call than DAQP's solve at this size
    (docs/control.md). Infinite bounds are DAQP's 1e30."""

    INF = 1e30

    def __init__(self):
        self._success = False

    def __call__(self, h, g, a, lbx, ubx, lba, uba, lam_x0=None, lam_a0=None) -> dict:
        n = len(g)
        upper = np.minimum(np.r_[ubx, uba], self.INF)
        lower = np.maximum(np.r_[lbx, lba], -self.INF)
        x, _, flag, info = daqp.solve(h, g, a, upper, lower, np.zeros(len(upper), dtype=ctypes.c_int))
        self._success = flag in (1, 2)  # optimal, or optimal within DAQP's soft tolerance
        return {"x": x, "lam_x": info["lam"][:n], "lam_a": info["lam"][n:]}

    def stats(self) -> dict:
        return {"success": self._success}


@dataclass
class Plan:
    w: np.ndarray  # all decision variables, stage by stage: a (2), x+, ζ+, slacks
    lam_x: np.ndarray | None = None  # the condensed QP's multipliers, for its warm start
    lam_a: np.ndarray | None = None


@dataclass
class Prepared:
    """The condensed QP at a plan and an estimate θ: its vectors affine in Δθ and in the reference."""

    guess: Plan
    theta: np.ndarray
    ref: np.ndarray
    a_prev: np.ndarray
    mode: np.ndarray
    qp: dict  # h, g, a, c, S0, S, T, G_theta, C_theta, G_ref
    finite: bool


class RTIController:
    def __init__(self, sampled: SampledModel, tuning: Tuning | None = None):
        self.sampled, self.tuning = sampled, tuning or Tuning()
        self._build()
        self.plan: Plan | None = None
        self.prepared: Prepared | None = None

    # -- the problem ------------------------------------------------------------------------------------
    def _build(self):
        s, t = self.sampled, self.tuning
        N, nx, nz, nu, ny = t.horizon, s.n_x, s.n_z, s.n_fields, s.n_y
        soft = 2 if t.no_wrinkling else 1
        self.stage = nu + nx + nz + soft
        w = ca.MX.sym("w", N * self.stage)
        theta, ref = ca.MX.sym("theta", nx + s.n_d), ca.MX.sym("r", N * ny)
        a_prev, v = ca.MX.sym("a_prev", nu), ca.MX.sym("v", nz)
        x0, pressure = theta[:nx], theta[nx:]
        weight = np.sqrt(t.tracking) / np.asarray(s.output_scale, dtype=float)
        residuals, linear, dynamics, inequalities = [], [], [], []
        x, last = x0, a_prev
        for k in range(N):
            block = w[k * self.stage:(k + 1) * self.stage]
            a, xn, zeta, slacks = block[:nu], block[nu:nu + nx], block[nu + nx:nu + nx + nz], block[nu + nx + nz:]
            E = FIELD_REF_MV * ca.sqrt(a + ROUND_OFF)
            dynamics.append(s.step_residual(x, xn, zeta, E, pressure))
            inequalities.append(s.rayleigh(xn, zeta, E, pressure, v) + slacks[0])
            if t.no_wrinkling:
                inequalities.append(s.stress_kPa(xn, zeta, E, pressure) + slacks[1])
            residuals += [weight * (s.tracked(xn, zeta, E, pressure) - ref[k * ny:(k + 1) * ny]),
                          np.sqrt(t.move) * (a - last), np.sqrt(t.slack) * slacks]
            linear.append(np.concatenate([t.effort * np.ones(nu), t.slack * np.ones(soft)]))
            x, last = xn, a
        F, g, c = ca.vertcat(*residuals), ca.vertcat(*dynamics), ca.vertcat(*inequalities)
        is_state = np.tile(np.r_[np.zeros(nu, bool), np.ones(nx + nz, bool), np.zeros(soft, bool)], N)
        self._states, self._inputs = np.flatnonzero(is_state), np.flatnonzero(~is_state)
        states, inputs = [int(i) for i in self._states], [int(i) for i in self._inputs]
        n_u = len(inputs)
        # the residuals, constraints and Jacobians as SX (expanded: several times faster to evaluate than MX)
        args = [w, theta, ref, a_prev, v]
        linearised = ca.Function("rti_linearised", args, [
            F, ca.jacobian(F, w), g, ca.jacobian(g, w), c, ca.jacobian(c, w),
            ca.jacobian(F, theta), ca.jacobian(g, theta), ca.jacobian(c, theta), ca.jacobian(F, ref)])
        if s.expandable:  # a B-spline (shape_model.py) has no SX form: its model stays MX
            linearised = linearised.expand()
        if t.jit and s.expandable:  # compiled to C with the system compiler (CasADi's jit): measured in benchmarks/control.py
            linearised = ca.Function("rti_linearised_c", linearised.sx_in(), linearised.call(linearised.sx_in()),
                                     {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}})
        F, JF, g, Jg, c, Jc, JF_t, Jg_t, Jc_t, JF_r = linearised(*args)
        # condensing: δs = S0 + S δu + T Δθ from J_s δs + J_u δu + J_θ Δθ = −g (one sparse LU, csparse)
        solved = -ca.solve(Jg[:, states], ca.horzcat(g, Jg[:, inputs], Jg_t), "csparse")
        S0, S, T = solved[:, 0], solved[:, 1:1 + n_u], solved[:, 1 + n_u:]
        JF_s, Jc_s = JF[:, states], Jc[:, states]
        Ju = JF[:, inputs] + ca.mtimes(JF_s, S)
        linear = ca.DM(np.concatenate(linear))
        outputs = {
            "h": ca.mtimes(Ju.T, Ju) + (1e-9 + t.damping) * ca.DM.eye(n_u),
            "g": ca.mtimes(Ju.T, F + ca.mtimes(JF_s, S0)) + linear,
            "a": Jc[:, inputs] + ca.mtimes(Jc_s, S), "c": c + ca.mtimes(Jc_s, S0), "S0": S0, "S": S, "T": T,
            "G_theta": ca.mtimes(Ju.T, JF_t + ca.mtimes(JF_s, T)), "C_theta": Jc_t + ca.mtimes(Jc_s, T),
            "G_ref": ca.mtimes(Ju.T, JF_r)}
        self._condense = Buffered(ca.Function("rti_condensed", args, [ca.densify(e) for e in outputs.values()],
                                              ["w", "theta", "ref", "a_prev", "v"], list(outputs)))
        self._lb_in = np.tile(np.r_[[t.margin_min], [0.0] * (soft - 1)], N)
        self._lbu = np.tile(np.zeros(nu + soft), N)
        self._ubu = np.tile(np.r_[squared(self.field_max), np.full(soft, np.inf)], N)
        if t.qp_solver == "daqp":
            self.qp = DaqpQP()
        else:
            self.qp = ca.conic("rti_qp", t.qp_solver, {"h": ca.Sparsity.dense(n_u, n_u),
                                                       "a": ca.Sparsity.dense(N * soft, n_u)}, self._qp_options())

    @property
    def field_max(self) -> np.ndarray:
        """Each input's bound [MV/m]: Tuning's (matrix, fiber) for every pair of inputs (per zone)."""
        return np.tile(self.tuning.field_max, self.sampled.n_fields // 2)

    def _qp_options(self) -> dict:
        if self.tuning.qp_solver == "qpoases":
            return {"printLevel": "none", "error_on_fail": False}
        return {"error_on_fail": False}

    # -- the plan ---------------------------------------------------------------------------------------
    def start(self, x, zeta, fields_MV):
        """The first plan: the estimate and the fields held over the horizon."""
        a = squared(fields_MV)
        stage = np.concatenate([a, x, zeta, np.zeros(self.stage - len(a) - len(x) - len(zeta))])
        self.plan = Plan(np.tile(stage, self.tuning.horizon))

    def shifted(self, plan: Plan) -> Plan:
        """The plan moved one sample on, its last stage repeated."""
        w = plan.w.reshape(self.tuning.horizon, self.stage)
        return Plan(np.vstack([w[1:], w[-1:]]).ravel(), plan.lam_x, plan.lam_a)

    def first_state(self, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
        """The plan's state (x, ζ) at the end of its first sample."""
        nu, nx = self.sampled.n_fields, self.sampled.n_x
        return plan.w[nu:nu + nx], plan.w[nu + nx:nu + nx + self.sampled.n_z]

    def fields(self, plan: Plan, stage: int = 0) -> np.ndarray:
        """The plan's fields [MV/m] over its sample `stage`."""
        return fields_of(plan.w[stage * self.stage:stage * self.stage + self.sampled.n_fields])

    # -- one sample --------------------------------------------------------------------------------------
    def _linearise(self, guess: Plan, theta, ref, a_prev, mode) -> Prepared:
        try:
            qp = dict(zip(self._condense.function.name_out(), self._condense(guess.w, theta, ref, a_prev, mode)))
        except RuntimeError:  # CasADi refused an evaluation (a model value out of its domain)
            qp = {}
        for key in ("g", "c", "S0"):
            if key in qp:
                qp[key] = qp[key].ravel()
        finite = bool(qp) and all(np.all(np.isfinite(v)) for v in qp.values())  # a singular J_s gives inf or NaN
        return Prepared(guess, np.asarray(theta, dtype=float), np.asarray(ref, dtype=float), a_prev, mode, qp, finite)

    def prepare(self, theta, mode, ref_guess, fields_before_MV):
        """The preparation phase: linearise and condense at the shifted plan, the predicted estimate θ⁻
        (x, p), the softest mode there and a guess of the reference ahead (the last one, shifted)."""
        self.prepared = self._linearise(self.shifted(self.plan), theta, ref_guess, squared(fields_before_MV), mode)

    def _qp_step(self, prepared: Prepared, dtheta, ref, committed_MV) -> tuple[Plan | None, np.ndarray | None]:
        """One QP from `prepared` at θ + dθ and `ref`: the new plan and the input step (None: failed)."""
        if not prepared.finite:
            return None, None
        q, guess = prepared.qp, prepared.guess
        grad = q["g"] + q["G_theta"] @ dtheta + q["G_ref"] @ (ref - prepared.ref)
        c = q["c"] + q["C_theta"] @ dtheta
        wu = guess.w[self._inputs]
        lbx, ubx = self._lbu - wu, self._ubu - wu
        if committed_MV is not None:  # the first sample's fields are already on their way to the plant
            nu = self.sampled.n_fields
            lbx[:nu] = ubx[:nu] = squared(committed_MV) - wu[:nu]
        warm = {} if guess.lam_x is None else {"lam_x0": guess.lam_x, "lam_a0": guess.lam_a}
        sol = self.qp(h=q["h"], g=grad, a=q["a"], lbx=lbx, ubx=ubx, lba=self._lb_in - c, uba=np.full(len(c), np.inf), **warm)
        du = np.array(sol["x"]).ravel()
        if not (self.qp.stats()["success"] and np.all(np.isfinite(du))):
            return None, None
        w = guess.w.copy()
        w[self._inputs] = np.clip(wu + du, self._lbu, self._ubu)
        w[self._states] += q["S0"] + q["T"] @ dtheta + q["S"] @ du
        return Plan(w, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_a"]).ravel()), du

    def feedback(self, dtheta, ref, committed_MV=None) -> tuple[np.ndarray, bool]:
        """The feedback phase: the prepared QP at θ⁻ + dθ and the reference ahead `ref`; (fields [MV/m]
        for the first free sample, accepted). Not accepted: the shifted last plan's fields."""
        if self.prepared is None:
            raise RuntimeError("prepare() the controller before its feedback")
        plan, _ = self._qp_step(self.prepared, dtheta, ref, committed_MV)
        self.plan = plan if plan is not None else self.prepared.guess
        self.prepared = None
        return self.fields(self.plan, 0 if committed_MV is None else 1), plan is not None

    def converge(self, theta, ref, a_prev, mode, committed_MV=None, tolerance: float = 1e-8,
                 max_iterations: int = 50) -> tuple[np.ndarray, int]:
        """Gauss-Newton SQP steps from the current plan until the input step is below `tolerance`
        (in a): the fully converged NMPC at θ. (fields, iterations); raises if it does not converge."""
        for iteration in range(1, max_iterations + 1):
            prepared = self._linearise(self.plan, theta, ref, a_prev, mode)
            plan, du = self._qp_step(prepared, np.zeros(len(theta)), ref, committed_MV)
            if plan is None:
                raise RuntimeError(f"the converged NMPC's QP failed at iteration {iteration}")
            self.plan = plan
            if np.max(np.abs(du)) < tolerance:
                return self.fields(self.plan, 0 if committed_MV is None else 1), iteration
        raise RuntimeError(f"the converged NMPC did not converge in {max_iterations} iterations "
                           f"(last input step {np.max(np.abs(du)):.2e})")
