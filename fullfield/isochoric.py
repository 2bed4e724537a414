"""The mean dilatations J̄_e(u) of the 3D F-bar element, their Jacobian B = ∂J̄/∂u,
and the minimum-norm move of u onto prescribed J̄ values.

With κ = 10³ μ a dilatation error of 1 % is a hydrostatic stress of 10 μ,
far above the membrane stresses. Two places meet such errors:

- A state interpolated from a coarser mesh (fullfield/sequence.py) has J̄ a
  few per cent off 1 in the rim's bending layer: its tangent has negative
  pivots, and Newton diverges. Moved onto J̄ = 1 (three Gauss–Newton
  iterations), the tangent is positive definite and the residual far smaller
  (docs/fullfield.md).
- A full Newton step changes J̄ by B du + O(du²): a linearised rotation θ
  changes J by θ². The second-order correction of SQP methods restores
  J̄(u + du) to J̄(u) + B du, so the step keeps its first-order volume change
  and loses only the spurious one (fullfield/solver.py). From an interpolated
  state Newton diverges without it and converges with it (docs/fullfield.md).

The move is δ = −Bᵀ (B Bᵀ)⁻¹ (J̄ − target), the least-squares change of the
free dofs; B Bᵀ couples elements that share a node (n_el × n_el, sparse,
symmetric positive definite once regularised). Its pattern never changes, so its
Cholesky factorization keeps its symbolic analysis and only refactors
(fullfield/linsolve.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contractile.fullfield.linsolve import Factorization
from contractile.fullfield.sheet import SheetModel

# B Bᵀ + ε diag: ε guards mean-dilatation's near-checkerboard modes (Q1/P0 is not inf-sup stable)
REGULARISATION = 1e-12


class MeanDilatation:
    """J̄_e and ∂J̄_e/∂u on the free dofs of a SolidSheet."""

    def __init__(self, model: SheetModel):
        self.model = model
        index = np.full(3 * model.n_nodes, -1)
        index[model.free] = np.arange(model.n_free)
        cols = index[model.element_dofs]
        self._keep = cols >= 0
        self._cols = cols[self._keep].astype(np.int32)  # B's CSR: row e holds element e's free dofs
        self._indptr = np.concatenate([[0], np.cumsum(self._keep.sum(axis=1))]).astype(np.int32)
        self._volume = model.w.sum(axis=1)
        self._factorization = Factorization("positive")

    def jacobian(self, u_free: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """(J̄, B): ∂J̄_e/∂u_ai = Σ_q w_q (cof F_q)_iI ∂N_a/∂X_I / V_e, cof F = J F⁻ᵀ, whose columns
        are the cross products of F's (no inverse)."""
        m = self.model
        F, J, Jbar = m.kinematics(m.full(u_free))
        c0, c1, c2 = F[..., 0], F[..., 1], F[..., 2]
        cof_T = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=-2)  # (cof F)ᵀ: rows I
        dJ = np.einsum("eq,eqai->eai", m.w / self._volume[:, None], m.G @ cof_T)
        B = sp.csr_matrix((dJ.reshape(m.n_el, 24)[self._keep], self._cols, self._indptr), shape=(m.n_el, m.n_free))
        return Jbar, B

    def project(self, u_free: np.ndarray, target: np.ndarray, iterations: int = 1) -> np.ndarray:
        """u moved onto J̄ = target by `iterations` Gauss–Newton steps of least change."""
        u = u_free
        for _ in range(iterations):
            Jbar, B = self.jacobian(u)
            A = (B @ B.T).tocsr()
            A.setdiag(A.diagonal() + REGULARISATION * A.diagonal().max())  # the diagonal is in the pattern
            u = u - B.T @ self._factorization.factor(A).solve(Jbar - target)
        return u

    def second_order_correction(self, u_free: np.ndarray, du: np.ndarray) -> np.ndarray:
        """u + du with J̄ restored to its linearised value J̄(u) + B du."""
        Jbar, B = self.jacobian(u_free)
        return self.project(u_free + du, Jbar + B @ du)
