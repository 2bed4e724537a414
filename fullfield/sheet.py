"""What a full-field model of the sheet provides: the interface that the steady solver, the time
protocol, the post-processing and the trade are written against. SolidSheet (the 3D hexahedra,
fullfield/model.py) and AxisymmetricSheet (the axisymmetric solid, fullfield/axisym.py) implement it."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.sparse as sp

from contractile.fullfield.mesh import SheetMesh


class SheetModel(Protocol):
    """Residual R(u) = R_int(u) − p f_p(u) and its exact tangent on the free dofs of a meshed sheet."""

    scene: object  # contractile.scene.Scene
    sheet: SheetMesh
    relaxed: bool  # the viscous branch at equilibrium (λv² = I4): the steady state
    free: np.ndarray  # mask of the free dofs among all nodal ones
    n_el: int
    n_qp: int  # quadrature points per element: the viscous state q has shape (n_el, n_qp)
    n_nodes: int
    element_dofs: np.ndarray
    symmetric_tangent: bool  # K is symmetric (the pressure's load stiffness vanishes), so LDLᵀ serves

    @property
    def n_free(self) -> int: ...

    @property
    def params(self) -> np.ndarray: ...  # the law's p (contractile.law.PARAMETER_NAMES)

    def viscous(self, relaxed: bool) -> bool: ...  # whether q evolves

    def full(self, u_free: np.ndarray, u_pinned: np.ndarray | None = None) -> np.ndarray: ...  # all nodal dofs

    def fiber_invariant(self, u: np.ndarray) -> np.ndarray: ...  # I4 per quadrature point

    def relaxed_log_stretch(self, u: np.ndarray) -> np.ndarray: ...  # q with the branch relaxed at u

    def evaluate(self, u_free, q_n, h, pressure, field_scale, need_tangent=True, u_pinned=None,
                 relaxed=None) -> tuple[np.ndarray, sp.csr_matrix | None, np.ndarray]: ...  # (R, K, q)

    def pressure_load_norm(self, pressure: float) -> float: ...  # |p f_p|_inf: the force scale of Newton
