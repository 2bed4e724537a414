/* A fixed-pattern sparse LU without pivoting, for models whose Jacobian is not narrow-banded
 * (the sheet rung, reduced/sheet_codegen.py). The ordering and the fill are computed once in
 * Python and emitted into model_data.h (CX_SPARSE):
 *   CX_SP_ORDER[k]      the original index of permuted row/column k;
 *   CX_SP_ROW_PTR, CX_SP_COLUMN, CX_SP_DIAG: the filled pattern of the permuted matrix in CSR
 *                       (columns ascending in each row; row i's diagonal at CX_SP_DIAG[i]);
 *   CX_SP_POSITION[n], CX_SP_POSITION_T[n]: where Jacobian nonzero n (CX_JAC_ROW[n], CX_JAC_COL[n])
 *                       and its transpose's entry sit in it;
 *   CX_SP_STIFFNESS[n]  1 where nonzero n belongs to the stiffness K (an equilibrium row, a column other
 *                       than a viscous state q); CX_SP_Q_DIAG[i]: where q_i's diagonal sits;
 *   CX_SP_GROUP[g]      the first row of group g of consecutive rows with the same pattern (CX_SP_GROUPS
 *                       of them, at most CX_SP_GROUP_MAX rows each; CX_SP_GROUP[CX_SP_GROUPS] = CX_NW).
 * L (unit diagonal) and U share that storage. No allocation: the caller owns the struct. */
#ifndef CONTRACTILE_SPARSE_H
#define CONTRACTILE_SPARSE_H

#include "model_data.h"

typedef struct {
    double value[CX_SP_NNZ];
    double inverse[CX_NW]; /* U's diagonal inverted */
    double dense[CX_NW * CX_SP_GROUP_MAX]; /* a group of rows while it is factored, zero between */
} cx_sparse_lu;

/* lu := the LU of the matrix whose nonzeros (CX_JAC_ROW/COL order) are `nonzeros`; symmetric != 0:
 * of its stiffness block's symmetric part (K + K^T)/2, minus sigma weight[i] on the diagonal, with
 * the identity in the viscous states' rows and columns. Returns 0, or -1 at a
 * zero or non-finite pivot; *positive is set to whether every pivot is > 0 (for the symmetric part:
 * positive definite, Sylvester), when positive is not NULL. */
int cx_sparse_factor(cx_sparse_lu* lu, const double* nonzeros, int symmetric, double sigma, const double* weight,
                     int* positive);
/* x := (LU)^-1 x */
void cx_sparse_solve(const cx_sparse_lu* lu, double* x);

#endif
