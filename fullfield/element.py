"""Trilinear hexahedron with mean-dilatation F-bar (Q1/P0 family): no locking
for the nearly incompressible thin sheet.

Each element has J̄ = v_e/V_e = (1/V_e) ∫ J dV, and every quadrature point
uses F̄ = (J̄/J)^(1/3) F in the law. The element energy is
W_e = Σ_q w_q Ψ(F̄(F_q, J̄)), so with F_q linear in the nodal displacements
(F = I + Σ_a u_a ⊗ ∇N_a, the matrix B_q) the chain rule gives

    R_e = Σ_q w_q B_qᵀ P_q + s j̄,         s = Σ_q w_q ∂Ψ/∂J̄,  j̄ = Σ_q (w_q/V_e) B_qᵀ ∂J/∂F
    K_e = Σ_q B_qᵀ (w_q A_q + s w_q/V_e ∂²J/∂F²) B_q
          + (Σ_q w_q B_qᵀ m_q^J) j̄ᵀ + j̄ (Σ_q w_q B_qᵀ m_q^F)ᵀ + (Σ_q w_q c_q) j̄ j̄ᵀ

with P = ∂Ψ/∂F|J̄, A = dP/dF, m^J = dP/dJ̄, m^F = d(∂Ψ/∂J̄)/dF, c = d(∂Ψ/∂J̄)/dJ̄.
All point derivatives come from one CasADi kernel by AD of the law, and are
consistent with the backward-Euler viscous update (q depends on F̄).
"""

from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from contractile import law
from contractile.kernels import Kernel, shared_library

POINT_OUTPUTS = ("P", "pJ", "A", "mJ", "mF", "c", "dJ", "d2J", "psi")
RESIDUAL_OUTPUTS = ("P", "pJ", "dJ")  # what the residual alone needs (fbar_residual_kernel)


@lru_cache(maxsize=None)
def fbar_point_function() -> ca.Function:
    """Point kernel of the F-bar element: inputs F (9, row-major), J̄, a0, N, q, h, Em, Ef, p."""
    f = ca.SX.sym("F", 9)
    Jbar = ca.SX.sym("Jbar")
    a0, N, q, h, Em, Ef, p = law.point_symbols().values()
    F = ca.reshape(f, 3, 3).T
    J = ca.det(F)
    Fb = (Jbar / J) ** (1.0 / 3.0) * F
    psi = law.solid_energy(Fb, a0, N, q, Em, Ef, p)
    P = ca.gradient(psi, f)
    pJ = ca.gradient(psi, Jbar)
    r = q - h * law.viscous_rate(ca.dot(a0, (Fb.T @ Fb) @ a0), q)  # the implicit update q = q_base + h r, up to q_base
    dr_dq = ca.jacobian(r, q)
    dq_dF = -ca.jacobian(r, f) / dr_dq
    dq_dJ = -ca.jacobian(r, Jbar) / dr_dq
    A = ca.jacobian(P, f) + ca.jacobian(P, q) @ dq_dF
    mJ = ca.jacobian(P, Jbar) + ca.jacobian(P, q) * dq_dJ
    mF = ca.jacobian(pJ, f) + ca.jacobian(pJ, q) @ dq_dF
    c = ca.jacobian(pJ, Jbar) + ca.jacobian(pJ, q) * dq_dJ
    dJ = ca.gradient(J, f)
    d2J = ca.jacobian(dJ, f)
    outs = [P, pJ, ca.reshape(A.T, 81, 1), mJ, mF.T, c, dJ, ca.reshape(d2J.T, 81, 1), psi]
    return ca.Function(
        "contractile_fbar_point",
        [f, Jbar, a0, N, q, h, Em, Ef, p],
        [ca.densify(o) for o in outs],
        ["F", "Jbar", "a0", "N", "q", "h", "Em", "Ef", "p"],
        list(POINT_OUTPUTS),
    )


@lru_cache(maxsize=None)
def fbar_kernel() -> Kernel:
    return Kernel(fbar_point_function())


@lru_cache(maxsize=None)
def fbar_residual_kernel() -> Kernel:
    """The point kernel's RESIDUAL_OUTPUTS only, without the AD of the tangent: a residual with no
    tangent (the check of a converged Newton iterate) costs a fraction of one with it."""
    full = fbar_point_function()
    inputs = full.sx_in()
    outputs = dict(zip(POINT_OUTPUTS, full.call(inputs)))
    return Kernel(ca.Function("contractile_fbar_point_residual", inputs, [outputs[name] for name in RESIDUAL_OUTPUTS],
                              full.name_in(), list(RESIDUAL_OUTPUTS)))


def deformation_gradients(G: np.ndarray, u_e: np.ndarray) -> np.ndarray:
    """F (n_el, n_qp, 3, 3) from shape-function gradients G (n_el, n_qp, 8, 3)
    and element displacements u_e (n_el, 8, 3): F = I + Σ_a u_a ⊗ ∇N_a."""
    return np.eye(3) + np.einsum("eai,eqaI->eqiI", u_e, G)


def gradient_layouts(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """G (n_el, n_qp, 8, 3) as (e, q, K, b) and as (e, a, (q, I)), contiguous: the two operands of
    the stiffness products. G is the reference gradient, so they are made once per model."""
    n_el, n_qp = G.shape[:2]
    return (np.ascontiguousarray(G.transpose(0, 1, 3, 2)),
            np.ascontiguousarray(G.transpose(0, 2, 1, 3).reshape(n_el, 8, n_qp * 3)))


def point_stiffness_sum(G, w, A, d2J, s_over_V, layouts=None, backend: str = "auto") -> np.ndarray:
    """Σ_q B_qᵀ (w_q A_q + s w_q/V ∂²J/∂F²) B_q per element, (n_el, 24, 24): compiled C
    (fullfield/native/element_stiffness.c) or, without a compiler, numpy's batched products."""
    n_el, n_qp = w.shape
    native = _native_stiffness() if backend in ("auto", "c") else None
    if native is not None:
        K = np.empty((n_el, 24, 24))
        native(n_el, n_qp, *(np.ascontiguousarray(a, dtype=float) for a in (G, w, A, d2J, s_over_V)), K)
        return K
    if backend not in ("auto", "numpy"):
        raise RuntimeError(f"backend {backend!r}: the compiled element stiffness is not available (no C compiler)"
                           if backend == "c" else f"backend must be 'auto', 'c' or 'numpy', got {backend!r}")
    M = w[..., None] * A + (s_over_V[:, None] * w)[..., None] * d2J
    # K[a,i,b,k] = Σ_q Σ_IK G[a,I] M[i,I,k,K] G[b,K], as two batched products with the sum over q
    # inside the second (faster than a product per point; docs/fullfield.md)
    G_KB, G_stacked = layouts if layouts is not None else gradient_layouts(G)
    T = np.matmul(M.reshape(n_el, n_qp, 27, 3), G_KB)  # (e, q, (i,I,k), b): Σ_K M[i,I,k,K] G[b,K]
    T = T.reshape(n_el, n_qp, 3, 3, 3, 8).transpose(0, 1, 3, 2, 4, 5).reshape(n_el, n_qp * 3, 72)  # (e,(q,I),(i,k,b))
    return np.matmul(G_stacked, T).reshape(n_el, 8, 3, 3, 8).transpose(0, 1, 2, 4, 3).reshape(n_el, 24, 24)


@lru_cache(maxsize=None)
def _native_library():
    """The compiled element loops (fullfield/native/element_stiffness.c), or None where nothing compiles."""
    source = Path(__file__).with_name("native") / "element_stiffness.c"
    try:
        return ctypes.CDLL(str(shared_library("element_stiffness", {source.name: source.read_text()})))
    except (RuntimeError, OSError):
        return None


@lru_cache(maxsize=None)
def _native_stiffness():
    """The compiled element stiffness sum as a ctypes function, or None."""
    library = _native_library()
    if library is None:
        return None
    function = library.fbar_element_stiffness
    array = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    function.argtypes = [ctypes.c_long, ctypes.c_long, array, array, array, array, array, array]
    function.restype = None
    return function


def scatter_add(slots: np.ndarray, values: np.ndarray, out: np.ndarray) -> None:
    """out[slots] += values where slots >= 0 (slots int32, values and out float64, C order): compiled
    where it compiles, numpy's bincount otherwise."""
    library = _native_library()
    if library is not None:
        library.scatter_add(ctypes.c_long(slots.size), slots.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
                            values.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                            out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return
    keep = slots.ravel() >= 0
    out += np.bincount(slots.ravel()[keep], weights=values.ravel()[keep], minlength=out.size)


@lru_cache(maxsize=None)
def _native_element():
    """The compiled whole element (residual and stiffness in one pass) as a ctypes function, or None."""
    library = _native_library()
    if library is None:
        return None
    function = library.fbar_element
    array = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    function.argtypes = [ctypes.c_long, ctypes.c_long] + [array] * 11 + [ctypes.c_void_p]
    function.restype = None
    return function


def element_residual_and_stiffness(G, w, out, need_stiffness=True, layouts=None, backend: str = "auto"):
    """R_e (n_el, 24) and K_e (n_el, 24, 24) from the point kernel outputs `out`
    (dict of arrays shaped (n_el, n_qp, ...)); formulas in the module docstring.
    Compiled C touches each element once (fullfield/native/element_stiffness.c); numpy's
    batched products where nothing compiles (backend "numpy" forces them).
    layouts: gradient_layouts(G), made once per model (the numpy path's)."""
    n_el, n_qp = w.shape
    native = _native_element() if backend == "auto" else None
    if native is not None:
        R = np.empty((n_el, 24))
        K = np.empty((n_el, 24, 24)) if need_stiffness else None
        # without K the C reads only P, pJ and dJ (and sums c unused): the residual kernel's outputs serve
        stand_in = {name: out.get(name, out["P"] if name != "c" else out["pJ"]) for name in ("A", "mJ", "mF", "c", "d2J")}
        arrays = [np.ascontiguousarray(a, dtype=float) for a in
                  (G, w, out["P"], out["pJ"], stand_in["A"], stand_in["mJ"], stand_in["mF"], stand_in["c"], out["dJ"],
                   stand_in["d2J"])]
        native(n_el, n_qp, *arrays, R, None if K is None else K.ctypes.data)
        return R, K
    if backend not in ("auto", "numpy"):
        raise ValueError(f"backend must be 'auto' or 'numpy', got {backend!r}")
    V = w.sum(axis=1)
    P = out["P"].reshape(n_el, n_qp, 3, 3)
    s = np.einsum("eq,eq->e", w, out["pJ"][..., 0])
    jbar = np.einsum("eq,eqiI,eqaI->eai", w / V[:, None], out["dJ"].reshape(n_el, n_qp, 3, 3), G)
    R = np.einsum("eq,eqiI,eqaI->eai", w, P, G) + s[:, None, None] * jbar
    if not need_stiffness:
        return R.reshape(n_el, 24), None
    K = point_stiffness_sum(G, w, out["A"], out["d2J"], s / V, layouts, backend="numpy" if backend == "numpy" else "auto")
    bJ = np.einsum("eq,eqiI,eqaI->eai", w, out["mJ"].reshape(n_el, n_qp, 3, 3), G).reshape(n_el, 24)
    bF = np.einsum("eq,eqiI,eqaI->eai", w, out["mF"].reshape(n_el, n_qp, 3, 3), G).reshape(n_el, 24)
    C = np.einsum("eq,eq->e", w, out["c"][..., 0])
    j = jbar.reshape(n_el, 24)
    K = K.reshape(n_el, 24, 24) + bJ[:, :, None] * j[:, None, :] + j[:, :, None] * bF[:, None, :]
    K += C[:, None, None] * j[:, :, None] * j[:, None, :]
    return R.reshape(n_el, 24), K
