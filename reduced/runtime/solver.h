/* The reduced model's integrator: the implicit integration of the generated model
 * (the FMU's component and reduced/native.py call it).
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

/* A banded LU with partial pivoting: row i of a holds columns i-KL .. i+KL+KU; last[k] is
 * the last nonzero column of U's row k (pivoting fills up to KL+KU, often less). */
typedef struct {
    double a[CX_NW * CX_LDAB];
    int pivot[CX_NW];
    int last[CX_NW];
} cx_band_lu;

/* What a host's step changes: saved as it begins, put back when it fails (cx_step, cx_advance),
 * so that a refused step leaves the state at the last accepted point. */
typedef struct {
    double t, h, h_previous, margin, margin_rate, check_drift;
    double w[CX_NW], w_previous[CX_NW], w_checked[CX_NW], jump_w[CX_NW], u[CX_NU], jump_u[CX_NU], rate[CX_NQ1];
    int rate_valid;
} cx_point;

/* Working memory of one call, kept here rather than on the caller's stack (hosts run FMUs on
 * threads with small stacks): its content between calls means nothing. */
typedef struct {
    cx_band_lu lu;                    /* a factorization of its own: directional derivatives */
    double nonzeros[CX_NNZ];          /* the stage Jacobian's */
    double ldl[CX_NZ * (CX_KB + 1)];  /* the stiffness' LDL^T (stability check, margin) */
    cx_point saved;                   /* the point a failing step returns to */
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
    /* factorization of the stage Jacobian, reused while Newton converges fast */
    cx_band_lu lu;
    double lu_c;
    double rho; /* the last observed contraction of Newton with it */
    int lu_valid, lu_slow;
    double eigenvector[CX_NZ]; /* of the margin's last inverse iteration */
    /* counters */
    long steps, rejected, factorizations, residuals, verifications, eigen_iterations;
    /* CasADi workspace */
    long long iw[CX_SZ_IW + 1];
    double work[CX_SZ_W + 1];
    char message[512];
    cx_scratch scratch; /* last: FMU states leave it out (fmu/runtime/component.h) */
} cx_core;
#define CX_CORE_STATE_BYTES offsetof(cx_core, scratch)

/* All return 0 on success; otherwise message holds the reason, and the state (t, w, u and the
 * stability check's) is the one before the call. */
int cx_initialize(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol);
int cx_equilibrate(cx_core* s, const double* u_new);
int cx_advance(cx_core* s, double t_end);
/* The inputs change to u_new now and hold until t_end: a host's step (solver.c). */
int cx_step(cx_core* s, const double* u_new, double t_end);
int cx_outputs(cx_core* s, double* y); /* CX_NY values, y[CX_OUT_...] (reduced.ladder.OUTPUT_NAMES) */
/* The pull-in margin at the last verified state, within STABILITY_DRIFT (solver.c) of the current one. */
int cx_margin(const cx_core* s, double* margin);
int cx_rate(cx_core* s, double* rate); /* dq/dt [1/s] at the consistent state */
int cx_set_q(cx_core* s, const double* q); /* Model Exchange: states from the integrator, then re-equilibrate */
int cx_move(cx_core* s, const double* theta, const double* u_new); /* to other parameters and inputs, q held */
void cx_get_q(const cx_core* s, double* q);
void cx_get_w(const cx_core* s, double* w); /* the consistent state's CX_NW unknowns, in stage order */
int cx_directional(cx_core* s, const double* dq, const double* du, double* dy, double* drate); /* dy: CX_NY */
int cx_sample(cx_core* s, int n, const double* times, double* y); /* y: n rows of CX_NY */
int cx_follow(cx_core* s, int n, const double* times, const double* inputs, double* y, double* margin);
size_t cx_core_size(void);
const char* cx_message(const cx_core* s);
/* steps, rejected steps, factorizations, residual evaluations, stability checks, margin iterations */
void cx_counters(const cx_core* s, long* counts);

#endif
