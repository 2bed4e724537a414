"""Quantities of docs/theory.md §7 from a full-field state, through contractile.quantities.

The mid-surface is z = H/2 of the reference sheet; its displacement is
interpolated on the node columns (exact for the trilinear field). Stresses on
it are sampled at the mid-plane of the element layer that contains it, with
the elements' F̄ (so the bending part of the stress cancels out).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.sparse.linalg import splu
from skfem import Basis, ElementHex1

from contractile import quantities
from contractile.fullfield.axisym import AxisymmetricSheet, mid_plane_kernel
from contractile.fullfield.linsolve import available_solver, pardiso_inertia
from contractile.fullfield.mesh import mid_surface_columns
from contractile.fullfield.model import NORMAL, SolidSheet, point_loads
from contractile.fullfield.sheet import SheetModel
from contractile.kernels import Kernel
from contractile.law import solid_stress_function

DEFLECTION_COMPONENT = {SolidSheet: 2, AxisymmetricSheet: 1}  # u_z among the nodal unknowns


@lru_cache(maxsize=None)
def stress_kernel() -> Kernel:
    return Kernel(solid_stress_function())


def mid_plane_sampling(model: SolidSheet, layer: int):
    """Shape-function gradients (e, 4, 8, 3) and reference points (3, e, 4) at the
    2 × 2 in-plane Gauss points of the mid-plane of element layer `layer`, and
    that layer's element indices. (scikit-fem's third reference coordinate runs
    from the element's top: ζ = 1/2 is its mid-plane either way.)"""
    sheet = model.sheet
    g = (1 - 1 / np.sqrt(3)) / 2, (1 + 1 / np.sqrt(3)) / 2
    X = np.array([[a, b, 0.5] for b in g for a in g]).T
    basis = Basis(sheet.mesh, ElementHex1(), quadrature=(X, np.full(4, 0.25)))
    n_quads = sheet.bottom_faces.shape[0]
    elements = np.arange(layer * n_quads, (layer + 1) * n_quads)
    G = np.stack([basis.basis[a][0].grad for a in range(8)], axis=0).transpose(2, 3, 0, 1)[elements]
    return G, basis.mapping.F(X)[:, elements], elements


def _layer_mid_state(model: SolidSheet, u: np.ndarray, q: np.ndarray, field_scale: float, layer: int) -> dict:
    G, xm, elements = mid_plane_sampling(model, layer)
    u_e = u.reshape(-1)[model.element_dofs[elements]].reshape(-1, 8, 3)
    F = np.eye(3) + np.einsum("eai,eqaI->eqiI", u_e, G)
    _, _, Jbar = model.kinematics(u.reshape(-1))
    Fb = (Jbar[elements, None] / np.linalg.det(F))[..., None, None] ** (1 / 3) * F
    a0, Em, Ef = point_loads(model.scene, xm[0], xm[1])
    q_mid = np.repeat(q[elements].mean(axis=1, keepdims=True), 4, axis=1)
    n = Fb.shape[0] * 4
    sigma = stress_kernel()(Fb.reshape(n, 9), a0.reshape(n, 3), NORMAL, q_mid.reshape(n),
                            field_scale * Em.reshape(n), field_scale * Ef.reshape(n), model.params)[2]
    Fb = Fb.reshape(n, 3, 3)
    normal = np.linalg.solve(Fb.transpose(0, 2, 1), np.broadcast_to(NORMAL, (n, 3))[..., None])[..., 0]
    return {"x": xm.reshape(3, n).T, "F": Fb, "sigma": sigma.reshape(n, 3, 3), "normal": normal}


def mid_plane_state(model: SolidSheet, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> dict:
    """On samples of the mid-surface z = H/2: reference points x (n, 3), F̄ (n, 3, 3),
    σ (n, 3, 3) [Pa] and the deformed unit normal (n, 3). With an odd number of
    layers the samples are the middle layer's mid-plane; with an even number the
    mid-surface is a layer interface, where gradients are least accurate, and the
    mid-planes of the two layers beside it are averaged (same in-plane points)."""
    nz = model.sheet.layers
    layers = [nz // 2] if nz % 2 else [nz // 2 - 1, nz // 2]
    states = [_layer_mid_state(model, u, q, field_scale, k) for k in layers]
    mid = {key: sum(s[key] for s in states) / len(states) for key in ("F", "sigma", "normal")}
    mid["x"] = states[0]["x"] * [1, 1, 0] + [0, 0, model.sheet.thickness_m / 2]
    mid["normal"] /= np.linalg.norm(mid["normal"], axis=1, keepdims=True)
    return mid


def min_in_plane_stress(sigma: np.ndarray, normal: np.ndarray) -> float:
    """Smallest principal Cauchy stress in the deformed tangent plane [Pa]."""
    t1 = np.array([1.0, 0.0, 0.0]) - normal[:, :1] * normal
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normal, t1)
    s11 = np.einsum("ni,nij,nj->n", t1, sigma, t1)
    s22 = np.einsum("ni,nij,nj->n", t2, sigma, t2)
    s12 = np.einsum("ni,nij,nj->n", t1, sigma, t2)
    return float(quantities.min_in_plane_principal(s11, s22, s12).min())


def mid_surface(model: SheetModel, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference points and nodal unknowns interpolated on the mid-surface z = H/2."""
    lo, hi, weight = mid_surface_columns(model.sheet)
    return (1 - weight) * model.X[lo] + weight * model.X[hi], (1 - weight) * u[lo] + weight * u[hi]


def peak_deflection(model: SheetModel, u: np.ndarray) -> float:
    """Peak mid-surface deflection [m] of a state u (n_nodes, 3)."""
    return quantities.peak_deflection(mid_surface(model, u)[1][:, DEFLECTION_COMPONENT[type(model)]])


def state_quantities(model: SheetModel, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> dict:
    """The result keys of one state (SI units). u: nodal unknowns (n_nodes, 3)."""
    if isinstance(model, AxisymmetricSheet):
        return axisymmetric_quantities(model, u, q, field_scale)
    scene, sheet = model.scene, model.sheet
    X_mid, u_mid = mid_surface(model, u)
    half = scene.geometry.half_length_m
    on_line = np.nonzero(np.abs(X_mid[:, 1]) < 1e-9 * half)[0]
    on_line = on_line[np.argsort(X_mid[on_line, 0])]
    x_line, w_line = X_mid[on_line, 0], u_mid[on_line, 2]
    slope, curvature = quantities.slope_and_curvature(x_line, w_line)
    positive = x_line > 1e-9 * half
    ref, cur = X_mid[on_line[positive], :2], (X_mid + u_mid)[on_line[positive], :2]
    twist = np.degrees(np.arctan2(ref[:, 0] * cur[:, 1] - ref[:, 1] * cur[:, 0], np.sum(ref * cur, axis=1)))
    mid = mid_plane_state(model, u, q, field_scale)
    # at ρ = 0 the twist is the local in-plane rotation of the mid-surface (finite for a solid)
    F0 = mid["F"][np.argmin(np.hypot(mid["x"][:, 0], mid["x"][:, 1]))]
    rho = np.concatenate([[0.0], ref[:, 0]])
    twist = np.concatenate([[np.degrees(np.arctan2(F0[1, 0] - F0[0, 1], F0[0, 0] + F0[1, 1]))], twist])
    return {
        "peak_deflection_m": quantities.peak_deflection(u_mid[:, 2]),
        # between the deformed mid-surface and its reference plane z = H/2
        "volume_m3": quantities.volume_under_quads(np.column_stack([(X_mid + u_mid)[:, :2], u_mid[:, 2]]), sheet.bottom_faces),
        "twist_center_deg": quantities.twist_at(rho, twist, half),
        "min_principal_stress_Pa": min_in_plane_stress(mid["sigma"], mid["normal"]),
        "centerline": {"x_m": x_line, "w_m": w_line, "slope": slope, "curvature_per_m": curvature},
        "twist_profile": {"rho_m": rho, "twist_deg": twist},
    }


def axisymmetric_quantities(model: AxisymmetricSheet, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> dict:
    """Result keys of an axisymmetric state; u holds (u_r, u_z, φ) per node. The
    centerline y = 0 is the meridian mirrored about the axis."""
    X_mid, u_mid = mid_surface(model, u)
    R = X_mid[:, 0]
    x_line = np.concatenate([-R[::-1], R[1:]])
    w_line = np.concatenate([u_mid[::-1, 1], u_mid[1:, 1]])
    slope, curvature = quantities.slope_and_curvature(x_line, w_line)
    twist = np.degrees(u_mid[:, 2])
    sigma, normal = _axisymmetric_mid_stress(model, u, q, field_scale)
    return {
        "peak_deflection_m": quantities.peak_deflection(u_mid[:, 1]),
        "volume_m3": quantities.axisymmetric_volume(R + u_mid[:, 0], u_mid[:, 1]),
        "twist_center_deg": quantities.twist_at(R, twist, model.scene.geometry.radius_m),
        "min_principal_stress_Pa": min_in_plane_stress(sigma, normal),
        "centerline": {"x_m": x_line, "w_m": w_line, "slope": slope, "curvature_per_m": curvature},
        "twist_profile": {"rho_m": R, "twist_deg": twist},
    }


def _axisymmetric_mid_stress(model: AxisymmetricSheet, u, q, field_scale):
    """σ and the deformed normal (cylindrical components) on the mid-surface, from
    the element mid-planes of the layer(s) beside it (as mid_plane_state does in 3D)."""
    nz, n_r = model.sheet.layers, model.n_el // model.sheet.layers
    layers = [nz // 2] if nz % 2 else [nz // 2 - 1, nz // 2]
    sigmas, normals = [], []
    for k in layers:
        elements = np.arange(k * n_r, (k + 1) * n_r)
        Fb = mid_plane_kernel()(model.X_e[elements], u.reshape(-1)[model.element_dofs[elements]])[0].reshape(-1, 9)
        n = Fb.shape[0]
        q_mid = np.repeat(q[elements].mean(axis=1), 2)
        sigma = stress_kernel()(Fb, model.a0, NORMAL, q_mid, field_scale * model.matrix_field,
                                field_scale * model.fiber_field, model.params)[2].reshape(n, 3, 3)
        F = Fb.reshape(n, 3, 3)
        normals.append(np.linalg.solve(F.transpose(0, 2, 1), np.broadcast_to(NORMAL, (n, 3))[..., None])[..., 0])
        sigmas.append(sigma)
    normal = sum(normals) / len(normals)
    return sum(sigmas) / len(sigmas), normal / np.linalg.norm(normal, axis=1, keepdims=True)


STABILITY_MAX_DOFS = 12_000  # SuperLU's LDLᵀ beyond this costs more than the run; PARDISO has no limit here


def negative_eigenvalue_count(Ks, solver: str | None = None) -> int:
    """Negative eigenvalues of a sparse symmetric matrix: with PARDISO, its Bunch–Kaufman
    LDLᵀ's inertia (fullfield.linsolve.pardiso_inertia); otherwise the negative pivots of
    SuperLU's LU without pivoting, symmetric ordering, SymmetricMode (an LDLᵀ; Sylvester)."""
    if (solver or available_solver()) == "pardiso":
        return pardiso_inertia(Ks)
    lu = splu(Ks.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return int(np.sum(lu.U.diagonal() < 0))


def stability(model: SheetModel, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0, relaxed: bool | None = None) -> dict:
    """Inertia of the symmetric part of the tangent at a converged state.

    PARDISO's symmetric-indefinite LDLᵀ reports the inertia; without PARDISO, an LU of
    P Ks Pᵀ without pivoting (symmetric ordering, SuperLU's SymmetricMode) is an LDLᵀ,
    and by Sylvester's law its negative pivots count the negative eigenvalues. Zero negative pivots: the state is stable against every
    mode the mesh can represent (a positive-definite symmetric part is sufficient
    under the follower pressure). The axisymmetric model cannot represent
    non-axisymmetric modes (wrinkles), so its answer is about axisymmetric modes only.
    """
    if model.n_free > STABILITY_MAX_DOFS and available_solver() != "pardiso":
        return {"computed": False, "reason": f"{model.n_free} dofs > {STABILITY_MAX_DOFS} without PARDISO"}
    pressure = model.scene.load.pressure_Pa
    _, K, _ = model.evaluate(u.reshape(-1)[model.free], q, 0.0, pressure, field_scale, True, relaxed=relaxed)
    try:
        negative = negative_eigenvalue_count(0.5 * (K + K.T))
    except RuntimeError as err:  # an exactly zero pivot: singular, i.e. at a limit or bifurcation point
        return {"computed": True, "negative_pivots": None, "stable": False, "reason": f"singular tangent ({err})"}
    return {"computed": True, "negative_pivots": negative, "stable": negative == 0,
            "modes": "axisymmetric only" if isinstance(model, AxisymmetricSheet) else "all the mesh represents"}
