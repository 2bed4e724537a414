"""What the sheet rung reports of its nodal deflection w: the peak's position and the centerline.

Both are written once, here, for the Python path (reduced/sheet_run.py) and for the generated C
(reduced/sheet_codegen.py), which takes them as linear operators on w:

- the peak's position (reference x, y): the stationary point of the least-squares quadratic
  fitted to w at the nodes within FIT_RADIUS element sizes of the nodal peak (a cut mesh mirrored
  back), kept within that disc (else the nodal peak). The nodal maximum alone moves by a node where
  the dome is flat. The fit's coefficients are P_i w, with P_i the pseudo-inverse of node i's basis.
- the centerline: the nodes on y = 0 sorted by x (a quarter mesh mirrored onto x < 0); its slope
  by second-order differences (contractile.quantities.slope_and_curvature) read at x = 0, linear
  in w, so that it is a weight vector over the nodes.
"""

from __future__ import annotations

import numpy as np

from contractile import quantities

FIT_RADIUS = 3  # element sizes around the nodal peak


def mirrored(mesh):
    """The cut mesh's nodes mirrored back about y = 0 and/or x = 0, and each one's original node."""
    nodes, origin = mesh.nodes, np.arange(len(mesh.nodes))
    for axis, present in ((1, mesh.on_x_axis.any()), (0, mesh.on_y_axis.any())):
        if present:
            flipped = nodes.copy()
            flipped[:, axis] *= -1
            nodes, origin = np.concatenate([nodes, flipped]), np.concatenate([origin, origin])
    return nodes, origin


def element_size(mesh) -> float:
    return float(np.sqrt(np.abs(mesh.reference_areas).mean() * 2))


def fit_neighbours(mesh, i: int) -> tuple[np.ndarray, np.ndarray]:
    """The mirrored nodes within FIT_RADIUS element sizes of node i: their original nodes, and the
    pseudo-inverse of the quadratic basis 1, x, y, x², xy, y² at them (relative to node i): six rows."""
    nodes, origin = mirrored(mesh)
    X = nodes - mesh.nodes[i]
    near = np.hypot(X[:, 0], X[:, 1]) <= FIT_RADIUS * element_size(mesh)
    x, y = X[near].T
    basis = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    return origin[near], np.linalg.pinv(basis)


def fit_shift(c) -> tuple[float, float] | None:
    """The quadratic c = (c0 … c5)'s stationary point relative to its origin, None where its Hessian is singular."""
    det = 4 * c[3] * c[5] - c[4] ** 2
    if det == 0:
        return None
    return -(2 * c[5] * c[1] - c[4] * c[2]) / det, -(2 * c[3] * c[2] - c[4] * c[1]) / det


def peak_position(mesh, w) -> np.ndarray:
    """Reference (x, y) of the peak (the module's rule)."""
    w = np.asarray(w)
    i = int(np.argmax(np.abs(w)))
    neighbours, inverse = fit_neighbours(mesh, i)
    shift = fit_shift(inverse @ w[neighbours])
    if shift is None or np.hypot(*shift) > FIT_RADIUS * element_size(mesh):
        return mesh.nodes[i].copy()
    return mesh.nodes[i] + np.array(shift)


def centerline(mesh, w) -> tuple[np.ndarray, np.ndarray]:
    """x and w along y = 0, sorted by x, a quarter mesh's x > 0 mirrored onto x < 0."""
    line = mesh.centerline()
    x, values = mesh.nodes[line, 0], np.asarray(w)[line]
    if mesh.part == "quarter":
        keep = x > 0
        x, values = np.concatenate([-x[keep][::-1], x]), np.concatenate([values[keep][::-1], values])
    return x, values


def slope_center(mesh, w) -> float:
    """dw/dx at x = 0 along the centerline [-]."""
    x, values = centerline(mesh, w)
    slope, _ = quantities.slope_and_curvature(x, values)
    return float(np.interp(0.0, x, slope))


def slope_center_weights(mesh) -> np.ndarray:
    """slope_center as weights over the nodes (it is linear in w)."""
    line = mesh.centerline()
    weights = np.zeros(len(mesh.nodes))
    for j in line:
        unit = np.zeros(len(mesh.nodes))
        unit[j] = 1.0
        weights[j] = slope_center(mesh, unit)
    return weights
