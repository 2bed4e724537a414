"""Closed-form homogeneous checks of the material law.

Each check computes a number from the law (contractile.law, through the
compiled kernel or CasADi) and the same number by hand, and returns a Check.
`contractile selfcheck` prints them; the tests assert them. A check is an
example and a test at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from contractile.kernels import Kernel
from contractile.law import membrane_energy, solid_point_function, solid_stress_function
from contractile.params import Material
from contractile.viscous import explicit_euler_log_viscous_stretch, update_log_viscous_stretch

E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Check:
    name: str
    value: float
    expected: float
    error: float  # relative unless stated in the name
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error < self.tolerance)


def stresses(material: Material, F, a0, field_mode="true", Em=0.0, Ef=0.0, q=0.0, relaxed=False, N=E_Z) -> dict:
    """S, P, σ (3x3 arrays) [Pa] and Ψ at one homogeneous state."""
    out = solid_stress_function()(np.ravel(F), a0, N, q, Em, Ef, material.law_vector(field_mode, relaxed))
    S, P, sigma = (np.array(o).reshape(3, 3) for o in out[:3])
    return {"S": S, "P": P, "sigma": sigma, "psi": float(out[3])}


def uniaxial_state(material: Material, stretch: float, axis: int, a0, field_mode="true", Em=0.0, Ef=0.0, relaxed=False):
    """F = diag(...) with `stretch` along `axis` and the two lateral normal stresses zero.

    Returns (F, P). The lateral stretches are found by Newton's method on the
    solid law (CasADi rootfinder), starting from the incompressible guess.
    """
    lateral = [i for i in range(3) if i != axis]
    s = ca.SX.sym("s", 2)
    diag = [None, None, None]
    diag[axis] = stretch
    diag[lateral[0]], diag[lateral[1]] = ca.exp(s[0]), ca.exp(s[1])  # log stretches: Newton stays in J > 0
    F = ca.diag(ca.vertcat(*diag))
    p = material.law_vector(field_mode, relaxed)
    P = ca.reshape(solid_stress_function()(ca.reshape(F.T, 9, 1), a0, E_Z, 0.0, Em, Ef, p)[1], 3, 3).T
    residual = ca.vertcat(P[lateral[0], lateral[0]], P[lateral[1], lateral[1]]) / material.mu_Pa
    solve = ca.rootfinder("lateral", "newton", ca.Function("r", [s], [residual]), {"abstol": 1e-14})
    s_val = np.exp(np.array(solve(np.full(2, -0.5 * math.log(stretch)))).ravel())
    F_val = np.diag([stretch if i == axis else s_val[lateral.index(i)] for i in range(3)])
    return F_val, stresses(material, F_val, a0, field_mode, Em, Ef, relaxed=relaxed)["P"]


def equibiaxial_equilibrium_field(material: Material):
    """Ẽ(λ) [V/m] of a free equibiaxial membrane in nominal mode, from ∂Ψ/∂λ = 0.

    Ψ is affine in Ẽ², so ∂Ψ/∂λ = m(λ) + Ẽ² e(λ) = 0 gives Ẽ² = −m/e; both
    coefficients come from the law by automatic differentiation.
    """
    lam, E = ca.SX.sym("lam"), ca.SX.sym("E")
    C2 = ca.diag(ca.vertcat(lam**2, lam**2))
    psi = membrane_energy(C2, ca.DM.zeros(2), 0.0, E, 0.0, material.law_vector("nominal", relaxed=True))
    dpsi = ca.gradient(psi, lam)
    mech = ca.Function("mech", [lam], [ca.substitute(dpsi, E, 0.0)])
    elec = ca.Function("elec", [lam], [ca.substitute(ca.jacobian(dpsi, E) / (2 * E), E, 1.0)])  # coefficient of E²
    return lambda l: math.sqrt(max(-float(mech(l)) / float(elec(l)), 0.0))


def check_pull_in_equibiaxial() -> Check:
    """Free equibiaxial isotropic membrane, nominal mode: Ẽ(λ) has its maximum at
    λ = 4^(1/6), Ẽ sqrt(ε0 ε_mr/μ) = sqrt(3/4 · 4^(-1/3)) = 0.6874 (error: field and stretch)."""
    material = Material(mu_feq_ratio=0.0, mu_fneq_ratio=0.0)
    field = equibiaxial_equilibrium_field(material)
    best = minimize_scalar(lambda l: -field(l), bounds=(1.01, 2.0), method="bounded", options={"xatol": 1e-10})
    normalised = field(best.x) / material.field_scale_V_per_m()
    expected = math.sqrt(0.75 * 4 ** (-1 / 3))
    error = max(abs(normalised - expected) / expected, abs(best.x - 4 ** (1 / 6)) / 4 ** (1 / 6))
    return Check("pull-in field E·sqrt(ε/μ), free equibiaxial membrane (nominal)", normalised, expected, error, 1e-4)


def check_uniaxial_along_fibers(stretch=1.5, fiber_field=12e6) -> Check:
    """Stretch λ along a0 = e_x, lateral faces free, viscous branch at the instant
    (λv = 1): P = μ(λ − λ⁻²) + (μ_feq + μ_fneq) λ(λ² − 1) + ε0 ε_fr Ẽf² λ."""
    material = Material(kappa_ratio=1e6)
    _, P = uniaxial_state(material, stretch, 0, [1.0, 0.0, 0.0], Ef=fiber_field)
    lam = stretch
    mu, mf = material.mu_Pa, material.mu_feq_Pa + material.mu_fneq_Pa
    expected = mu * (lam - lam**-2) + mf * lam * (lam**2 - 1) + material.fiber_active_stress_Pa(fiber_field) * lam
    return Check("uniaxial along fibers: nominal stress P11 [Pa]", P[0, 0], expected, abs(P[0, 0] - expected) / expected, 1e-4)


def check_uniaxial_across_fibers(stretch=1.5, fiber_field=12e6) -> Check:
    """Stretch λ along e_y, fibers along e_x: the fiber stretch s solves
    μ(s − 1/(λ²s³)) + μ_f s(s² − 1) + T0 s = 0 and P22 = μ(λ − 1/(λ³ s²))."""
    material = Material(kappa_ratio=1e6)
    _, P = uniaxial_state(material, stretch, 1, [1.0, 0.0, 0.0], Ef=fiber_field)
    mu, mf, T0 = material.mu_Pa, material.mu_feq_Pa + material.mu_fneq_Pa, material.fiber_active_stress_Pa(fiber_field)
    s = brentq(lambda s: mu * (s - 1 / (stretch**2 * s**3)) + mf * s * (s * s - 1) + T0 * s, 0.2, 1.5, xtol=1e-15)
    expected = mu * (stretch - 1 / (stretch**3 * s**2))
    return Check("uniaxial across fibers: nominal stress P22 [Pa]", P[1, 1], expected, abs(P[1, 1] - expected) / expected, 1e-4)


def random_deformation(rng: np.random.Generator, size: float = 0.3) -> np.ndarray:
    """A random F with det F > 0 (a perturbed identity, rotated)."""
    while True:
        F = np.eye(3) + size * rng.standard_normal((3, 3))
        if np.linalg.det(F) > 0.2:
            Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
            Q *= np.sign(np.linalg.det(Q))
            return Q @ F


def field_stress_changes(material: Material, rng: np.random.Generator, mode: str, samples: int = 20, **field):
    """At `samples` random F and unit a0: (F, a0, σ(field) − σ(0)), the field's share of the stress."""
    for _ in range(samples):
        F, a0 = random_deformation(rng), rng.standard_normal(3)
        a0 /= np.linalg.norm(a0)
        yield F, a0, stresses(material, F, a0, mode, **field)["sigma"] - stresses(material, F, a0, mode)["sigma"]


def check_maxwell_nominal(seed=0, field=8e6) -> Check:
    """nominal mode: σ(Ẽm) − σ(0) = ε0 ε_mr (E⊗E − ½|E|² I), E = F⁻ᵀ Ẽm N, any F."""
    material, rng = Material(), np.random.default_rng(seed)
    worst = 0.0
    for F, a0, d in field_stress_changes(material, rng, "nominal", Em=field):
        E = np.linalg.solve(F.T, field * E_Z)
        expected = material.eps_matrix_F_per_m * (np.outer(E, E) - 0.5 * E @ E * np.eye(3))
        worst = max(worst, np.abs(d - expected).max() / np.abs(expected).max())
    return Check("nominal mode matrix term equals the Maxwell stress (max rel. error)", worst, 0.0, worst, 1e-10)


def check_true_mode_normal_stress(seed=1, field=8e6) -> Check:
    """true mode: σ(|E|) − σ(0) − ε0 ε_mr |E|² n⊗n is a pure pressure, any F."""
    material, rng = Material(), np.random.default_rng(seed)
    worst = 0.0
    for F, a0, d in field_stress_changes(material, rng, "true", Em=field):
        n = np.linalg.solve(F.T, E_Z)
        n /= np.linalg.norm(n)
        scale = material.eps_matrix_F_per_m * field**2
        rest = d - scale * np.outer(n, n)
        worst = max(worst, np.abs(rest - np.trace(rest) / 3 * np.eye(3)).max() / scale)
    return Check("true mode matrix term is ε|E|² n⊗n up to a pressure (max rel. residual)", worst, 0.0, worst, 1e-10)


def check_fiber_active_stress(seed=2, field=12e6) -> Check:
    """σ(Ẽf) − σ(0) = J⁻¹ T0 a⊗a, a = F a0, T0 = ε0 ε_fr Ẽf², any F."""
    material, rng = Material(), np.random.default_rng(seed)
    worst = 0.0
    T0 = material.fiber_active_stress_Pa(field)
    for F, a0, d in field_stress_changes(material, rng, "true", Ef=field):
        a = F @ a0
        expected = T0 * np.outer(a, a) / np.linalg.det(F)
        worst = max(worst, np.abs(d - expected).max() / np.abs(expected).max())
    return Check("fiber term equals J⁻¹ T0 a⊗a (max rel. error)", worst, 0.0, worst, 1e-10)


def check_tangent_finite_differences(seed=3, h=0.4, step=1e-6) -> Check:
    """The consistent tangent A = dP/dF (viscous update included) against central
    differences of F ↦ P(F, q(F)), q(F) the backward-Euler update, both modes."""
    material, rng = Material(), np.random.default_rng(seed)
    kernel = Kernel(solid_point_function())
    worst = 0.0
    for mode in ("true", "nominal"):
        p = material.law_vector(mode)
        for _ in range(5):
            F, a0 = random_deformation(rng, 0.15), rng.standard_normal(3)
            a0 /= np.linalg.norm(a0)
            q_n = 0.1 * rng.standard_normal()

            def P_of(Fv):
                I4 = a0 @ (Fv.T @ Fv) @ a0
                q = update_log_viscous_stretch(np.array([I4]), q_n, h)
                return kernel(Fv.ravel()[None], a0, E_Z, q, h, 6e6, 9e6, p)

            P0, A, _ = P_of(F)
            A = A.reshape(9, 9)
            fd = np.empty((9, 9))
            for j in range(9):
                dF = np.zeros(9)
                dF[j] = step
                fd[:, j] = (P_of(F + dF.reshape(3, 3))[0] - P_of(F - dF.reshape(3, 3))[0]).ravel() / (2 * step)
            worst = max(worst, np.abs(A - fd).max() / np.abs(A).max())
    return Check("AD consistent tangent vs central differences (max rel. error)", worst, 0.0, worst, 1e-6)


def check_kappa_insensitivity(stretch=1.5) -> Check:
    """Uniaxial and equibiaxial states at κ = 10³ μ and 10⁴ μ differ by < 0.2 %."""
    worst = 0.0
    for field_kwargs in ({"Ef": 12e6}, {"Em": 10e6}):
        a = uniaxial_state(Material(kappa_ratio=1e3), stretch, 0, [1.0, 0, 0], **field_kwargs)[1][0, 0]
        b = uniaxial_state(Material(kappa_ratio=1e4), stretch, 0, [1.0, 0, 0], **field_kwargs)[1][0, 0]
        worst = max(worst, abs(a - b) / abs(b))
    return Check("κ = 1e3 μ vs 1e4 μ: relative change of uniaxial stress", worst, 0.0, worst, 2e-3)


def relaxation_time(eta_bar_s=0.25, strain=1e-3, h=1 / 400, steps=1200) -> float:
    """Time for the viscous fiber branch's elastic strain to fall to 1/e with the
    fiber stretch held at 1 + strain, backward Euler with step h η̄ [s]."""
    I4 = (1 + strain) ** 2
    q = np.zeros(steps + 1)
    for n in range(steps):
        q[n + 1] = update_log_viscous_stretch(np.array([I4]), q[n], h)[0]
    elastic = math.log(I4) / 2 - q  # elastic log strain of the branch, decreasing
    t = np.arange(steps + 1) * h * eta_bar_s
    return float(np.interp(elastic[0] / math.e, elastic[::-1], t[::-1]))


def check_relaxation_time() -> Check:
    """Small strain: the branch relaxes with time constant η̄ (docs/theory.md §3)."""
    eta = Material().eta_bar_s
    tau = relaxation_time(eta)
    return Check("viscous branch relaxation time at small strain [s]", tau, eta, abs(tau - eta) / eta, 1e-2)


def check_implicit_stable_large_steps(h=100.0, steps=20) -> dict:
    """Steps of 100 η̄ from a stretched fiber: implicit stays between the start
    and the relaxed state; the paper's explicit Euler blows up."""
    I4 = 1.2**2
    q_imp = q_exp = 0.0
    bounded = True
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(steps):
            q_imp = float(update_log_viscous_stretch(np.array([I4]), q_imp, h)[0])
            bounded &= 0.0 <= q_imp <= math.log(I4) / 2 + 1e-15
            q_exp = float(explicit_euler_log_viscous_stretch(I4, q_exp, h))
    relaxed = math.log(I4) / 2
    return {
        "implicit": Check("implicit update at Δt = 100 η̄: distance to relaxed state", abs(q_imp - relaxed), 0.0,
                          abs(q_imp - relaxed) if bounded else math.inf, 1e-12),
        "explicit_diverges": not (math.isfinite(q_exp) and abs(q_exp - relaxed) < 1.0),
    }


def all_checks() -> list[Check]:
    stability = check_implicit_stable_large_steps()
    explicit = stability["explicit_diverges"]
    return [
        check_pull_in_equibiaxial(),
        check_uniaxial_along_fibers(),
        check_uniaxial_across_fibers(),
        check_maxwell_nominal(),
        check_true_mode_normal_stress(),
        check_fiber_active_stress(),
        check_tangent_finite_differences(),
        check_kappa_insensitivity(),
        check_relaxation_time(),
        stability["implicit"],
        Check("explicit Euler at Δt = 100 η̄ diverges (1 = yes)", float(explicit), 1.0, 0.0 if explicit else 1.0, 0.5),
    ]
