/* The reduced model's integrator: the implicit integration of the generated model
 * (the FMU's component and reduced/native.py call it), one of the two implementations of the
 * model interface cx_model.h.
 *
 * Generic over the model: sizes and tables come from the generated
 * model_data.h, the residual, Jacobian, rate and outputs from CasADi's
 * generated model.c (see reduced/codegen.py). A cx_core holds no pointers, so
 * an FMU state is a plain copy of it. No global mutable state.
 */
#ifndef CONTRACTILE_SOLVER_H
#define CONTRACTILE_SOLVER_H

#include <stddef.h>

#include "model_data.h"

#define CX_LDAB (2 * CX_KL + CX_KU + 1)
#define CX_NQ1 (CX_NQ + 1) /* arrays of q sized >= 1 */

#if CX_SPARSE /* the Jacobian is not narrow-banded: the fixed-pattern sparse LU (sparse.h) serves both */
#include "sparse.h"
#define CX_PATH_SECANTS 12 /* the steps Broyden's method keeps on the sheet's load path (solver.c) */
typedef cx_sparse_lu cx_band_lu;
typedef cx_sparse_lu cx_ldl; /* of the symmetric part: its pivots are D of an LDL^T */
#else
/* A banded LU with threshold partial pivoting: row i of a holds columns i-KL .. i+KL+KU while it
 * is factored. The solve reads copies laid out for it (solver.c, band_solve): L's column k
 * (rows k+1 .. k+KL) and U's column k above the diagonal (rows k-KL-KU .. k-1), contiguous and
 * zero outside the matrix, and U's diagonal inverted. `narrow`: no row was exchanged, so that U
 * has KU diagonals above its own, not KL + KU, and the solve runs over those alone. */
typedef struct {
    double a[CX_NW * CX_LDAB];
    double lower[CX_NW * CX_KL + 1], upper[CX_NW * (CX_KL + CX_KU) + 1], inverse[CX_NW];
    int pivot[CX_NW];
    int narrow;
} cx_band_lu;

/* The stiffness' LDL^T: row i of L (L(i, i-1) .. L(i, i-KB) after D(i)) as it is factored, then
 * for the solve L's columns (rows j+1 .. j+KB, zero outside the matrix) and D inverted. */
typedef struct {
    double rows[CX_NZ * (CX_KB + 1)], columns[CX_NZ * CX_KB + 1], inverse[CX_NZ];
} cx_ldl;
#endif

/* What a host's step changes: saved as it begins, put back when it fails (cx_step, cx_advance),
 * so that a refused step leaves the state at the last accepted point. */
typedef struct {
    double t, h, h_previous, margin, margin_rate, check_drift;
    double w[CX_NW], w_previous[CX_NW], w_checked[CX_NW], jump_w[CX_NW], u[CX_NU], jump_u[CX_NU], rate[CX_NQ1];
    int rate_valid;
} cx_point;

/* Working memory, kept here rather than on the caller's stack (hosts run FMUs on threads with
 * small stacks), and left out of FMU states: the CasADi workspace, the LU of the kept Jacobian
 * (a function of the state's `jacobian`, refactored after a restore), and one call's buffers. */
typedef struct {
    cx_band_lu lu;                    /* of the state's jacobian at lu_c, when lu_ready */
    int lu_ready;
    cx_band_lu directional;           /* a factorization of its own: directional derivatives */
    double nonzeros[CX_NNZ];          /* a stage Jacobian's, or its c-coefficient's */
#if CX_SPARSE
    double entries[CX_JAC_ENTRIES];   /* the element blocks' entries, summed into a stage Jacobian's nonzeros */
#endif
    double stage_rate[CX_NQ1];        /* the rate at the last residual's w (newton: its last iterate) */
    cx_ldl ldl;                       /* the stiffness' LDL^T (stability check) */
    cx_ldl shifted;                   /* that of K - sigma M (the margin's inverse iteration) */
    cx_point saved;                   /* the point a failing step returns to */
    long long iw[CX_SZ_IW + 1];       /* CasADi workspace */
    double work[CX_SZ_W + 1];
    char message[512];
#if CX_SPARSE
    double secant[CX_PATH_SECANTS][CX_NW]; /* the sheet's load path: Broyden's steps (solver.c, path_newton) */
    double secant_length[CX_PATH_SECANTS];
#endif
} cx_scratch;

typedef struct {
    /* consistent state: w solves G(w; q, 0, u, theta) = 0 */
    double t;
    double w[CX_NW];
    double u[CX_NU];
    double theta[CX_NP];
    double w_previous[CX_NW]; /* state one accepted sub-step earlier, for the predictor */
    double w_checked[CX_NW];  /* the last state whose stability was verified: the drift is measured from it */
    double margin;            /* its pull-in margin, from the same LDL^T */
    double margin_rate;       /* how fast the margin fell per unit drift, lately */
    double check_drift;       /* the drift at which a time step verifies again */
    double jump_w[CX_NW], jump_u[CX_NU]; /* the last input-only move: state and input change (the next one's guess) */
    double rate[CX_NQ1]; /* dq/dt at w, when rate_valid: the last TR-BDF2 step's end point */
    int rate_valid;
    double h_previous;
    double h; /* next sub-step [s] */
    double rtol;
    /* the stage Jacobian at c = lu_c (its nonzeros), whose LU serves Newton while it converges fast */
    double jacobian[CX_NNZ];
    double lu_c;
    double rho; /* the last observed contraction of Newton with it */
    int lu_valid, lu_slow;
    int lu_deferred; /* the scratch LU is that of the Jacobian it replaced, to the end of the call */
    double eigenvector[CX_NZ]; /* of the margin's last inverse iteration */
    /* counters */
    long steps, rejected, factorizations, residuals, verifications, eigen_iterations, jacobians;
    cx_scratch scratch; /* last: FMU states leave it out (fmu/runtime/component.h) */
} cx_core;
#define CX_CORE_STATE_BYTES offsetof(cx_core, scratch)

#include "cx_model.h" /* cx_initialize, cx_step, cx_outputs, ... : the model interface the FMU calls */

/* Beyond it, for reduced.native; all return 0 on success, as cx_model.h's do. */
int cx_advance(cx_core* s, double t_end);
int cx_move(cx_core* s, const double* theta, const double* u_new); /* to other parameters and inputs, q held */
void cx_get_w(const cx_core* s, double* w); /* the consistent state's CX_NW unknowns, in stage order */
int cx_sample(cx_core* s, int n, const double* times, double* y); /* y: n rows of CX_NY */
int cx_follow(cx_core* s, int n, const double* times, const double* inputs, double* y, double* margin);
size_t cx_core_size(void);
/* steps, rejected steps, factorizations, residual evaluations, stability checks, margin iterations,
 * stage Jacobian evaluations */
void cx_counters(const cx_core* s, long* counts);

#endif
