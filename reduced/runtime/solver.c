/* The reduced model's integrator, carried by the FMU and by reduced.native: simplified
 * Newton on a banded Jacobian, continuation in the loads, and TR-BDF2 with error
 * control for the viscous states.
 *
 * Stage residual (reduced/codegen.py): G(w; b, c, u, theta) =
 *   [ grad Pi / (mu H R) ; q - b - c rate(w) ].
 * TR-BDF2 (gamma = 2 - sqrt 2), both stages with c = (gamma/2) h:
 *   q_g   = q_n + (gamma h / 2)(f_n + f_g)                    (trapezoid)
 *   q_n+1 = (q_g - (1-gamma)^2 q_n)/(gamma (2-gamma)) + c f_n+1 (BDF2)
 * local error ~ 2 k h [f_n/gamma - f_g/(gamma(1-gamma)) + f_n+1/(1-gamma)],
 * k = (-3 gamma^2 + 4 gamma - 2)/(12 (2 - gamma))  (Hosea & Shampine 1996).
 */
#include "solver.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#define GAMMA (2.0 - 1.4142135623730951)
#define MAX_NEWTON 20
#define SMALLEST_HOMOTOPY_STEP 1e-7
/* The stability of the stiffness (a Jacobian evaluation and an LDL^T) is verified
 * again once the scaled state has moved check_drift (max norm) since the last verified
 * one: the drift at which the margin, falling at the fastest rate seen lately, could have
 * lost MARGIN_LOSS of itself, between SMALLEST_DRIFT (at a limit point) and LARGEST_DRIFT,
 * and at most STABILITY_DRIFT along a jump's continuation or before a rate is known. The
 * margin reported (that of the last verified state) is then within MARGIN_LOSS of the
 * current state's, as long as the rate does not grow more than twofold between checks
 * (it fades by half at each). */
#define STABILITY_DRIFT 1e-3
#define LARGEST_DRIFT 2e-2
#define SMALLEST_DRIFT 1e-7
#define MARGIN_LOSS 0.05
#define SHIFT 0.9
/* The stage Jacobian differs from one at another c only in the viscous rows, by
 * (c - c') d(rate)/dw with d(rate)/dq ~ 1/eta: a factorization at c' serves a correction
 * at c while |c - c'| <= C_REUSE eta (contraction ~ C_REUSE). cx_step corrects its guess
 * of the state after an input change (c = 0) with the integrator's; an equilibrium solved
 * to convergence (a jump, outputs read before the step) takes a factorization at its own
 * c, so that it converges quadratically and its outputs are as exact as its tolerance. */
#define C_REUSE 0.05
/* A kept factorization that contracts slower than this is refreshed at the next solve:
 * a factorization costs a few residuals, and a fresh one saves about two per solve. */
#define LU_SLOW 0.05

#define A(a, i, j) (a)[(i) * CX_LDAB + ((j) - (i) + CX_KL)]

static int imin(int a, int b) { return a < b ? a : b; }
/* fmax for the loops a step runs through (libm's is a call): a NaN in b is passed over, as
 * fmax does; the callers check what they got for finiteness. */
static double larger(double a, double b) { return b > a ? b : a; }

static double newton_tolerance(const cx_core* s) {
    double tol = 1e-3 * s->rtol;
    return tol < 1e-13 ? 1e-13 : (tol > 1e-8 ? 1e-8 : tol);
}

static int all_finite(const double* v, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* G(w; b, c, u, theta) into g, and the viscous rate at w, which G's q rows hold, into scratch.stage_rate. */
static int eval_residual(cx_core* s, const double* w, const double* b, double c, const double* u,
                         const double* theta, double* g) {
    const double* arg[CX_SZ_ARG + 1] = {w, b, &c, u, theta};
    double* res[CX_SZ_RES + 1] = {g, s->scratch.stage_rate};
    s->residuals++;
    if (gen_residual(arg, res, s->scratch.iw, s->scratch.work, 0)) return -1;
    return all_finite(g, CX_NW) ? 0 : -1;
}

#define CX_KW (CX_KL + CX_KU) /* U's width above the diagonal, pivoting's fill included */
#if defined(__GNUC__) /* GCC and Clang: unroll the band's fixed-length loops, which -O2 leaves rolled */
#define UNROLLED _Pragma("GCC unroll 32")
#else
#define UNROLLED
#endif

#if !CX_SPARSE
/* The diagonal a_kk serves as the pivot while, for every row i it eliminates, the 2x2 principal
 * minor of k and i is dominated by its diagonal, |a_kk a_ii| >= |a_ik a_ki|: the update of a_ii,
 * a_ik a_ki / a_kk, is then at most a_ii itself. That holds for every pair of a positive definite
 * matrix, whatever the unknowns' scales, so that the stage Jacobian (its stiffness block positive
 * definite at a stable state, its viscous rows near the identity) needs no row exchange; otherwise
 * the column's largest entry is the pivot (partial pivoting). Without an exchange U keeps the
 * band's KU diagonals, and the factorization and the solves run over them alone, not over KL + KU
 * (docs/fmu.md, "Where the time goes"). */
static int diagonal_serves(const double* a, int k, int last) {
    const double akk = fabs(A(a, k, k));
    for (int i = k + 1; i <= last; ++i)
        if (!(akk * fabs(A(a, i, i)) >= fabs(A(a, i, k) * A(a, k, i)))) return 0;
    return akk > 0.0;
}

/* Row i's update by row k over the band's fixed width W (W = KU before any exchange, KW after). */
#define ELIMINATE(W)                                                    \
    for (int i = k + 1; i <= last; ++i) {                               \
        double* restrict row_i = &A(a, i, k);                           \
        const double m = row_i[0] * inverse;                            \
        l[i - k - 1] = m;                                               \
        if (m != 0.0) {                                                 \
            row_i[0] = m;                                               \
            UNROLLED for (int j = 1; j <= (W); ++j) row_i[j] -= m * row_k[j]; \
        }                                                               \
    }

/* LU with threshold partial pivoting inside the band; row i holds columns i-KL .. i+KL+KU. Then
 * the copies the solve reads (solver.h). */
static int band_factor(cx_band_lu* lu) {
    double* a = lu->a;
    lu->narrow = 1;
    for (int k = 0; k < CX_NW; ++k) {
        int last = imin(k + CX_KL, CX_NW - 1), p = k;
        if (!diagonal_serves(a, k, last)) {
            double largest = fabs(A(a, k, k));
            for (int i = k + 1; i <= last; ++i)
                if (fabs(A(a, i, k)) > largest) largest = fabs(A(a, i, k)), p = i;
            if (!(largest > 0.0)) return -1;
        }
        lu->pivot[k] = p;
        if (!isfinite(A(a, p, k))) return -1;
        /* rows k and p, and the updates below, over the band's full width KW: past the matrix's
         * last column the band's storage holds zeros, which stay zero */
        double* restrict row_k = &A(a, k, k);
        if (p != k) {
            double* restrict row_p = &A(a, p, k);
            UNROLLED for (int j = 0; j <= CX_KW; ++j) {
                double tmp = row_k[j];
                row_k[j] = row_p[j];
                row_p[j] = tmp;
            }
            lu->narrow = 0;
        }
        const double inverse = 1.0 / row_k[0];
        double* l = lu->lower + k * CX_KL;
        for (int i = 0; i < CX_KL; ++i) l[i] = 0.0;
        if (lu->narrow) { /* rows k .. k+KL hold nothing right of column k+KU */
            ELIMINATE(CX_KU)
        } else {
            ELIMINATE(CX_KW)
        }
        lu->inverse[k] = inverse;
    }
    for (int k = 0; k < CX_NW; ++k) /* U's column k, rows k-KW .. k-1 (without an exchange: k-KU .. k-1) */
        for (int m = lu->narrow ? CX_KW - CX_KU : 0; m < CX_KW; ++m) {
            int i = k - CX_KW + m;
            lu->upper[k * CX_KW + m] = i >= 0 ? A(a, i, k) : 0.0;
        }
    return 0;
}

/* x := (LU)^-1 x, column by column in both sweeps, in a copy padded with zeros (KW before, KL
 * after): every column's update has the band's fixed length and no reduction, so that the
 * compiler unrolls and vectorizes it. Without a row exchange, U's columns have KU entries above
 * the diagonal (the last KU of their KW) and no row is swapped. */
static void band_solve(const cx_band_lu* restrict lu, double* restrict x) {
    double y[CX_KW + CX_NW + CX_KL], *restrict v = y + CX_KW;
    for (int i = 0; i < CX_KW; ++i) y[i] = 0.0;
    for (int i = 0; i < CX_KL; ++i) v[CX_NW + i] = 0.0;
    memcpy(v, x, sizeof(double) * CX_NW);
    if (lu->narrow) {
        for (int k = 0; k < CX_NW; ++k) {
            const double vk = v[k], *restrict l = lu->lower + k * CX_KL;
            UNROLLED for (int i = 0; i < CX_KL; ++i) v[k + 1 + i] -= l[i] * vk;
        }
        for (int k = CX_NW - 1; k >= 0; --k) {
            const double vk = v[k] * lu->inverse[k], *restrict u = lu->upper + k * CX_KW + (CX_KW - CX_KU);
            v[k] = vk;
            UNROLLED for (int m = 0; m < CX_KU; ++m) v[k - CX_KU + m] -= u[m] * vk;
        }
    } else {
        for (int k = 0; k < CX_NW; ++k) {
            const int p = lu->pivot[k];
            const double vk = v[p], *restrict l = lu->lower + k * CX_KL;
            v[p] = v[k];
            v[k] = vk;
            UNROLLED for (int i = 0; i < CX_KL; ++i) v[k + 1 + i] -= l[i] * vk;
        }
        for (int k = CX_NW - 1; k >= 0; --k) {
            const double vk = v[k] * lu->inverse[k], *restrict u = lu->upper + k * CX_KW;
            v[k] = vk;
            UNROLLED for (int m = 0; m < CX_KW; ++m) v[k - CX_KW + m] -= u[m] * vk;
        }
    }
    memcpy(x, v, sizeof(double) * CX_NW);
}

#endif

/* The stage Jacobian's nonzeros at w and c (b does not enter it). Its equilibrium rows do
 * not depend on c: their z columns are the stiffness K at q held, whatever c. */
static int jacobian(cx_core* s, const double* w, double c, const double* u, const double* theta, double* nonzeros) {
    double q[CX_NQ1];
    for (int i = 0; i < CX_NQ; ++i) q[i] = w[CX_Q_INDEX[i]];
    const double* arg[CX_SZ_ARG + 1] = {w, q, &c, u, theta};
    s->jacobians++;
#if CX_SPARSE /* the element blocks' scaled entries, each summed into its nonzero (reduced/sheet_codegen.py) */
    double* entries = s->scratch.entries;
    double* res[CX_SZ_RES + 1] = {entries};
    if (gen_jacobian_entries(arg, res, s->scratch.iw, s->scratch.work, 0)) return -1;
    memset(nonzeros, 0, sizeof(double) * CX_NNZ);
    for (int k = 0; k < CX_JAC_ENTRIES; ++k) nonzeros[CX_JAC_TARGET[k]] += entries[k];
    return all_finite(nonzeros, CX_NNZ) ? 0 : -1;
#else
    double* res[CX_SZ_RES + 1] = {nonzeros};
    return gen_jacobian(arg, res, s->scratch.iw, s->scratch.work, 0) || !all_finite(nonzeros, CX_NNZ) ? -1 : 0;
#endif
}

#if CX_SPARSE
static void band_solve(const cx_band_lu* lu, double* x) { cx_sparse_solve(lu, x); }

static int lu_of(cx_core* s, cx_band_lu* lu, const double* nonzeros) {
    s->factorizations++;
    return cx_sparse_factor(lu, nonzeros, 0, 0.0, CX_WEIGHT, NULL);
}
#else
static int lu_of(cx_core* s, cx_band_lu* lu, const double* nonzeros) {
    s->factorizations++;
    memset(lu->a, 0, sizeof lu->a);
    for (int k = 0; k < CX_NNZ; ++k) A(lu->a, CX_JAC_ROW[k], CX_JAC_COL[k]) = nonzeros[k];
    return band_factor(lu);
}
#endif

/* The stage Jacobian at w, LU-factored into lu. */
static int factor_into(cx_core* s, cx_band_lu* lu, const double* w, double c, const double* u, const double* theta) {
    double* nonzeros = s->scratch.nonzeros;
    return jacobian(s, w, c, u, theta, nonzeros) ? -1 : lu_of(s, lu, nonzeros);
}

/* At the start of a call that may solve: a deferred refresh of the kept Jacobian (keep) takes effect. */
static void begin(cx_core* s) {
    if (!s->lu_deferred) return;
    s->lu_deferred = s->scratch.lu_ready = s->lu_slow = 0;
    s->rho = LU_SLOW; /* not yet observed */
}

/* The kept Jacobian's LU, in the scratch memory: factored again after a restore (cx_restored),
 * from the same nonzeros, so that a restored state continues bit for bit. */
static int kept_lu(cx_core* s) {
    if (s->scratch.lu_ready) return 0;
    if (lu_of(s, &s->scratch.lu, s->jacobian)) return -1;
    s->scratch.lu_ready = 1;
    return 0;
}

/* The kept Jacobian becomes `nonzeros` (a Jacobian at c); its LU, the integrator's, is factored
 * when a correction first needs it (kept_lu). `defer`: the LU of the one it replaces, if there
 * is one, serves to the end of this call, and the new one's is factored in the next (begin). */
static void keep(cx_core* s, const double* nonzeros, double c, int defer) {
    s->lu_deferred = defer && s->scratch.lu_ready;
    if (!s->lu_deferred) { /* the new one serves now; while deferred, the old one's contraction stays */
        s->scratch.lu_ready = s->lu_slow = 0;
        s->rho = LU_SLOW; /* not yet observed */
    }
    if (nonzeros != s->jacobian) memcpy(s->jacobian, nonzeros, sizeof s->jacobian);
    s->lu_c = c;
    s->lu_valid = 1;
}

/* The integrator's factorization, kept across Newton calls: the stage Jacobian at w. */
static int factor(cx_core* s, const double* w, double c, const double* u, const double* theta) {
    s->lu_valid = 0;
    if (jacobian(s, w, c, u, theta, s->jacobian)) return -1;
    keep(s, s->jacobian, c, 0);
    return kept_lu(s);
}

/* The kept Jacobian moved to another c: J(c) = J(lu_c) + (c - lu_c) dJ/dc, with dJ/dc (the q
 * rows' -d(rate)/dw) at w, a fraction of a Jacobian's cost; the equilibrium rows stay. */
static int move_c(cx_core* s, const double* w, double c, const double* u, const double* theta) {
    const double* arg[CX_SZ_ARG + 1] = {w, u, theta};
    double *dj = s->scratch.nonzeros, *res[CX_SZ_RES + 1] = {dj};
    s->lu_valid = 0;
    if (gen_jacobian_c(arg, res, s->scratch.iw, s->scratch.work, 0) || !all_finite(dj, CX_NNZ)) return -1;
    for (int k = 0; k < CX_NNZ; ++k) s->jacobian[k] += (c - s->lu_c) * dj[k];
    keep(s, s->jacobian, c, 0);
    return kept_lu(s);
}

#if CX_SPARSE
/* The unpivoted LU of the symmetric part of K - sigma M (the stiffness block of the Jacobian's
 * nonzeros, the identity in the q rows and columns: sparse.h); 1 when every pivot is positive,
 * as the banded ldl_of below. */
static int ldl_of(const double* nonzeros, double sigma, cx_ldl* ldl) {
    int positive = 0;
    return cx_sparse_factor(ldl, nonzeros, 1, sigma, CX_WEIGHT, &positive) == 0 && positive;
}

/* x := K^-1 x (CX_NZ values): solved in the whole w with q's parts 0, which K's block stays apart from. */
static void ldl_solve(const cx_ldl* ldl, double* x) {
    double whole[CX_NW] = {0.0};
    for (int i = 0; i < CX_NZ; ++i) whole[CX_Z_ROWS[i]] = x[i];
    cx_sparse_solve(ldl, whole);
    for (int i = 0; i < CX_NZ; ++i) x[i] = whole[CX_Z_ROWS[i]];
}
#else
#define KW (CX_KB + 1)
#define KL_(k, i, j) (k)[(i) * KW + (i) - (j)] /* L(i, j), j < i; D(i) at KL_(k, i, i) */

/* The stiffness K = d(equilibrium)/d(membrane unknowns) at q held, the z block of the stage
 * Jacobian's nonzeros: symmetric (a Hessian of Pi, scaled alike on both sides), banded.
 * The unpivoted LDL^T of K - sigma M goes into ldl; returns 1 when every pivot is positive,
 * i.e. it is positive definite (Sylvester): for sigma = 0, the state is a stable equilibrium;
 * 0 at a saddle or a limit point (or, sigma > 0, an eigenvalue below sigma). */
static int ldl_of(const double* nonzeros, double sigma, cx_ldl* ldl) {
    double* k = ldl->rows;
    memset(k, 0, sizeof ldl->rows);
    for (int n = 0; n < CX_NNZ; ++n)
        if (CX_K_POSITION[n] >= 0) k[CX_K_POSITION[n]] = nonzeros[n];
    for (int i = 0; i < CX_NZ && sigma != 0.0; ++i) KL_(k, i, i) -= sigma * CX_WEIGHT[CX_Z_ROWS[i]];
    for (int i = 0; i < CX_NZ; ++i) {
        int first = i - CX_KB < 0 ? 0 : i - CX_KB;
        double d = KL_(k, i, i), ld[CX_KB + 1]; /* ld[j - first] = L(i, j) D(j) */
        for (int j = first; j < i; ++j) { /* L(i, j) D(j) = K(i, j) - sum_p L(i, p) D(p) L(j, p) */
            double sum = KL_(k, i, j);
            for (int p = first; p < j; ++p) sum -= ld[p - first] * KL_(k, j, p);
            const double l = sum * ldl->inverse[j];
            ld[j - first] = sum;
            KL_(k, i, j) = l;
            d -= l * sum; /* D(i) = K(i, i) - sum_j L(i, j)^2 D(j) */
        }
        if (!(d > 0.0)) return 0;
        KL_(k, i, i) = d;
        ldl->inverse[i] = 1.0 / d;
    }
    for (int j = 0; j < CX_NZ; ++j)
        for (int m = 0; m < CX_KB; ++m) ldl->columns[j * CX_KB + m] = j + 1 + m < CX_NZ ? KL_(k, j + 1 + m, j) : 0.0;
    return 1;
}
#endif

static double smallest_eigenvalue(cx_core* s, const cx_ldl* k, double sigma);

#if CX_DIRECTORS
/* How far w is from the last verified state: the max norm of the scaled unknowns, a director's
 * components (a, b) weighted by H / (2 L), the move they give the faces through the half thickness
 * in units of L, as the positions' are (reduced/sheet_codegen.py; docs/fmu.md, "The stability
 * check's drift"). */
static double drift(const cx_core* s, const double* w, const double* theta) {
    const double director = theta[CX_THETA_THICKNESS] / (2.0 * theta[CX_THETA_HALF_LENGTH]);
    double d = 0.0;
    for (int i = 0; i < CX_NW; ++i) d = larger(d, fabs(w[i] - s->w_checked[i]) * (CX_DIRECTOR[i] ? director : 1.0));
    return d;
}
#else
static double drift(const cx_core* s, const double* w, const double* theta) {
    double d = 0.0;
    (void)theta;
    for (int i = 0; i < CX_NW; ++i) d = larger(d, fabs(w[i] - s->w_checked[i]));
    return d;
}
#endif

/* Is w a stable equilibrium at (u, theta)? When it is, it becomes the reference the drift
 * is measured from, its pull-in margin is computed from the same LDL^T, and the same Jacobian
 * (at the kept c) becomes the integrator's. Its LU is factored by the next correction that
 * needs it; with `defer` (a host's step checking its guess), far from a limit point (the cap
 * LARGEST_DRIFT, not the margin, sets the next check), in the next call, so that the step that
 * pays for the check pays for no LU. Near a limit point a stale Jacobian makes the first
 * correction's contraction estimate optimistic, and the accepted states miss their tolerance
 * (tests/test_fmu_recovery.py; docs/fmu.md, "Where the time goes"). */
static int verify(cx_core* s, const double* w, const double* u, const double* theta, int defer) {
    cx_ldl* k = &s->scratch.ldl;
    double* nonzeros = s->scratch.nonzeros;
    double c = s->lu_valid ? s->lu_c : 0.0, moved = drift(s, w, theta), before = s->margin;
    s->verifications++;
    if (jacobian(s, w, c, u, theta, nonzeros)) return 0;
    /* inverse iteration shifted to SHIFT times the last margin, when K - sigma M is still positive
     * definite (no eigenvalue fell below sigma): it converges at (lambda_1 - sigma)/(lambda_2 - sigma)
     * per iteration, not lambda_1/lambda_2. Then K = (K - sigma M) + sigma M is positive definite too
     * (M, the nodal area fractions, is nonnegative): the state is stable without K's own LDL^T,
     * which otherwise decides, and the iteration runs unshifted from it */
    double sigma = before > 0.0 ? SHIFT * before : 0.0;
    if (sigma > 0.0 && !ldl_of(nonzeros, sigma, &s->scratch.shifted)) sigma = 0.0;
    if (sigma == 0.0 && !ldl_of(nonzeros, 0.0, k)) return 0;
    memcpy(s->w_checked, w, sizeof s->w_checked);
    s->margin = smallest_eigenvalue(s, sigma > 0.0 ? &s->scratch.shifted : k, sigma);
    /* how fast the margin falls per unit drift: the fastest seen lately (it fades by half at
     * each check), so that the next check comes before the margin can have lost MARGIN_LOSS */
    double rate = moved > 0.0 && before > 0.0 ? fabs(s->margin - before) / moved : 0.0;
    s->margin_rate = fmax(rate, 0.5 * s->margin_rate);
    s->check_drift = s->margin_rate > 0.0 ? MARGIN_LOSS * s->margin / s->margin_rate : STABILITY_DRIFT;
    int near_limit = s->check_drift < LARGEST_DRIFT; /* the margin, not the cap, sets the next check */
    s->check_drift = fmin(LARGEST_DRIFT, fmax(SMALLEST_DRIFT, s->check_drift));
    keep(s, nonzeros, c, defer && !near_limit);
    return 1;
}


#if !CX_SPARSE
/* x := K^-1 x with K = L D L^T from ldl_of: both sweeps column by column on a copy padded
 * with KB zeros at each end, fixed-length updates with no reduction (as band_solve). */
static void ldl_solve(const cx_ldl* restrict ldl, double* restrict x) {
    double y[CX_KB + CX_NZ + CX_KB] = {0.0}, *restrict v = y + CX_KB;
    memcpy(v, x, sizeof(double) * CX_NZ);
    for (int j = 0; j < CX_NZ; ++j) {
        const double vj = v[j], *restrict l = ldl->columns + j * CX_KB;
        UNROLLED for (int m = 0; m < CX_KB; ++m) v[j + 1 + m] -= l[m] * vj;
    }
    for (int j = 0; j < CX_NZ; ++j) v[j] *= ldl->inverse[j];
    for (int j = CX_NZ - 1; j >= 0; --j) { /* L^T: row j of L holds column j of L^T */
        const double vj = v[j], *restrict l = ldl->rows + j * KW + 1;
        UNROLLED for (int m = 0; m < CX_KB; ++m) v[j - 1 - m] -= l[m] * vj;
    }
    memcpy(x, v, sizeof(double) * CX_NZ);
}
#endif

/* One Newton correction with the kept factorization: w -= J^-1 G(w); *norm = its max norm. */
static int correct(cx_core* s, double* w, const double* b, double c, const double* u, const double* theta,
                   double* norm) {
    double g[CX_NW];
    if (eval_residual(s, w, b, c, u, theta, g) || kept_lu(s)) return -1;
    band_solve(&s->scratch.lu, g);
    *norm = 0.0;
    for (int i = 0; i < CX_NW; ++i) {
        w[i] -= g[i];
        *norm = larger(*norm, fabs(g[i]));
    }
    return isfinite(*norm) ? 0 : -1;
}

/* Simplified Newton on G(w; b, c, u, theta) = 0 from w (overwritten). The
 * factorization is kept across calls; it is refreshed at the current iterate
 * when c moved or the contraction is slower than 1/2, and the solve fails only
 * when a step with a Jacobian of its own iterate diverges, or after
 * MAX_NEWTON corrections. Converged when the max-norm correction <= tolerance. */
static int newton(cx_core* s, double* w, const double* b, double c, const double* u, const double* theta) {
    /* a stage of a time step (c > 0) needs its q to 1e-2 rtol, well below the error control's
     * rtol; an equilibrium (c = 0: steady states, the outputs after an input change) 1e-3 rtol */
    double previous = INFINITY, tol = (c > 0.0 ? 10.0 : 1.0) * newton_tolerance(s);
    int exact = 0; /* the factorization belongs to the current iterate */
    /* a stage at another c moves the kept Jacobian there; an equilibrium (c = 0) solved to
     * convergence takes a Jacobian of its own iterate, so that it converges quadratically and its
     * outputs are as exact as its tolerance (directional derivatives by differences, tested) */
    int moved = fabs(c - s->lu_c) > 0.3 * fmax(c, s->lu_c);
    if (s->lu_valid && !s->lu_slow && moved && c > 0.0) {
        if (move_c(s, w, c, u, theta)) return -1;
    } else if (s->lu_valid && (moved || kept_lu(s)))
        s->lu_valid = 0; /* an equilibrium after a stage, or a kept Jacobian that is singular: a fresh one */
    if (!s->lu_valid || s->lu_slow) {
        if (factor(s, w, c, u, theta)) return -1;
        exact = 1;
    }
    for (int it = 0; it < MAX_NEWTON; ++it) {
        double norm;
        if (correct(s, w, b, c, u, theta, &norm)) return -1;
        /* converged when the correction is within the tolerance; a stage of a time step also
         * when the error the correction leaves at the contraction rho (at most rho/(1 - rho)
         * times the correction) is, with rho at its first correction the last solve's with
         * this factorization, when that contracted fast. Near a limit point that estimate is
         * optimistic (the slow mode contracts slower than the last solve showed): the accepted
         * states stay within the tolerance, not within 1e-2 of it (docs/fmu.md). An
         * equilibrium, whose state the outputs read, takes no estimate. */
        double rho = it > 0 ? norm / previous : (s->rho <= LU_SLOW ? s->rho : 1.0);
        if (it > 0) s->rho = rho;
        if (norm <= tol || (c > 0.0 && rho < 0.5 && norm * rho / (1.0 - rho) <= tol)) {
            s->lu_slow = it > 0 && rho > LU_SLOW; /* the next solve starts with a fresh factorization */
            return 0;
        }
        int used_exact = exact;
        exact = 0;
        if (used_exact && norm > previous) return -1; /* diverges even with its own Jacobian */
        /* a slow contraction takes a Jacobian of the iterate; not the first correction with one,
         * whose size is the distance left, not a contraction of the last (stale) correction */
        if (norm > 0.5 * previous && !used_exact) {
            if (factor(s, w, c, u, theta)) return -1;
            exact = 1;
        }
        previous = norm;
    }
    return -1;
}

/* Full Newton (a fresh Jacobian every iteration, no divergence test) on the equilibrium at
 * (q held, u, theta) from a guess that is close but not converged: the load path's start
 * (Hencky's paraboloid, within 0.3 %, but with no twist), where the soft twist mode makes the
 * first iterations grow the residual before they converge (11 iterations, spiral 45 deg). */
#define MAX_POLISH 50
static int polish(cx_core* s, double* w, const double* q, const double* u, const double* theta) {
    double norm, tol = newton_tolerance(s);
    for (int it = 0; it < MAX_POLISH; ++it) {
        if (factor(s, w, 0.0, u, theta) || correct(s, w, q, 0.0, u, theta, &norm)) return -1;
        if (norm <= tol) return 0;
    }
    return -1;
}

static void q_of(const double* w, double* q) {
    for (int i = 0; i < CX_NQ; ++i) q[i] = w[CX_Q_INDEX[i]];
}

/* Continuation of the equilibrium (c = 0) in tau from (q, u, theta) of the
 * consistent state to the targets; the state changes only on success. */
/* The last move's state change per its input change, projected on the new input change
 * (inputs scaled by their size): the first guess of a move whose inputs keep moving the
 * same way, as a sampled smooth signal does. 0 when nothing is known. */
static double jump_scale(const cx_core* s, const double* u0, const double* u_new) {
    double along = 0.0, norm = 0.0;
    for (int i = 0; i < CX_NU; ++i) {
        double scale = fabs(u0[i]) + fabs(u_new[i]) + fabs(s->jump_u[i]);
        if (scale == 0.0) continue; /* an input that is and was 0 */
        along += (u_new[i] - u0[i]) * s->jump_u[i] / (scale * scale);
        norm += s->jump_u[i] * s->jump_u[i] / (scale * scale);
    }
    return norm > 0.0 ? along / norm : 0.0;
}

/* A change like the last one, in the direction and size (jump_scale): its state change is a guess. */
static int like_the_last(double along) { return fabs(along) >= 0.25 && fabs(along) <= 4.0; }

/* A change smaller than the last one and along it (what crosses its direction within a tenth of
 * the change, inputs scaled as in jump_scale), as a sampled smooth signal makes at its turning
 * points and after a jump: a fraction of the last state change is a guess too. */
static int a_fraction_of_the_last(const cx_core* s, const double* u0, const double* u_new, double along) {
    double across = 0.0, change = 0.0;
    if (!(along != 0.0 && fabs(along) < 0.25)) return 0;
    for (int i = 0; i < CX_NU; ++i) {
        double scale = fabs(u0[i]) + fabs(u_new[i]) + fabs(s->jump_u[i]), d = u_new[i] - u0[i];
        if (scale == 0.0) continue;
        across += (d - along * s->jump_u[i]) * (d - along * s->jump_u[i]) / (scale * scale);
        change += d * d / (scale * scale);
    }
    return across <= 1e-2 * change;
}

static int move_to(cx_core* s, const double* q_new, const double* u_new, const double* theta_new) {
    double q0[CX_NQ1], u0[CX_NU], th0[CX_NP], w[CX_NW], trial[CX_NW];
    double qt[CX_NQ1], ut[CX_NU], tht[CX_NP], tau = 0.0, step = 1.0, checked[CX_NW], margin = s->margin;
    double margin_rate = s->margin_rate, check_drift = s->check_drift;
    int unstable = 0;
    memcpy(checked, s->w_checked, sizeof checked); /* restored if the move fails */
    q_of(s->w, q0);
    memcpy(u0, s->u, sizeof u0);
    memcpy(th0, s->theta, sizeof th0);
    memcpy(w, s->w, sizeof w);
    int inputs_only = memcmp(th0, theta_new, sizeof th0) == 0;
    for (int i = 0; i < CX_NQ && inputs_only; ++i) inputs_only = q0[i] == q_new[i];
    double along = inputs_only ? jump_scale(s, u0, u_new) : 0.0;
    int guess = like_the_last(along);
    while (tau < 1.0) {
        double target = fmin(1.0, tau + step);
        for (int i = 0; i < CX_NQ; ++i) qt[i] = q0[i] + target * (q_new[i] - q0[i]);
        for (int i = 0; i < CX_NU; ++i) ut[i] = u0[i] + target * (u_new[i] - u0[i]);
        for (int i = 0; i < CX_NP; ++i) tht[i] = th0[i] + target * (theta_new[i] - th0[i]);
        memcpy(trial, w, sizeof w);
        if (guess) /* the first try of the whole move only */
            for (int i = 0; i < CX_NW; ++i) trial[i] += along * s->jump_w[i];
        for (int i = 0; i < CX_NQ; ++i) trial[CX_Q_INDEX[i]] = qt[i];
        int converged = newton(s, trial, qt, 0.0, ut, tht) == 0;
        int last = target == 1.0; /* its margin is the one read: checked at the margin's drift */
        double allowed = last ? fmin(STABILITY_DRIFT, s->check_drift) : STABILITY_DRIFT;
        int stable = converged && (drift(s, trial, tht) <= allowed || verify(s, trial, ut, tht, 0));
        if (guess && !stable) { /* the guess led astray: the same move again from the state itself, */
            guess = 0;        /* with a factorization of its own (a diverged Newton's can fake convergence) */
            s->lu_valid = 0;
            continue;
        }
        guess = 0;
        if (stable) {
            memcpy(w, trial, sizeof w);
            tau = target;
            step = fmin(1.0, 2.0 * step);
        } else {
            s->lu_valid = 0;
            step /= 4.0;
            unstable = converged;
            if (step < SMALLEST_HOMOTOPY_STEP) {
                double y[CX_NY];
                for (int i = 0; i < CX_NU; ++i) ut[i] = u0[i] + tau * (u_new[i] - u0[i]);
                for (int i = 0; i < CX_NP; ++i) tht[i] = th0[i] + tau * (theta_new[i] - th0[i]);
                const double* arg[CX_SZ_ARG + 1] = {w, ut, tht};
                double* res[CX_SZ_RES + 1] = {y};
                if (gen_outputs(arg, res, s->scratch.iw, s->scratch.work, 0)) y[CX_OUT_MIN_PRINCIPAL_STRESS] = NAN;
                snprintf(s->scratch.message, sizeof s->scratch.message,
                         "%s beyond pressure = %.6g Pa, matrix_field = %.6g V/m, fiber_field = %.6g V/m on the way "
                         "to pressure = %g Pa, matrix_field = %g V/m, fiber_field = %g V/m (smallest principal "
                         "stress there %.4g Pa): a limit point (voltage pull-in in nominal mode, the pressure "
                         "maximum of the inflated sheet) or compression the sheet cannot carry; the state is "
                         "left as it was",
                         unstable ? "the equilibrium of the sheet becomes unstable" : "no equilibrium of the sheet",
                         ut[CX_IN_PRESSURE], ut[CX_IN_MATRIX_FIELD], ut[CX_IN_FIBER_FIELD], u_new[CX_IN_PRESSURE],
                         u_new[CX_IN_MATRIX_FIELD], u_new[CX_IN_FIBER_FIELD], y[CX_OUT_MIN_PRINCIPAL_STRESS]);
                memcpy(s->w_checked, checked, sizeof checked);
                s->margin = margin, s->margin_rate = margin_rate, s->check_drift = check_drift;
                return -1;
            }
        }
    }
    if (inputs_only)
        for (int i = 0; i < CX_NU; ++i) s->jump_u[i] = u_new[i] - u0[i];
    for (int i = 0; i < CX_NW; ++i) {
        if (inputs_only) s->jump_w[i] = w[i] - s->w[i];
        s->w_previous[i] += w[i] - s->w[i]; /* the integrator's predictor history, moved along */
    }
    memcpy(s->w, w, sizeof w);
    memcpy(s->u, u_new, sizeof s->u);
    memcpy(s->theta, theta_new, sizeof s->theta);
    s->rate_valid = 0;
    return 0;
}

int cx_equilibrate(cx_core* s, const double* u_new) {
    double q[CX_NQ1];
    begin(s);
    q_of(s->w, q);
    return move_to(s, q, u_new, s->theta);
}

int cx_set_q(cx_core* s, const double* q) {
    begin(s);
    return move_to(s, q, s->u, s->theta);
}

/* From the consistent state to other parameters and inputs together, q held: the load path
 * continued from a solved state (every step verified stable), not started again. */
int cx_move(cx_core* s, const double* theta, const double* u_new) {
    double q[CX_NQ1];
    begin(s);
    q_of(s->w, q);
    return move_to(s, q, u_new, theta);
}

void cx_get_q(const cx_core* s, double* q) { q_of(s->w, q); }

/* The viscous log stretches are of order one: their nominal is 1. */
void cx_nominals(const cx_core* s, double* nominals) {
    (void)s;
    for (int i = 0; i < CX_NQ; ++i) nominals[i] = 1.0;
}

void cx_get_w(const cx_core* s, double* w) { memcpy(w, s->w, sizeof s->w); }

static int eval_rate(cx_core* s, const double* w, double* f);

/* What the first time step needs, made with the state, so that a host's loop does not pay for it in
 * its first step (a real-time host cannot): the rate at the state (TR-BDF2's f0), and the kept
 * Jacobian moved to the first stage's c (from its state: the first stage's start, whose predictor
 * has no history) and factored. The first step then runs as it would have, bit for bit. */
static int prepare_first_step(cx_core* s) {
    if (CX_NQ == 0) return 0;
    if (eval_rate(s, s->w, s->rate)) {
        snprintf(s->scratch.message, sizeof s->scratch.message, "the viscous rates are not finite at the start");
        return -1;
    }
    s->rate_valid = 1;
    if (s->lu_valid && !s->lu_slow && move_c(s, s->w, 0.5 * GAMMA * s->h, s->u, s->theta)) s->lu_valid = 0;
    return 0;
}

/* The load path from its start (the rung's closed-form guess, Hencky's paraboloid, at
 * CX_W_START_PRESSURE and the default parameters, reduced/codegen.py) to the relaxed
 * passive state under u_start's pressure at these parameters, every step verified stable;
 * then the instant response to u_start's fields. */
static int verified_load_path(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol) {
    double relaxed[CX_NP], passive[CX_NU] = {0.0}, q[CX_NQ1];
    passive[CX_IN_PRESSURE] = u_start[CX_IN_PRESSURE];
    memset(s, 0, sizeof *s);
    s->t = t_start;
    s->rtol = rtol;
    s->h = 1e-3 * theta[CX_THETA_ETA];
    memcpy(s->w, CX_W_START, sizeof s->w);
    memcpy(s->theta, CX_THETA_DEFAULT, sizeof s->theta);
    s->theta[CX_THETA_FNEQ] = 0.0;
    s->u[CX_IN_PRESSURE] = CX_W_START_PRESSURE;
    memcpy(relaxed, theta, sizeof relaxed);
    relaxed[CX_THETA_FNEQ] = 0.0; /* fully relaxed: the viscous branch carries no stress */
    q_of(s->w, q);
    if (polish(s, s->w, q, s->u, s->theta) || !verify(s, s->w, s->u, s->theta, 0)) {
        snprintf(s->scratch.message, sizeof s->scratch.message,
                 "the load path's start (Hencky's paraboloid at pressure = %g Pa, default parameters) did not "
                 "converge to a stable equilibrium", s->u[CX_IN_PRESSURE]);
        return -1;
    }
    if (move_to(s, q, passive, relaxed)) return -1;
    if (CX_NQ > 0) {
        const double* arg[CX_SZ_ARG + 1] = {s->w, s->theta};
        double* res[CX_SZ_RES + 1] = {q};
        if (gen_relaxed_q(arg, res, s->scratch.iw, s->scratch.work, 0) || !all_finite(q, CX_NQ)) {
            snprintf(s->scratch.message, sizeof s->scratch.message, "the relaxed viscous stretches are not finite");
            return -1;
        }
        for (int i = 0; i < CX_NQ; ++i) s->w[CX_Q_INDEX[i]] = q[i];
    }
    memcpy(s->theta, theta, sizeof s->theta);
    s->lu_valid = 0;
    memcpy(s->w_previous, s->w, sizeof s->w);
    if (!verify(s, s->w, s->u, s->theta, 0)) { /* relaxed at the full parameters: the start of the field path */
        snprintf(s->scratch.message, sizeof s->scratch.message, "the relaxed passive state is not stable at these parameters");
        return -1;
    }
    return cx_equilibrate(s, u_start) ? -1 : prepare_first_step(s);
}

#if CX_SPARSE
/* The sheet's load path (reduced/sheet_codegen.py), verified at its end only: from the flat sheet
 * (the equilibrium without loads), the pressure grown as p tau^3 (the membrane's deflection grows as
 * p^(1/3): nearly linear in tau), then the fields as sqrt(tau) E (their stresses grow as E^2: linear
 * in tau). Each step starts from the Lagrange extrapolation through the last (up to three) states
 * and is solved to PATH_TOLERANCE by Broyden's method on the last step's factorization (path_newton),
 * refreshed at an iterate whose correction is more than PATH_SLOW of the last (a residual and a solve
 * cost a tenth of a Jacobian and its LU); its first correction, the predictor's error, which grows as
 * the step to the power of the points used, sets the next step to aim at PATH_AIM (at most PATH_GROWTH
 * times longer); a first correction past PATH_REJECT or a solve that fails shortens the step, and the
 * retry takes a Jacobian of its own predictor. The end is solved the same way to newton's tolerance
 * (newton's own test would take a stale factorization's short correction for the distance left, and
 * the first correction with a fresh one for divergence) and verified stable, its margin computed. A path that stalls (a step below PATH_SMALLEST_STEP) or ends
 * unstable gives way to verified_load_path, which verifies every state and locates the limit point
 * as the 1D rungs do. The intermediate states only guide the path (docs/reduced.md). */
#define PATH_TOLERANCE 1e-2
#define PATH_FIRST_PRESSURE 0.05
#define PATH_FIRST_FIELD 0.25
#define PATH_AIM 0.03
#define PATH_REJECT 0.15
#define PATH_GROWTH 3.0
#define PATH_SMALLEST_STEP 1e-3
#define PATH_SLOW 0.9

static void path_inputs(int fields, double tau, const double* u_end, double* u) {
    for (int i = 0; i < CX_NU; ++i) u[i] = fields ? u_end[i] * sqrt(tau) : 0.0;
    u[CX_IN_PRESSURE] = u_end[CX_IN_PRESSURE] * (fields ? 1.0 : tau * tau * tau);
}

/* Broyden's method (Kelley 1995, §7.3: the inverse's rank-one updates kept as the steps taken) from the
 * kept factorization (a Jacobian at w when there is none) to `tolerance` in the correction's max norm.
 * A correction (not the first with a fresh Jacobian) more than PATH_SLOW of the last, or a full memory,
 * takes a Jacobian of the iterate and starts the memory again; an update that would blow the step up (its denominator below 0.1) is
 * dropped with the memory. -1 when the correction after a fresh Jacobian's grows, after MAX_NEWTON
 * corrections, or when the first correction (in *first, when first is given) is past PATH_REJECT. */
static int path_newton(cx_core* s, double* w, const double* q, const double* u, const double* theta, double tolerance,
                       double* first) {
    double previous = INFINITY, norm, z[CX_NW], plain[CX_NW];
    double (*step)[CX_NW] = s->scratch.secant, *length = s->scratch.secant_length; /* steps taken, |step|^2 */
    /* fresh: the factorization is of the current iterate; last: the newest step kept */
    int fresh = !(s->lu_valid && s->scratch.lu_ready), previous_fresh = 0, last = -1;
    if (fresh && factor(s, w, 0.0, u, theta)) return -1;
    for (int it = 0; it < MAX_NEWTON; ++it) {
        if (eval_residual(s, w, q, 0.0, u, theta, z) || kept_lu(s)) return -1;
        band_solve(&s->scratch.lu, z);
        for (int i = 0; i < CX_NW; ++i) plain[i] = z[i] = -z[i];
        if (last >= 0) { /* z = -H F with H = prod_j (I + s_j+1 s_j^T / |s_j|^2) H0, the next step s_last+1 in it */
            for (int j = 0; j < last; ++j) {
                double along = 0.0;
                for (int i = 0; i < CX_NW; ++i) along += step[j][i] * z[i];
                along /= length[j];
                for (int i = 0; i < CX_NW; ++i) z[i] += step[j + 1][i] * along;
            }
            double along = 0.0;
            for (int i = 0; i < CX_NW; ++i) along += step[last][i] * z[i];
            const double denominator = 1.0 - along / length[last];
            if (fabs(denominator) < 0.1) {
                memcpy(z, plain, sizeof z);
                last = -1;
            } else
                for (int i = 0; i < CX_NW; ++i) z[i] /= denominator;
        }
        norm = 0.0;
        for (int i = 0; i < CX_NW; ++i) {
            w[i] += z[i];
            norm = larger(norm, fabs(z[i]));
        }
        if (!isfinite(norm)) return -1;
        if (it == 0 && first && (*first = norm) > PATH_REJECT) return -1;
        if (norm <= tolerance) return 0;
        const int was_fresh = fresh;
        fresh = 0;
        /* a correction with a fresh factorization is the distance left, not a contraction of the stale
         * one before it: it is kept, and divergence is the correction after it growing */
        if (!was_fresh && (norm > PATH_SLOW * previous || last + 1 >= CX_PATH_SECANTS)) {
            if (previous_fresh && norm > previous) return -1;
            if (factor(s, w, 0.0, u, theta)) return -1;
            fresh = 1;
            last = -1;
        } else {
            double squared = 0.0;
            for (int i = 0; i < CX_NW; ++i) squared += z[i] * z[i];
            memcpy(step[++last], z, sizeof z);
            length[last] = squared;
        }
        previous = norm;
        previous_fresh = was_fresh;
    }
    return -1;
}

/* From the equilibrium s->w at tau = 0 of a stage (the pressure's, or the fields') to its end. */
static int path_stage(cx_core* s, int fields, const double* u_end, const double* theta) {
    double q[CX_NQ1], u[CX_NU], last[CX_NW], before[CX_NW], trial[CX_NW];
    double tau = 0.0, t1 = 0.0, t2 = 0.0, step = fields ? PATH_FIRST_FIELD : PATH_FIRST_PRESSURE; /* t1, t2: of last, before */
    q_of(s->w, q);
    while (tau < 1.0) {
        const double t = fmin(1.0, tau + step);
        const int known = t1 < tau ? (t2 < t1 ? 3 : 2) : 1;
        double first = INFINITY;
        for (int i = 0; i < CX_NW; ++i) trial[i] = s->w[i];
        if (known == 2)
            for (int i = 0; i < CX_NW; ++i) trial[i] += (t - tau) / (tau - t1) * (s->w[i] - last[i]);
        if (known == 3) {
            const double a = (t - t1) * (t - t2) / ((tau - t1) * (tau - t2)), b = (t - tau) * (t - t2) / ((t1 - tau) * (t1 - t2));
            const double c = (t - tau) * (t - t1) / ((t2 - tau) * (t2 - t1));
            for (int i = 0; i < CX_NW; ++i) trial[i] = a * s->w[i] + b * last[i] + c * before[i];
        }
        path_inputs(fields, t, u_end, u);
        const int failed = path_newton(s, trial, q, u, theta, PATH_TOLERANCE, &first);
        const double aimed = pow(PATH_AIM / fmax(first, 1e-300), 1.0 / known);
        if (failed) {
            s->lu_valid = 0;
            if ((step *= fmin(0.5, fmax(0.1, aimed))) < PATH_SMALLEST_STEP) return -1;
            continue;
        }
        memcpy(before, last, sizeof last);
        memcpy(last, s->w, sizeof last);
        memcpy(s->w, trial, sizeof trial);
        t2 = t1, t1 = tau, tau = t;
        step *= fmin(PATH_GROWTH, fmax(0.25, aimed));
    }
    memcpy(s->u, u, sizeof s->u);
    return 0;
}

static int sheet_load_path(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol) {
    double q[CX_NQ1];
    int fields = 0;
    memset(s, 0, sizeof *s);
    s->t = t_start;
    s->rtol = rtol;
    s->h = 1e-3 * theta[CX_THETA_ETA];
    memcpy(s->w, CX_W_START, sizeof s->w); /* the flat sheet */
    memcpy(s->theta, theta, sizeof s->theta);
    s->theta[CX_THETA_FNEQ] = 0.0; /* fully relaxed: the viscous branch carries no stress */
    if (path_stage(s, 0, u_start, s->theta)) return -1;
    if (CX_NQ > 0) {
        const double* arg[CX_SZ_ARG + 1] = {s->w, s->theta};
        double* res[CX_SZ_RES + 1] = {q};
        if (gen_relaxed_q(arg, res, s->scratch.iw, s->scratch.work, 0) || !all_finite(q, CX_NQ)) return -1;
        for (int i = 0; i < CX_NQ; ++i) s->w[CX_Q_INDEX[i]] = q[i];
        s->lu_valid = 0;
    }
    memcpy(s->theta, theta, sizeof s->theta);
    for (int i = 0; i < CX_NU; ++i) fields = fields || (i != CX_IN_PRESSURE && u_start[i] != 0.0);
    if (fields && path_stage(s, 1, u_start, s->theta)) return -1;
    memcpy(s->u, u_start, sizeof s->u);
    q_of(s->w, q);
    if (path_newton(s, s->w, q, s->u, s->theta, newton_tolerance(s), NULL)) return -1;
    memcpy(s->w_previous, s->w, sizeof s->w);
    return verify(s, s->w, s->u, s->theta, 0) ? prepare_first_step(s) : -1;
}
#endif

int cx_initialize(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol) {
#if CX_SPARSE
    if (sheet_load_path(s, theta, u_start, t_start, rtol) == 0) return 0;
    const long spent[] = {s->factorizations, s->residuals, s->verifications, s->eigen_iterations, s->jacobians};
    int status = verified_load_path(s, theta, u_start, t_start, rtol);
    s->factorizations += spent[0], s->residuals += spent[1], s->verifications += spent[2];
    s->eigen_iterations += spent[3], s->jacobians += spent[4];
    return status;
#else
    return verified_load_path(s, theta, u_start, t_start, rtol);
#endif
}

static int eval_rate(cx_core* s, const double* w, double* f) {
    const double* arg[CX_SZ_ARG + 1] = {w, s->u, s->theta};
    double* res[CX_SZ_RES + 1] = {f};
    if (gen_rate(arg, res, s->scratch.iw, s->scratch.work, 0)) return -1;
    return all_finite(f, CX_NQ) ? 0 : -1;
}

int cx_rate(cx_core* s, double* rate) { return eval_rate(s, s->w, rate); }

/* One TR-BDF2 step of size h from the consistent state; the result in w_new,
 * the scaled local error estimate in *error. The rates at the stages are those that their
 * Newton iterations' last residuals evaluated, at the last iterate before the last correction
 * (within the stage's tolerance, 1e-2 rtol, of the stage's state): no evaluation of their own. */
static int tr_bdf2(cx_core* s, double h, double* w_new, double* error) {
    const double c = 0.5 * GAMMA * h, k = (-3.0 * GAMMA * GAMMA + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA));
    double f0[CX_NQ1], fg[CX_NQ1], f1[CX_NQ1], b[CX_NQ1], wg[CX_NW];
    if (s->rate_valid) memcpy(f0, s->rate, sizeof f0);
    else if (eval_rate(s, s->w, f0)) return -1;
    double ratio = s->h_previous > 0.0 ? GAMMA * h / s->h_previous : 0.0;
    for (int i = 0; i < CX_NW; ++i) wg[i] = s->w[i] + ratio * (s->w[i] - s->w_previous[i]);
    for (int i = 0; i < CX_NQ; ++i) b[i] = s->w[CX_Q_INDEX[i]] + c * f0[i];
    if (newton(s, wg, b, c, s->u, s->theta)) return -1;
    memcpy(fg, s->scratch.stage_rate, sizeof fg);
    for (int i = 0; i < CX_NW; ++i) w_new[i] = s->w[i] + (wg[i] - s->w[i]) / GAMMA;
    for (int i = 0; i < CX_NQ; ++i) {
        double qn = s->w[CX_Q_INDEX[i]], qg = wg[CX_Q_INDEX[i]];
        b[i] = (qg - (1.0 - GAMMA) * (1.0 - GAMMA) * qn) / (GAMMA * (2.0 - GAMMA));
    }
    if (newton(s, w_new, b, c, s->u, s->theta)) return -1;
    memcpy(f1, s->scratch.stage_rate, sizeof f1);
    memcpy(s->rate, f1, sizeof f1); /* f0 of the next step, if this one is accepted */
    *error = 0.0;
    for (int i = 0; i < CX_NQ; ++i) {
        double lte = 2.0 * k * h * (f0[i] / GAMMA - fg[i] / (GAMMA * (1.0 - GAMMA)) + f1[i] / (1.0 - GAMMA));
        *error = fmax(*error, fabs(lte) / (s->rtol * (1.0 + fabs(w_new[CX_Q_INDEX[i]]))));
    }
    return 0;
}

static void save_point(cx_core* s) {
    cx_point* p = &s->scratch.saved;
    p->t = s->t, p->h = s->h, p->h_previous = s->h_previous, p->rate_valid = s->rate_valid;
    p->margin = s->margin, p->margin_rate = s->margin_rate, p->check_drift = s->check_drift;
    memcpy(p->w, s->w, sizeof p->w);
    memcpy(p->w_previous, s->w_previous, sizeof p->w_previous);
    memcpy(p->w_checked, s->w_checked, sizeof p->w_checked);
    memcpy(p->jump_w, s->jump_w, sizeof p->jump_w);
    memcpy(p->u, s->u, sizeof p->u);
    memcpy(p->jump_u, s->jump_u, sizeof p->jump_u);
    memcpy(p->rate, s->rate, sizeof p->rate);
}

/* Back to the point saved, keeping the failure's message; the factorization belongs to another state. */
static int restore_point(cx_core* s) {
    const cx_point* p = &s->scratch.saved;
    s->t = p->t, s->h = p->h, s->h_previous = p->h_previous, s->rate_valid = p->rate_valid;
    s->margin = p->margin, s->margin_rate = p->margin_rate, s->check_drift = p->check_drift;
    memcpy(s->w, p->w, sizeof s->w);
    memcpy(s->w_previous, p->w_previous, sizeof s->w_previous);
    memcpy(s->w_checked, p->w_checked, sizeof s->w_checked);
    memcpy(s->jump_w, p->jump_w, sizeof s->jump_w);
    memcpy(s->u, p->u, sizeof s->u);
    memcpy(s->jump_u, p->jump_u, sizeof s->jump_u);
    memcpy(s->rate, p->rate, sizeof s->rate);
    s->lu_valid = 0;
    return -1;
}

static int advance(cx_core* s, double t_end) {
    double w_new[CX_NW];
    if (CX_NQ == 0) { /* quasi-static without viscous states: the state follows the inputs only */
        s->t = t_end;
        return 0;
    }
    const double smallest = 1e-12 * fmax(1.0, fabs(t_end)) + 1e-10 * s->theta[CX_THETA_ETA];
    const double t_begin = s->t;
    while (s->t < t_end) {
        double remaining = t_end - s->t, h = s->h, error;
        if (h >= remaining * (1.0 - 1e-9) || remaining - h < 1e-3 * h) h = remaining;
        int valid_before = s->rate_valid;
        double rate_before[CX_NQ1];
        memcpy(rate_before, s->rate, sizeof rate_before);
        if (tr_bdf2(s, h, w_new, &error)) {
            s->rate_valid = 0;
            s->rejected++;
            s->lu_valid = 0;
            s->h = 0.25 * h;
            if (s->h < smallest) {
                snprintf(s->scratch.message, sizeof s->scratch.message,
                         "the time step fell below %g s at t = %.9g s: the viscous relaxation cannot be followed "
                         "at pressure = %g Pa, matrix_field = %g V/m, fiber_field = %g V/m; the state returns to "
                         "t = %.9g s, where this step began",
                         smallest, s->t, s->u[CX_IN_PRESSURE], s->u[CX_IN_MATRIX_FIELD], s->u[CX_IN_FIBER_FIELD],
                         t_begin);
                return -1;
            }
            continue;
        }
        double factor = error > 0.0 ? 0.9 * pow(error, -1.0 / 3.0) : 5.0;
        factor = fmin(5.0, fmax(0.2, factor));
        if (error > 1.0) {
            s->rate_valid = valid_before; /* the state did not move: its rate is the one before */
            memcpy(s->rate, rate_before, sizeof rate_before);
            s->rejected++;
            s->h = h * factor;
            continue;
        }
        if (drift(s, w_new, s->theta) > s->check_drift && !verify(s, w_new, s->u, s->theta, 0)) {
            snprintf(s->scratch.message, sizeof s->scratch.message,
                     "the equilibrium of the sheet becomes unstable between t = %.9g s and %.9g s at pressure = "
                     "%g Pa, matrix_field = %g V/m, fiber_field = %g V/m (the viscous relaxation carries it to a "
                     "limit point or into compression the sheet cannot carry); the state returns to "
                     "t = %.9g s, where this step began",
                     s->t, s->t + h, s->u[CX_IN_PRESSURE], s->u[CX_IN_MATRIX_FIELD],
                     s->u[CX_IN_FIBER_FIELD], t_begin);
            return -1;
        }
        memcpy(s->w_previous, s->w, sizeof s->w);
        memcpy(s->w, w_new, sizeof s->w);
        s->rate_valid = 1;
        s->h_previous = h;
        s->t = (h == remaining) ? t_end : s->t + h;
        s->steps++;
        if (!(h == remaining && h < s->h)) s->h = fmax(h * factor, smallest); /* a short last step keeps the plan */
    }
    return 0;
}

int cx_advance(cx_core* s, double t_end) {
    begin(s);
    save_point(s);
    return advance(s, t_end) ? restore_point(s) : 0;
}

/* A step of a host's loop: the inputs change to u_new now and hold until t_end (a sampled
 * signal, held). A change like the last one is not solved to convergence before the step:
 * the last change's state change, scaled to this one (jump_scale), and one simplified-Newton
 * correction give the state the step starts from, and the step's stage solves bring it to
 * the equilibrium. What that costs in accuracy is the start rate's error: c d(rate)/dw
 * times the guess's error, with c d(rate)/dw ~ c/eta <= C_REUSE and the guess within
 * JUMP_GUESS after its corrections (at most three, each a quarter of the last at most, and
 * once three more with the Jacobian evaluated again). A change smaller than the last one and
 * along it is guessed alike (a_fraction_of_the_last). Anything else (the first change, a
 * change across the last one, a jump, a guess that misses) is followed by
 * continuation first (cx_equilibrate). Without viscous states no stage solve follows, so the
 * guess is solved to convergence. A guess that drifted past the stability check's drift is
 * verified (and its margin computed), and one found unstable is followed by continuation too.
 * A step that fails leaves the state where it began, inputs included. */
#define JUMP_GUESS 1e-4
#define REFRESH_GUESS 1e-2
int cx_step(cx_core* s, const double* u_new, double t_end) {
    begin(s);
    save_point(s);
    if (memcmp(u_new, s->u, sizeof s->u) != 0) {
        double along = jump_scale(s, s->u, u_new), w[CX_NW], q[CX_NQ1], norm = INFINITY;
        int guessed = s->lu_valid && (like_the_last(along) || a_fraction_of_the_last(s, s->u, u_new, along)) &&
                      s->lu_c <= C_REUSE * s->theta[CX_THETA_ETA];
        if (guessed) {
            q_of(s->w, q);
            for (int i = 0; i < CX_NW; ++i) w[i] = s->w[i] + along * s->jump_w[i];
            for (int i = 0; i < CX_NQ; ++i) w[CX_Q_INDEX[i]] = q[i];
            /* up to three corrections, each shrinking the last by 4 at least, to within JUMP_GUESS; when
             * one does not while the iterate is within REFRESH_GUESS, the kept Jacobian has grown stale:
             * it is evaluated again there (at its c, the step's stages'), and the three start again, once */
            double last = INFINITY;
            for (int k = 0, refreshed = 0; k < 3 && guessed && !(norm <= JUMP_GUESS); ++k) {
                guessed = correct(s, w, q, 0.0, u_new, s->theta, &norm) == 0;
                if (guessed && norm > 0.25 * last && !refreshed && norm <= REFRESH_GUESS) {
                    guessed = factor(s, w, s->lu_c, u_new, s->theta) == 0;
                    refreshed = 1, k = -1, norm = last = INFINITY;
                    continue;
                }
                guessed = guessed && norm <= 0.25 * last;
                last = norm;
            }
            guessed = guessed && norm <= JUMP_GUESS;
            if (guessed && CX_NQ == 0) guessed = newton(s, w, q, 0.0, u_new, s->theta) == 0;
            if (guessed && drift(s, w, s->theta) > s->check_drift) guessed = verify(s, w, u_new, s->theta, 1);
        }
        if (!guessed) {
            if (cx_equilibrate(s, u_new)) return restore_point(s);
        } else {
            for (int i = 0; i < CX_NU; ++i) s->jump_u[i] = u_new[i] - s->u[i];
            for (int i = 0; i < CX_NW; ++i) {
                s->jump_w[i] = w[i] - s->w[i];
                s->w_previous[i] += w[i] - s->w[i];
            }
            memcpy(s->w, w, sizeof w);
            memcpy(s->u, u_new, sizeof s->u);
            s->rate_valid = 0;
        }
    }
    return advance(s, t_end) ? restore_point(s) : 0;
}

int cx_outputs(cx_core* s, double* y) {
    const double* arg[CX_SZ_ARG + 1] = {s->w, s->u, s->theta};
    double* res[CX_SZ_RES + 1] = {y};
    if (gen_outputs(arg, res, s->scratch.iw, s->scratch.work, 0) || !all_finite(y, CX_NY)) {
        snprintf(s->scratch.message, sizeof s->scratch.message, "the outputs are not finite at t = %.9g s", s->t);
        return -1;
    }
    return 0;
}

/* Smallest eigenvalue of K v = lambda M v (K: the scaled stiffness at q held, from the LDL^T of
 * K - sigma M in k, sigma below it; M: nodal area fractions) by inverse iteration with the Rayleigh quotient,
 * from the last eigenvector plus a fixed vector with a component in every mode, so that
 * a new eigenvalue diving below the old one is found, not missed. */
static double smallest_eigenvalue(cx_core* s, const cx_ldl* k, double sigma) {
    double y[CX_NZ], v[CX_NZ], m[CX_NZ], lambda = 0.0, previous = INFINITY;
    for (int i = 0; i < CX_NZ; ++i) {
        m[i] = CX_WEIGHT[CX_Z_ROWS[i]];
        v[i] = s->eigenvector[i] + 1.0 + 0.5 * sin(7.3 * i);
    }
    for (int it = 0; it < 500; ++it) {
        double my = 0.0, yy = 0.0;
        for (int i = 0; i < CX_NZ; ++i) y[i] = m[i] * v[i];
        ldl_solve(k, y);
        for (int i = 0; i < CX_NZ; ++i) {
            my += y[i] * m[i] * v[i];
            yy += y[i] * m[i] * y[i];
        }
        if (!(yy > 0.0) || !isfinite(yy)) break;
        lambda = sigma + my / yy;
        s->eigen_iterations++;
        const double scale = 1.0 / sqrt(yy);
        for (int i = 0; i < CX_NZ; ++i) v[i] = y[i] * scale;
        if (fabs(lambda - previous) <= 1e-12 * fabs(lambda)) break;
        previous = lambda;
    }
    memcpy(s->eigenvector, v, sizeof v);
    return lambda;
}

/* The margin of the last verified state (solver.h): computed with its stability check, so
 * that reading it costs nothing and never changes the trajectory. */
int cx_margin(const cx_core* s, double* margin) {
    *margin = s->margin;
    return 0;
}

/* Directional derivatives of the outputs (CX_NY) and of the viscous rates (CX_NQ) along
 * (dq, du) at the consistent state. The equilibrium G(w; q, 0, u) = 0 defines w(q, u):
 * J0 dw = −(G_b dq + G_u du) (implicit function theorem; the q rows give dw_q = dq), then
 * dy = y_w dw + y_u du and d(rate) = rate_w dw + rate_u du. J0 is factored into a buffer of
 * its own (in the scratch memory), so the integrator's factorization, and with it the trajectory, is untouched. */
int cx_directional(cx_core* s, const double* dq, const double* du, double* dy, double* drate) {
    static const double zero = 0.0;
    cx_band_lu* lu = &s->scratch.directional;
    double dw[CX_NW], q[CX_NQ1];
    q_of(s->w, q);
    if (factor_into(s, lu, s->w, 0.0, s->u, s->theta)) {
        snprintf(s->scratch.message, sizeof s->scratch.message, "the stiffness is singular at t = %.9g s: no derivative", s->t);
        return -1;
    }
    {
        const double* arg[CX_SZ_ARG + 1] = {s->w, q, &zero, s->u, s->theta, dq, du};
        double* res[CX_SZ_RES + 1] = {dw};
        if (gen_residual_fwd(arg, res, s->scratch.iw, s->scratch.work, 0)) return -1;
    }
    for (int i = 0; i < CX_NW; ++i) dw[i] = -dw[i];
    band_solve(lu, dw);
    const double* arg[CX_SZ_ARG + 1] = {s->w, s->u, s->theta, dw, du};
    double* out_y[CX_SZ_RES + 1] = {dy};
    double* out_rate[CX_SZ_RES + 1] = {drate};
    if (gen_outputs_fwd(arg, out_y, s->scratch.iw, s->scratch.work, 0) || gen_rate_fwd(arg, out_rate, s->scratch.iw, s->scratch.work, 0)) return -1;
    if (!all_finite(dy, CX_NY) || !all_finite(drate, CX_NQ)) {
        snprintf(s->scratch.message, sizeof s->scratch.message, "the directional derivative is not finite at t = %.9g s", s->t);
        return -1;
    }
    return 0;
}

/* The outputs at n increasing times (the first may be the current one), row k at y + k CX_NY:
 * a time response in one call (reduced/native.py). */
int cx_sample(cx_core* s, int n, const double* times, double* y) {
    for (int k = 0; k < n; ++k) {
        if (times[k] > s->t && cx_advance(s, times[k])) return -1;
        if (cx_outputs(s, y + (long)k * CX_NY)) return -1;
    }
    return 0;
}

/* A host's loop over n sample times: inputs row k (CX_NU values) applied at times[k] and held
 * until times[k + 1] (cx_step); the outputs after each interval in row k of y (CX_NY values)
 * and the pull-in margin in margin[k], k < n - 1 (reduced/native.py). */
int cx_follow(cx_core* s, int n, const double* times, const double* inputs, double* y, double* margin) {
    for (int k = 0; k + 1 < n; ++k) {
        if (cx_step(s, inputs + (long)k * CX_NU, times[k + 1])) return -1;
        if (cx_outputs(s, y + (long)k * CX_NY) || cx_margin(s, margin + k)) return -1;
    }
    return 0;
}

/* For hosts that allocate the core themselves (reduced/native.py). */
size_t cx_core_size(void) { return sizeof(cx_core); }

void cx_restored(cx_core* s) { s->scratch.lu_ready = 0; }

const char* cx_message(const cx_core* s) { return s->scratch.message; }

void cx_counters(const cx_core* s, long* counts) {
    counts[0] = s->steps, counts[1] = s->rejected, counts[2] = s->factorizations, counts[3] = s->residuals,
    counts[4] = s->verifications, counts[5] = s->eigen_iterations, counts[6] = s->jacobians;
}
