"""NMPC of the peak deflection with both fields, by real-time iteration.

The optimal control problem over N samples of h (multiple shooting: the
sampled model's backward-Euler steps are equality constraints, states and
inputs all decision variables):

    min  Σ_k  q (ŷ_k + d − r_k)² + r_Δ |a_k − a_{k−1}|² + r_a Σ a_k + w_s (s_k² + s_k)
    s.t. x_{k+1}, ζ_{k+1} = one backward-Euler sample of (x_k, E_k)
         0 ≤ a_k ≤ (E_max / E_ref)²                        (field limits)
         margin_k + s_k ≥ m_min,  s_k ≥ 0                  (pull-in margin, soft)
         [σ_min,k + Δσ + s'_k ≥ 0]                         (optional: no wrinkling, soft; kPa)

y is the peak [mm], d the output disturbance (measured minus modelled
peak, constant over the horizon: offset-free tracking). The decision
variables are the squared fields a = (E / E_ref)², E_ref = 10 MV/m: the law
depends on E² only, so ∂y/∂E = 0 at E = 0 and a Gauss-Newton step
linearised at zero field would see no gain, while y is smooth and nearly
linear in a. r_a prices a, the electrostatic energy density, and decides
between the two fields (one output, two inputs: without it the plan is not
unique). margin_k is the Rayleigh quotient of the scaled stiffness at the
estimate's softest mode (the margin's value and gradient at first order,
SampledModel.rayleigh) plus the measured margin's offset from the model's;
Δσ is the same offset for the smallest principal stress.
The soft constraints keep every QP feasible, so an unreachable reference
saturates the fields instead of failing.

Each sample makes one Gauss-Newton SQP step from the shifted previous plan
(Diehl's real-time iteration). CasADi gives the residuals and constraints
and their sparse Jacobians at the plan; the step is condensed: the
linearised steps J_s δs + J_u δu = −g give the states' step as
δs = S₀ + S δu (one sparse LU of J_s), which leaves a dense QP in the
inputs and slacks only (3N unknowns: 30 for N = 10, whatever the rung),
Hessian (J_F,u + J_F,s S)ᵀ(…), solved by a CasADi conic active-set solver
(DAQP; qpOASES gives the same steps). A QP that fails, or a step that is not
finite, keeps the last accepted plan, shifted by a sample; the loop says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from contractile.control.model import SampledModel

FIELD_REF_MV = 10.0  # E_ref: a = (E / E_ref)²
ROUND_OFF = 1e-12  # E = E_ref √(a + ε): finite dE/da at a = 0, and E² = E_ref² a to 1e-10 (MV/m)²


@dataclass
class Tuning:
    """The NMPC's weights and limits; fields in MV/m, peak in mm."""

    horizon: int = 10  # samples
    matrix_max_MV: float = 10.0
    fiber_max_MV: float = 15.0
    margin_min: float = 5.0  # the pull-in margin kept above this (the FMU's pullin_margin, dimensionless)
    offset_filter: float = 0.05  # the margin's and stress's offsets: filter gain per sample (loop.py; h / 0.05 = 0.4 s)
    no_wrinkling: bool = False  # also keep the smallest principal stress >= 0 (soft)
    tracking: float = 1.0 / 0.01**2  # per mm²: a 0.01 mm error costs 1
    move: float = 1e-1  # per unit of a = (E / 10 MV/m)², squared
    effort: float = 1e-1  # per unit of a, linear
    slack: float = 1e4
    qp_solver: str = "daqp"
    jit: bool = False  # compile the residuals and Jacobians to C (CasADi jit, the system C compiler)

    def __post_init__(self):
        if not 0 < self.offset_filter <= 1:
            raise ValueError(f"offset_filter must lie in (0, 1], got {self.offset_filter!r}")
        if self.horizon < 1:
            raise ValueError(f"the horizon must be >= 1 sample, got {self.horizon}")
        for name in ("matrix_max_MV", "fiber_max_MV"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 MV/m, got {getattr(self, name)!r}")

    @property
    def field_max(self) -> np.ndarray:
        return np.array([self.matrix_max_MV, self.fiber_max_MV])


def squared(fields_MV) -> np.ndarray:
    return (np.asarray(fields_MV, dtype=float) / FIELD_REF_MV) ** 2


def fields_of(a) -> np.ndarray:
    return FIELD_REF_MV * np.sqrt(np.maximum(np.asarray(a, dtype=float), 0.0))


@dataclass
class Plan:
    w: np.ndarray  # all decision variables, stage by stage: a (2), x+, ζ+, slacks
    lam_x: np.ndarray | None = None  # the condensed QP's multipliers, for its warm start
    lam_a: np.ndarray | None = None


@dataclass
class RTIController:
    sampled: SampledModel
    tuning: Tuning = field(default_factory=Tuning)

    def __post_init__(self):
        self._build()
        self.plan: Plan | None = None

    # -- the problem ------------------------------------------------------------------------------------
    def _build(self):
        s, t = self.sampled, self.tuning
        N, nx, nz = t.horizon, s.n_x, s.n_z
        soft = 2 if t.no_wrinkling else 1
        self.stage = 2 + nx + nz + soft
        w = ca.MX.sym("w", N * self.stage)
        x0, pressure, ref = ca.MX.sym("x0", nx), ca.MX.sym("p"), ca.MX.sym("r", N)
        d, a_prev, m_off, v = ca.MX.sym("d"), ca.MX.sym("a_prev", 2), ca.MX.sym("m_off"), ca.MX.sym("v", nz)
        s_off = ca.MX.sym("s_off")
        P = ca.vertcat(x0, pressure, ref, d, a_prev, m_off, v, s_off)
        residuals, linear, dynamics, inequalities = [], [], [], []
        x, last = x0, a_prev
        for k in range(N):
            block = w[k * self.stage:(k + 1) * self.stage]
            a, xn, zeta, slacks = block[:2], block[2:2 + nx], block[2 + nx:2 + nx + nz], block[2 + nx + nz:]
            E = FIELD_REF_MV * ca.sqrt(a + ROUND_OFF)
            dynamics.append(s.step_residual(x, xn, zeta, E, pressure))
            inequalities.append(s.rayleigh(xn, zeta, E, pressure, v) + m_off + slacks[0])
            if t.no_wrinkling:
                inequalities.append(s.stress_kPa(xn, zeta, E, pressure) + s_off + slacks[1])
            residuals += [np.sqrt(t.tracking) * (s.peak_mm(xn, zeta, E, pressure) + d - ref[k]),
                          np.sqrt(t.move) * (a - last), np.sqrt(t.slack) * slacks]
            linear.append(np.concatenate([t.effort * np.ones(2), t.slack * np.ones(soft)]))
            x, last = xn, a
        F, g, c = ca.vertcat(*residuals), ca.vertcat(*dynamics), ca.vertcat(*inequalities)
        is_state = np.tile(np.r_[np.zeros(2, bool), np.ones(nx + nz, bool), np.zeros(soft, bool)], N)
        self._states, self._inputs = np.flatnonzero(is_state), np.flatnonzero(~is_state)
        states, inputs = [int(i) for i in self._states], [int(i) for i in self._inputs]
        # the residuals, constraints and Jacobians as SX (expanded: several times faster to evaluate than MX)
        linearised = ca.Function("rti_linearised", [w, P], [F, ca.jacobian(F, w), g, ca.jacobian(g, w), c,
                                                            ca.jacobian(c, w)]).expand()
        if t.jit:  # compiled to C with the system compiler (CasADi's jit): measured in benchmarks/control.py
            linearised = ca.Function("rti_linearised_c", linearised.sx_in(), linearised.call(linearised.sx_in()),
                                     {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}})
        F, JF, g, Jg, c, Jc = linearised(w, P)
        # condensing, inside the one Function: δs = S₀ + S δu from J_s δs + J_u δu = −g (sparse LU, csparse)
        S0 = -ca.solve(Jg[:, states], g, "csparse")
        S = -ca.solve(Jg[:, states], Jg[:, inputs], "csparse")
        Ju = JF[:, inputs] + ca.mtimes(JF[:, states], S)
        r = F + ca.mtimes(JF[:, states], S0)
        linear = ca.DM(np.concatenate(linear))
        self._condense = ca.Function("rti_condensed", [w, P], [
            ca.densify(ca.mtimes(Ju.T, Ju)) + 1e-9 * ca.DM.eye(len(inputs)), ca.densify(ca.mtimes(Ju.T, r) + linear),
            ca.densify(Jc[:, inputs] + ca.mtimes(Jc[:, states], S)), ca.densify(c + ca.mtimes(Jc[:, states], S0)),
            ca.densify(S0), ca.densify(S)], ["w", "p"], ["h", "g", "a", "c", "S0", "S"])
        self._lb_in = np.tile(np.r_[[t.margin_min], [0.0] * (soft - 1)], N)
        self._lbu = np.tile(np.r_[0.0, 0.0, np.zeros(soft)], N)
        self._ubu = np.tile(np.r_[squared(t.field_max), np.full(soft, np.inf)], N)
        n_u = len(inputs)
        self.qp = ca.conic("rti_qp", t.qp_solver, {"h": ca.Sparsity.dense(n_u, n_u), "a": ca.Sparsity.dense(N * soft, n_u)},
                           self._qp_options())

    def _qp_options(self) -> dict:
        if self.tuning.qp_solver == "qpoases":
            return {"printLevel": "none", "error_on_fail": False}
        return {"error_on_fail": False}

    # -- one sample --------------------------------------------------------------------------------------
    def start(self, x, zeta, fields_MV):
        """The first plan: the estimate and the fields held over the horizon."""
        stage = np.concatenate([squared(fields_MV), x, zeta, np.zeros(self.stage - 2 - len(x) - len(zeta))])
        self.plan = Plan(np.tile(stage, self.tuning.horizon))

    def shifted(self, plan: Plan) -> Plan:
        """The plan moved one sample on, its last stage repeated."""
        w = plan.w.reshape(self.tuning.horizon, self.stage)
        return Plan(np.vstack([w[1:], w[-1:]]).ravel(), plan.lam_x, plan.lam_a)

    @staticmethod
    def first_fields(plan: Plan) -> np.ndarray:
        """The plan's first fields [MV/m]."""
        return fields_of(plan.w[:2])

    def solve(self, x, ref, d, fields_before_MV, margin_offset, mode, pressure_Pa,
              stress_offset_kPa: float = 0.0) -> tuple[np.ndarray, bool, float]:
        """One real-time iteration from the shifted plan: (fields to apply [MV/m], accepted, seconds).
        The offsets are the plant's measured margin and smallest stress minus the model's."""
        start = time.perf_counter()
        guess = self.shifted(self.plan)
        P = np.concatenate([x, [pressure_Pa], ref, [d], squared(fields_before_MV), [margin_offset], mode,
                            [stress_offset_kPa]])
        step = None
        try:
            qp = {k: np.array(v) for k, v in self._condense(w=guess.w, p=P).items()}
        except RuntimeError:  # CasADi refused an evaluation (a model value out of its domain)
            qp = {"c": np.array([np.nan]), "S0": np.array([np.nan]), "S": None}
        S0, S, qp["c"] = qp.pop("S0").ravel(), qp.pop("S"), qp["c"].ravel()
        if all(np.all(np.isfinite(v)) for v in qp.values()):  # a singular step Jacobian gives inf or NaN
            wu = guess.w[self._inputs]
            warm = {} if guess.lam_x is None else {"lam_x0": guess.lam_x, "lam_a0": guess.lam_a}
            sol = self.qp(h=qp["h"], g=qp["g"], a=qp["a"], lbx=self._lbu - wu, ubx=self._ubu - wu,
                          lba=self._lb_in - qp["c"], uba=np.full(len(qp["c"]), np.inf), **warm)
            du = np.array(sol["x"]).ravel()
            if self.qp.stats()["success"] and np.all(np.isfinite(du)):
                step = np.empty_like(guess.w)
                step[self._inputs], step[self._states] = du, S0 + S @ du
        if step is not None:
            w = guess.w + step
            w[self._inputs] = np.clip(w[self._inputs], self._lbu, self._ubu)
            self.plan = Plan(w, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_a"]).ravel())
        else:
            self.plan = guess  # the last accepted plan, one sample on
        return self.first_fields(self.plan), step is not None, time.perf_counter() - start
