"""NMPC of the peak deflection with both fields, by real-time iteration.

The optimal control problem over N samples of h (multiple shooting, the
sampled model's backward-Euler steps as equality constraints, states and
inputs all decision variables):

    min  Σ_k  q (ŷ_k + d − r_k)² + r_Δ |a_k − a_{k−1}|² + r_a Σ a_k + w_s s_k² + w_s s_k
    s.t. x_{k+1}, ζ_{k+1} = one backward-Euler sample of (x_k, E_k)
         0 ≤ a_k ≤ (E_max / E_ref)²                        (field limits)
         margin_k + s_k ≥ m_min,  s_k ≥ 0                  (pull-in margin, soft)
         [σ_min,k + s'_k ≥ 0]                              (optional: no wrinkling, soft)

y is the peak [mm], d the output disturbance (measured minus modelled
peak, constant over the horizon: offset-free tracking). The decision
variables are the squared fields a = (E / E_ref)², E_ref = 10 MV/m: the law
depends on E² only, so ∂y/∂E = 0 at E = 0 and a Gauss-Newton step
linearised at zero field would see no gain, while y is smooth and nearly
linear in a. r_a prices a, the electrostatic energy density, and decides
between the two fields (one output, two inputs: without it the plan is not
unique). margin_k is the Rayleigh
quotient of the scaled stiffness at the estimate's softest mode (its value
and gradient at first order, SampledModel.rayleigh) plus the measured
margin's offset from the model's; the soft constraints keep every QP
feasible, so an unreachable reference saturates instead of failing.

Each sample makes one Gauss-Newton SQP step from the shifted previous
plan (Diehl's real-time iteration): the QP's Hessian is JᵀJ of the
residuals above, its constraints the linearised steps, solved by a CasADi
conic solver (qrqp, a sparse active-set method). A QP that fails, or a
step that is not finite, keeps the last accepted plan, shifted by a
sample; `RTIController.fallbacks` counts them and the loop says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from contractile.reduced.control.model import SampledModel


@dataclass
class Tuning:
    """The NMPC's weights and limits; fields in MV/m, peak in mm."""

    horizon: int = 10  # samples
    matrix_max_MV: float = 10.0
    fiber_max_MV: float = 15.0
    margin_min: float = 5.0  # the pull-in margin kept above this (the FMU's pullin_margin, dimensionless)
    no_wrinkling: bool = False  # also keep the smallest principal stress >= 0 (soft)
    tracking: float = 1.0 / 0.01**2  # per mm²: a 0.01 mm error costs 1
    move: float = 1e-1  # per unit of a = (E / 10 MV/m)², squared
    effort: float = 1e-1  # per unit of a, linear
    slack: float = 1e4
    qp_solver: str = "osqp"  # qrqp (active set) hits its iteration limit on the membrane; osqp, warm started, does not

    def __post_init__(self):
        if self.horizon < 1:
            raise ValueError(f"the horizon must be >= 1 sample, got {self.horizon}")
        for name in ("matrix_max_MV", "fiber_max_MV"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 MV/m, got {getattr(self, name)!r}")

    @property
    def field_max(self) -> np.ndarray:
        return np.array([self.matrix_max_MV, self.fiber_max_MV])


FIELD_REF_MV = 10.0  # E_ref: a = (E / E_ref)²
ROUND_OFF = 1e-12  # E = E_ref √(a + ε): finite dE/da at a = 0, and E² = E_ref² a to 1e-10 (MV/m)²


def squared(fields_MV) -> np.ndarray:
    return (np.asarray(fields_MV, dtype=float) / FIELD_REF_MV) ** 2


def fields_of(a) -> np.ndarray:
    return FIELD_REF_MV * np.sqrt(np.maximum(np.asarray(a, dtype=float), 0.0))


@dataclass
class Plan:
    w: np.ndarray  # all decision variables, stage by stage
    lam_x: np.ndarray | None = None
    lam_a: np.ndarray | None = None


@dataclass
class RTIController:
    sampled: SampledModel
    tuning: Tuning = field(default_factory=Tuning)

    def __post_init__(self):
        self._build()
        self.plan: Plan | None = None
        self.fallbacks = 0

    # -- the problem ------------------------------------------------------------------------------------
    def _build(self):
        s, t = self.sampled, self.tuning
        N, nx, nz = t.horizon, s.n_x, s.n_z
        soft = 2 if t.no_wrinkling else 1
        self.stage = 2 + nx + nz + soft  # u, x+, ζ+, slacks
        w = ca.MX.sym("w", N * self.stage)
        x0, pressure, ref = ca.MX.sym("x0", nx), ca.MX.sym("p"), ca.MX.sym("r", N)
        d, u_prev, m_off, v = ca.MX.sym("d"), ca.MX.sym("u_prev", 2), ca.MX.sym("m_off"), ca.MX.sym("v", nz)
        P = ca.vertcat(x0, pressure, ref, d, u_prev, m_off, v)
        residuals, linear, g = [], [], []
        x, last = x0, u_prev
        for k in range(N):
            block = w[k * self.stage:(k + 1) * self.stage]
            a, xn, zeta, slacks = block[:2], block[2:2 + nx], block[2 + nx:2 + nx + nz], block[2 + nx + nz:]
            u = FIELD_REF_MV * ca.sqrt(a + ROUND_OFF)
            g.append(s.step_residual(x, xn, zeta, u, pressure))
            g.append(s.rayleigh(xn, zeta, u, pressure, v) + m_off + slacks[0])
            if t.no_wrinkling:
                g.append(s.stress_kPa(xn, zeta, u, pressure) + slacks[1])
            residuals += [np.sqrt(t.tracking) * (s.peak_mm(xn, zeta, u, pressure) + d - ref[k]),
                          np.sqrt(t.move) * (a - last), np.sqrt(t.slack) * slacks]
            linear.append(ca.vertcat(t.effort * ca.DM.ones(2), ca.DM.zeros(nx + nz), t.slack * ca.DM.ones(soft)))
            x, last = xn, a
        F, g = ca.vertcat(*residuals), ca.vertcat(*g)
        J, A = ca.jacobian(F, w), ca.jacobian(g, w)
        H = ca.mtimes(J.T, J) + 1e-9 * ca.DM.eye(w.numel())
        q = ca.mtimes(J.T, F) + ca.vertcat(*linear)
        self._qp_data = ca.Function("rti_qp_data", [w, P], [H, q, A, g, ca.sumsqr(F)])
        self.qp = ca.conic("rti_qp", t.qp_solver, {"h": H.sparsity(), "a": A.sparsity()}, self._qp_options())
        row_lb = [np.zeros(nx + nz), [t.margin_min]] + ([[0.0]] if t.no_wrinkling else [])
        self._lbg = np.tile(np.concatenate(row_lb), N)
        self._ubg = np.tile(np.concatenate([np.zeros(nx + nz), [np.inf] * soft]), N)
        lbw = np.concatenate([[0.0, 0.0], -np.inf * np.ones(nx + nz), np.zeros(soft)])
        ubw = np.concatenate([squared(t.field_max), np.inf * np.ones(nx + nz + soft)])
        self._lbw, self._ubw = np.tile(lbw, N), np.tile(ubw, N)

    def _qp_options(self) -> dict:
        if self.tuning.qp_solver == "qrqp":
            return {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False}
        if self.tuning.qp_solver == "osqp":
            return {"osqp": {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8}, "error_on_fail": False}
        return {"error_on_fail": False}

    # -- one sample --------------------------------------------------------------------------------------
    def start(self, x, zeta, fields_MV):
        """The first plan: the estimate and the fields held over the horizon."""
        stage = np.concatenate([squared(fields_MV), x, zeta, np.zeros(self.stage - 2 - len(x) - len(zeta))])
        self.plan = Plan(np.tile(stage, self.tuning.horizon))

    def shifted(self, plan: Plan) -> Plan:
        """The plan moved one sample on, its last stage repeated."""
        w = plan.w.reshape(self.tuning.horizon, self.stage)
        return Plan(np.vstack([w[1:], w[-1:]]).ravel())

    def first_fields(self, plan: Plan) -> np.ndarray:
        """The plan's first fields [MV/m]."""
        return fields_of(plan.w[:2])

    def solve(self, x, ref, d, fields_before_MV, margin_offset, mode, pressure_Pa) -> tuple[np.ndarray, bool, float]:
        """One real-time iteration from the shifted plan: (fields to apply [MV/m], accepted, seconds)."""
        start = time.perf_counter()
        guess = self.shifted(self.plan)
        P = np.concatenate([x, [pressure_Pa], ref, [d], squared(fields_before_MV), [margin_offset], mode])
        H, q, A, g, _ = self._qp_data(guess.w, P)
        g = np.array(g).ravel()
        step, sol = None, None
        if np.all(np.isfinite(g)) and np.all(np.isfinite(np.array(q))):
            warm = {} if self.plan.lam_a is None else {"lam_x0": self.plan.lam_x, "lam_a0": self.plan.lam_a}
            try:
                sol = self.qp(h=H, g=q, a=A, lbx=self._lbw - guess.w, ubx=self._ubw - guess.w, lba=self._lbg - g,
                              uba=self._ubg - g, **warm)
                step = np.array(sol["x"]).ravel()
            except RuntimeError:  # the solver refused the problem (casadi raises on ill-posed data)
                step = None
        accepted = step is not None and self.qp.stats()["success"] and bool(np.all(np.isfinite(step)))
        if accepted:
            w = np.clip(guess.w + step, self._lbw, self._ubw)
            self.plan = Plan(w, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_a"]).ravel())
        else:
            self.fallbacks += 1
            self.plan = guess  # the last accepted plan, one sample on
        return self.first_fields(self.plan), accepted, time.perf_counter() - start
