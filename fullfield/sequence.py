"""Mesh sequencing (nested iteration) of the 3D steady state, and the smoothing of an
interpolated state.

A fine level's load path costs about as many Newton iterations as a coarse
one's, each far dearer. The steady state under the full load does not
depend on the path (hyperelastic, viscous branch relaxed), so a level can
instead start from the next coarser level's converged state, interpolated
onto its nodes, and solve the full load at once (fullfield/steady.py).

Every sheet is a quad mesh extruded in layers, so the coarse displacement
(trilinear in each hexahedron) is evaluated exactly at a fine node by the
bilinear interpolation of its quad in the plane and the linear one between
its two node layers. The quads are found by a k-d tree of their centres and
the bilinear map inverted by Newton's method: far cheaper than scikit-fem's
probes, which search through a tetrahedral finder (docs/fullfield.md).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

CANDIDATES = 8  # nearest quad centres tried per point
INSIDE_TOLERANCE = 1e-9  # local coordinates may exceed [0, 1] by this much


def _bilinear(s, t):
    """Shape values of the quad corners 0, 1, 2, 3 (counter-clockwise) at (s, t) ∈ [0, 1]²."""
    return np.stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t], axis=-1)


def _local_coordinates(corners: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(s, t) of points (..., 2) in quads with corners (..., 4, 2), by Newton on the bilinear map."""
    st = np.full(points.shape, 0.5)
    for _ in range(12):
        s, t = st[..., 0], st[..., 1]
        x = np.einsum("...a,...ai->...i", _bilinear(s, t), corners)
        ds = np.einsum("...a,...ai->...i", np.stack([-(1 - t), 1 - t, t, -t], axis=-1), corners)
        dt = np.einsum("...a,...ai->...i", np.stack([-(1 - s), -s, s, 1 - s], axis=-1), corners)
        jac = np.stack([ds, dt], axis=-1)  # (..., 2 (x), 2 (s, t))
        st = st - np.linalg.solve(jac, (x - points)[..., None])[..., 0]
    return st


def plane_interpolation(points2: np.ndarray, quads: np.ndarray, targets: np.ndarray) -> sp.csr_matrix:
    """The matrix that evaluates a bilinear nodal field of the quad mesh (points2, quads)
    at `targets` (n, 2). Raises ValueError naming a target outside the mesh."""
    corners = points2[quads]  # (n_quads, 4, 2)
    _, candidates = cKDTree(corners.mean(axis=1)).query(targets, k=min(CANDIDATES, quads.shape[0]))
    candidates = candidates.reshape(targets.shape[0], -1)
    st = _local_coordinates(corners[candidates], np.repeat(targets[:, None, :], candidates.shape[1], axis=1))
    outside = np.abs(st - 0.5).max(axis=-1)
    best = np.argmin(outside, axis=1)
    rows = np.arange(targets.shape[0])
    if np.any(outside[rows, best] > 0.5 + INSIDE_TOLERANCE):
        bad = targets[np.argmax(outside[rows, best])]
        raise ValueError(f"the point ({bad[0]:.6g}, {bad[1]:.6g}) m lies outside the coarser mesh")
    quad = candidates[rows, best]
    weights = _bilinear(*np.clip(st[rows, best], 0.0, 1.0).T)
    return sp.csr_matrix((weights.ravel(), (np.repeat(rows, 4), quads[quad].ravel())), shape=(targets.shape[0], points2.shape[0]))


def transfer(coarse, u_coarse: np.ndarray, fine) -> np.ndarray:
    """The free dofs of the 3D model `fine` interpolated from the nodal field
    u_coarse (n_nodes, 3) of `coarse` (the same scene). Pinned dofs stay 0."""
    c, f = coarse.sheet, fine.sheet
    n2c, n2f = coarse.n_nodes // (c.layers + 1), fine.n_nodes // (f.layers + 1)
    node_free = fine.free.reshape(-1, 3).any(axis=1).reshape(f.layers + 1, n2f)
    columns = np.nonzero(node_free.any(axis=0))[0]  # in-plane nodes off the support
    plane = plane_interpolation(coarse.X[:n2c, :2], c.bottom_faces, fine.X[columns, :2])
    layered = u_coarse.reshape(c.layers + 1, n2c, 3)
    at_levels = np.stack([plane @ layered[k] for k in range(c.layers + 1)])  # (coarse levels, columns, 3)
    z = fine.X[:: n2f, 2][: f.layers + 1] / c.thickness_m * c.layers  # fine node levels in coarse layer units
    below = np.minimum(np.floor(z).astype(int), c.layers - 1)
    t = (z - below)[:, None, None]
    u = np.zeros((f.layers + 1, n2f, 3))
    u[:, columns] = (1 - t) * at_levels[below] + t * at_levels[below + 1]
    return u.reshape(-1)[fine.free]


SMOOTHING_ITERATIONS = 40  # CG iterations of `smooth` (docs/fullfield.md: what fewer gave)


def smooth(residual_tangent, u: np.ndarray, correct=None, iterations: int = SMOOTHING_ITERATIONS) -> np.ndarray:
    """The interpolated state u with its rough error reduced: `iterations` of CG on K(u) δ = −R(u)
    preconditioned by K's 3 × 3 nodal diagonal blocks (the smoothing after a multigrid's
    prolongation: CG with a local preconditioner removes the error's short wavelengths, which the
    interpolation leaves and on which Newton's first steps from the plain state are spent), then
    u + δ (through `correct`, the volume constraint's second-order correction, if given). Kept
    only where it lowers |R|; the tangent must be symmetric (CG)."""
    try:
        R, K, _ = residual_tangent(u, True)
    except FloatingPointError:  # an element inverted: Newton's own start reports it
        return u
    K = K.tobsr(blocksize=(3, 3))
    rows = np.repeat(np.arange(K.shape[0] // 3), np.diff(K.indptr))
    diagonal = K.data[rows == K.indices]  # (nodes, 3, 3), one diagonal block per block row
    if diagonal.shape[0] != K.shape[0] // 3:
        return u
    inverse = np.linalg.inv(diagonal)
    preconditioner = spla.LinearOperator(K.shape, dtype=float,
                                         matvec=lambda r: np.einsum("nij,nj->ni", inverse, r.reshape(-1, 3)).ravel())
    delta, _ = spla.cg(K, -R, maxiter=iterations, M=preconditioner)
    smoothed = u + delta if correct is None else correct(u, delta)
    try:
        better = np.abs(residual_tangent(smoothed, False)[0]).max() < np.abs(R).max()
    except FloatingPointError:  # an element inverted
        better = False
    return smoothed if better else u
