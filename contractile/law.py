"""The material law of docs/theory.md §2–§4, written once in CasADi symbols.

Every model differentiates this energy; none restates it.

    Ψ = μ/2 (Ī1 − 3) + κ/2 (J − 1)² + μ_feq/4 (I4 − 1)² + μ_fneq/4 (I4/λv² − 1)²
        − (ε0 ε_mr/2) Ẽm² J [t ln K + (1 − t) K] + (ε0 ε_fr/2) Ẽf² (I4 − 1)

with Ī1 = J^(-2/3) tr C, I4 = a0·C a0, K = N·C⁻¹N and t = 1 in `true` mode
(|E| held: σ = ε0 ε_mr |E|² n⊗n up to a pressure), t = 0 in `nominal` mode
(Ẽ = V/H held: σ = ε0 ε_mr (E⊗E − ½|E|² I), E = F⁻ᵀẼN).

The viscous internal variable is q = ln λv. Its backward-Euler update
(docs/theory.md §3) is r(q) = q − q_n − (Δt/η̄)/2 · (x − 1) x = 0 with x = I4 e^(−2q);
the consistent tangent adds ∂P/∂q · dq/dF, dq/dF = −(∂r/∂F)/(∂r/∂q).

The parameter vector p (see PARAMETER_NAMES) is a symbolic input, so one
compiled kernel serves every scene.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

PARAMETER_NAMES = ("mu_Pa", "mu_feq_Pa", "mu_fneq_Pa", "kappa_Pa", "eps_matrix_F_per_m", "eps_fiber_F_per_m", "true_mode")
FIELD_MODES = ("true", "nominal")


def field_mode_flag(field_mode: str) -> float:
    """1.0 for `true` (|E| held), 0.0 for `nominal` (Ẽ = V/H held)."""
    if field_mode not in FIELD_MODES:
        raise ValueError(f"load.field_mode must be one of {FIELD_MODES}, got {field_mode!r}")
    return 1.0 if field_mode == "true" else 0.0


def energy_terms(I1bar, J, I4, K, q, Em, Ef, p) -> dict:
    """The six terms of Ψ (docs/theory.md §2) from the invariants; q = ln λv."""
    mu, mu_feq, mu_fneq, kappa, eps_m, eps_f, t = (p[i] for i in range(7))
    I4e = I4 * ca.exp(-2 * q)
    return {
        "matrix": mu / 2 * (I1bar - 3),
        "volumetric": kappa / 2 * (J - 1) ** 2,
        "fiber_eq": mu_feq / 4 * (I4 - 1) ** 2,
        "fiber_neq": mu_fneq / 4 * (I4e - 1) ** 2,
        "em_matrix": -eps_m / 2 * Em**2 * J * (t * ca.log(K) + (1 - t) * K),
        "em_fiber": eps_f / 2 * Ef**2 * (I4 - 1),
    }


def energy_from_invariants(I1bar, J, I4, K, q, Em, Ef, p):
    return ca.sum1(ca.vertcat(*energy_terms(I1bar, J, I4, K, q, Em, Ef, p).values()))


def viscous_rate(I4, q):
    """d(ln λv)/dt · η̄ = (x − 1) x / 2 with x = I4e = I4/λv² (docs/theory.md §3)."""
    x = I4 * ca.exp(-2 * q)
    return (x - 1) * x / 2


# --- solid (3D) ----------------------------------------------------------
def cofactor(F):
    """cof F = J F⁻ᵀ of a 3x3 matrix, written out: it compiles to fewer instructions
    than a symbolic solve (docs/model.md)."""
    rows = []
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        rows.append(
            ca.horzcat(
                *[F[i1, (j + 1) % 3] * F[i2, (j + 2) % 3] - F[i1, (j + 2) % 3] * F[i2, (j + 1) % 3] for j in range(3)]
            )
        )
    return ca.vertcat(*rows)


def solid_invariants(F, a0, N):
    """Ī1, J, I4, K of a 3x3 deformation gradient F; K = |F⁻ᵀN|² = |cof(F) N|²/J²."""
    C = F.T @ F
    J = ca.det(F)
    I1bar = J ** (-2.0 / 3.0) * ca.trace(C)
    I4 = ca.dot(a0, C @ a0)
    cofN = cofactor(F) @ N
    K = ca.dot(cofN, cofN) / J**2
    return I1bar, J, I4, K


def solid_energy(F, a0, N, q, Em, Ef, p):
    """Ψ(F) per unit reference volume [J/m³] of the 3D solid."""
    return energy_from_invariants(*solid_invariants(F, a0, N), q, Em, Ef, p)


def isochoric_invariants(F, a0, N):
    """Ī1, J, I4, K of an F built with det F = 1 for every value of its arguments (the shell's
    layers, reduced/shell.py): J ≡ 1, so Ī1 = tr C and K = |cof(F) N|², the same values and
    derivatives as solid_invariants without J^(−2/3) and J⁻² (what that saves of the shell's residual: docs/reduced.md)."""
    C = F.T @ F
    cofN = cofactor(F) @ N
    return ca.trace(C), 1, ca.dot(a0, C @ a0), ca.dot(cofN, cofN)


def isochoric_energy(F, a0, N, q, Em, Ef, p):
    """Ψ(F) [J/m³] of a point whose F has det F ≡ 1 by construction (see isochoric_invariants)."""
    return energy_from_invariants(*isochoric_invariants(F, a0, N), q, Em, Ef, p)


def _row_major(M):
    """A 3x3 CasADi matrix as a 9-vector in row-major (numpy) order."""
    return ca.reshape(M.T, M.numel(), 1)


def _from_row_major(v, n):
    return ca.reshape(v, n, n).T


def point_symbols() -> dict:
    """The per-point symbolic inputs every solid kernel shares: a0, N, q, h, Em, Ef, p."""
    return {
        "a0": ca.SX.sym("a0", 3),
        "N": ca.SX.sym("N", 3),
        "q": ca.SX.sym("q"),
        "h": ca.SX.sym("h"),
        "Em": ca.SX.sym("Em"),
        "Ef": ca.SX.sym("Ef"),
        "p": ca.SX.sym("p", len(PARAMETER_NAMES)),
    }


@lru_cache(maxsize=None)
def solid_point_function() -> ca.Function:
    """Material-point kernel of the 3D solid (one point; map or compile for many).

    inputs : F (9, row-major), a0 (3), N (3), q = ln λv (1),
             h = Δt/η̄ (1; 0 = instantaneous, q held), Em, Ef [V/m], p (7)
    outputs: P (9, row-major) [Pa], A = dP/dF consistent (81, A[9i+j] =
             dP_i/dF_j over row-major indices) [Pa], Ψ [J/m³]

    q is the already-updated internal variable (see contractile.viscous); the
    tangent accounts for its dependence on F through the backward-Euler update.
    """
    f = ca.SX.sym("F", 9)
    a0, N, q, h, Em, Ef, p = point_symbols().values()
    F = _from_row_major(f, 3)
    psi = solid_energy(F, a0, N, q, Em, Ef, p)
    P = ca.gradient(psi, f)  # ∂Ψ/∂F_ij in row-major order
    I4 = ca.dot(a0, (F.T @ F) @ a0)
    r = q - h * viscous_rate(I4, q)  # residual of the update, up to the constant q_n
    dq_dF = -ca.jacobian(r, f) / ca.jacobian(r, q)
    A = ca.jacobian(P, f) + ca.jacobian(P, q) @ dq_dF
    return ca.Function(
        "contractile_solid_point",
        [f, a0, N, q, h, Em, Ef, p],
        [ca.densify(P), ca.densify(ca.reshape(A.T, 81, 1)), psi],
        ["F", "a0", "N", "q", "h", "Em", "Ef", "p"],
        ["P", "A", "psi"],
    )


@lru_cache(maxsize=None)
def solid_stress_function() -> ca.Function:
    """S, P, σ (each 9, row-major) [Pa] and Ψ of the 3D solid at a point."""
    f = ca.SX.sym("F", 9)
    a0, N, q, _, Em, Ef, p = point_symbols().values()
    F = _from_row_major(f, 3)
    psi = solid_energy(F, a0, N, q, Em, Ef, p)
    P = _from_row_major(ca.gradient(psi, f), 3)
    S = ca.solve(F, P)
    sigma = P @ F.T / ca.det(F)
    return ca.Function(
        "contractile_solid_stress",
        [f, a0, N, q, Em, Ef, p],
        [ca.densify(_row_major(S)), ca.densify(_row_major(P)), ca.densify(_row_major(sigma)), psi],
        ["F", "a0", "N", "q", "Em", "Ef", "p"],
        ["S", "P", "sigma", "psi"],
    )


# --- incompressible membrane (J = 1 exactly) -----------------------------
def membrane_invariants(C2, a0):
    """Ī1, J, I4, K of an incompressible membrane with in-plane metric C2 (2x2).

    λ3² = 1/det C2, so Ī1 = tr C2 + 1/det C2 and K = N·C⁻¹N = 1/λ3² = det C2.
    """
    detC = ca.det(C2)
    return ca.trace(C2) + 1 / detC, 1.0, ca.dot(a0, C2 @ a0), detC


def membrane_energy(C2, a0, q, Em, Ef, p):
    """Ψ per unit reference volume [J/m³] of the incompressible membrane.

    The same energy_from_invariants as the solid, with J = 1: the `true` mode
    term becomes −(ε0 ε_mr/2)|E|² ln K as docs/theory.md §4 says.
    """
    return energy_from_invariants(*membrane_invariants(C2, a0), q, Em, Ef, p)


@lru_cache(maxsize=None)
def membrane_point_function() -> ca.Function:
    """Ψ_membrane(C2 (3: C11, C22, C12), a0 (2), q, Em, Ef, p) and its gradient
    S2 = 2 ∂Ψ/∂C2 (3: S11, S22, S12), the in-plane second Piola–Kirchhoff stress
    of the incompressible membrane (the thickness stress is zero by construction)."""
    c = ca.SX.sym("C2", 3)
    a0 = ca.SX.sym("a0", 2)
    q = ca.SX.sym("q")
    Em = ca.SX.sym("Em")
    Ef = ca.SX.sym("Ef")
    p = ca.SX.sym("p", len(PARAMETER_NAMES))
    C2 = ca.vertcat(ca.horzcat(c[0], c[2]), ca.horzcat(c[2], c[1]))
    psi = membrane_energy(C2, a0, q, Em, Ef, p)
    g = ca.gradient(psi, c)
    S2 = ca.vertcat(2 * g[0], 2 * g[1], g[2])  # ∂/∂C12 counts both off-diagonal entries
    return ca.Function(
        "contractile_membrane_point",
        [c, a0, q, Em, Ef, p],
        [psi, S2],
        ["C2", "a0", "q", "Em", "Ef", "p"],
        ["psi", "S2"],
    )
