"""Follower pressure on the bottom face, with its exact (nonsymmetric) tangent.

On a bilinear face with current nodes x_a, the load of a unit pressure is
f_a = ∫ N_a (x,ξ × x,η) dξ dη: it follows the deformed surface. With the face
nodes counter-clockwise seen from +z, x,ξ × x,η points into the sheet from its
bottom face, the direction in which the pressure pushes. The tangent df/dx is
taken by CasADi AD; it is not symmetric (a follower load is not conservative
on an open surface).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from contractile.kernels import Kernel

_G = 1 / np.sqrt(3)
_CORNERS = ((-1, -1), (1, -1), (1, 1), (-1, 1))


@lru_cache(maxsize=None)
def face_load_function() -> ca.Function:
    """x (12: four nodes' current coordinates) -> f (12), df/dx (144, row-major)."""
    x = ca.SX.sym("x", 12)
    X = ca.reshape(x, 3, 4).T  # row a: node a
    f = ca.SX.zeros(4, 3)
    for gx in (-_G, _G):
        for gy in (-_G, _G):
            N = [(1 + cx * gx) * (1 + cy * gy) / 4 for cx, cy in _CORNERS]
            dNx = [cx * (1 + cy * gy) / 4 for cx, cy in _CORNERS]
            dNy = [cy * (1 + cx * gx) / 4 for cx, cy in _CORNERS]
            x_xi = sum(dNx[a] * X[a, :] for a in range(4))
            x_eta = sum(dNy[a] * X[a, :] for a in range(4))
            normal = ca.cross(x_xi.T, x_eta.T).T
            for a in range(4):
                f[a, :] += N[a] * normal
    fv = ca.reshape(f.T, 12, 1)
    df = ca.jacobian(fv, x)
    return ca.Function("contractile_face_load", [x], [ca.densify(fv), ca.densify(ca.reshape(df.T, 144, 1))], ["x"], ["f", "df"])


@lru_cache(maxsize=None)
def face_load_kernel() -> Kernel:
    return Kernel(face_load_function())


def face_loads(x_faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit-pressure loads (n, 12) and tangents (n, 12, 12) of faces (n, 4, 3)."""
    f, df = face_load_kernel()(x_faces.reshape(-1, 12))
    return f, df.reshape(-1, 12, 12)
