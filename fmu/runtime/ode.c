/* The plain ODE component's integrator (ode.h): TR-BDF2 with error control.
 *
 * TR-BDF2 (gamma = 2 - sqrt 2), both stages implicit with c = (gamma/2) h, as the
 * membrane's integrator (reduced/runtime/solver.c) and with the same local error
 * estimate (Hosea & Shampine 1996); each stage by full Newton on the dense
 * n x n matrix I - c df/dx (n = CX_NQ is small). L-stable: a chamber much
 * faster than the communication step is followed without a step-size limit.
 */
#include "ode.h"
#include "model.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define GAMMA (2.0 - 1.4142135623730951)
#define NEWTON_ITERATIONS 20

static int all_finite(const double* v, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static int rate_at(cx_core* s, const double* x, double* f) {
    const double* arg[CX_SZ_ARG + 1] = {x, s->u, s->theta};
    double* res[CX_SZ_RES + 1] = {f};
    if (gen_rate(arg, res, s->iw, s->work, 0)) return -1;
    return all_finite(f, CX_NQ) ? 0 : -1;
}

/* Solve a x = b in place (b becomes x) by Gaussian elimination with partial pivoting; a is n x n, column-major. */
static int dense_solve(double* a, double* b, int n) {
    for (int k = 0; k < n; ++k) {
        int p = k;
        for (int i = k + 1; i < n; ++i)
            if (fabs(a[k * n + i]) > fabs(a[k * n + p])) p = i;
        if (!(fabs(a[k * n + p]) > 0.0)) return -1;
        if (p != k) {
            for (int j = 0; j < n; ++j) {
                double tmp = a[j * n + k];
                a[j * n + k] = a[j * n + p], a[j * n + p] = tmp;
            }
            double tmp = b[k];
            b[k] = b[p], b[p] = tmp;
        }
        for (int i = k + 1; i < n; ++i) {
            double l = a[k * n + i] / a[k * n + k];
            for (int j = k; j < n; ++j) a[j * n + i] -= l * a[j * n + k];
            b[i] -= l * b[k];
        }
    }
    for (int k = n - 1; k >= 0; --k) {
        for (int j = k + 1; j < n; ++j) b[k] -= a[j * n + k] * b[j];
        b[k] /= a[k * n + k];
    }
    return 0;
}

/* x - c f(x) = b by Newton from the guess in x, to 1e-3 of the error control's tolerance. */
static int stage(cx_core* s, double* x, const double* b, double c) {
    for (int it = 0; it < NEWTON_ITERATIONS; ++it) {
        double f[CX_NQ1], a[CX_NQ * CX_NQ + 1], r[CX_NQ1];
        const double* arg[CX_SZ_ARG + 1] = {x, s->u, s->theta};
        double* res[CX_SZ_RES + 1] = {a};
        if (rate_at(s, x, f) || gen_jacobian(arg, res, s->iw, s->work, 0) || !all_finite(a, CX_NQ * CX_NQ)) return -1;
        for (int i = 0; i < CX_NQ; ++i) r[i] = b[i] + c * f[i] - x[i];
        for (int j = 0; j < CX_NQ * CX_NQ; ++j) a[j] = (j % (CX_NQ + 1) == 0 ? 1.0 : 0.0) - c * a[j];
        if (dense_solve(a, r, CX_NQ)) return -1;
        double norm = 0.0;
        for (int i = 0; i < CX_NQ; ++i) {
            x[i] += r[i];
            norm = fmax(norm, fabs(r[i]) / (s->rtol * (fabs(x[i]) + s->scale[i])));
        }
        s->newton_iterations++;
        if (!all_finite(x, CX_NQ)) return -1;
        if (norm <= 1e-3) return 0;
    }
    return -1;
}

/* One TR-BDF2 step of size h from s->w: the result in x1, the scaled error estimate in *error. */
static int tr_bdf2(cx_core* s, double h, double* x1, double* error) {
    const double c = 0.5 * GAMMA * h, k = (-3.0 * GAMMA * GAMMA + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA));
    double f0[CX_NQ1], fg[CX_NQ1], f1[CX_NQ1], b[CX_NQ1], xg[CX_NQ1];
    if (rate_at(s, s->w, f0)) return -1;
    for (int i = 0; i < CX_NQ; ++i) xg[i] = s->w[i] + GAMMA * h * f0[i], b[i] = s->w[i] + c * f0[i];
    if (stage(s, xg, b, c)) return -1;
    for (int i = 0; i < CX_NQ; ++i) {
        x1[i] = s->w[i] + (xg[i] - s->w[i]) / GAMMA;
        b[i] = (xg[i] - (1.0 - GAMMA) * (1.0 - GAMMA) * s->w[i]) / (GAMMA * (2.0 - GAMMA));
    }
    if (stage(s, x1, b, c) || rate_at(s, xg, fg) || rate_at(s, x1, f1)) return -1;
    *error = 0.0;
    for (int i = 0; i < CX_NQ; ++i) {
        double lte = 2.0 * k * h * (f0[i] / GAMMA - fg[i] / (GAMMA * (1.0 - GAMMA)) + f1[i] / (1.0 - GAMMA));
        *error = fmax(*error, fabs(lte) / (s->rtol * (fabs(x1[i]) + s->scale[i])));
    }
    return 0;
}

int cx_initialize(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol) {
    memset(s, 0, sizeof *s);
    s->t = t_start;
    s->rtol = rtol;
    memcpy(s->theta, theta, sizeof s->theta);
    memcpy(s->u, u_start, sizeof s->u);
    const double* arg[CX_SZ_ARG + 1] = {s->u, s->theta};
    double* res[CX_SZ_RES + 1] = {s->w};
    if (gen_initial(arg, res, s->iw, s->work, 0) || !all_finite(s->w, CX_NQ)) {
        snprintf(s->message, sizeof s->message, "the initial state is not finite at these parameters and inputs");
        return -1;
    }
    for (int i = 0; i < CX_NQ; ++i) s->scale[i] = fabs(s->w[i]) + 1e-300;
    double y[CX_NY + 1];
    return cx_outputs(s, y);
}

int cx_equilibrate(cx_core* s, const double* u_new) {
    memcpy(s->u, u_new, sizeof s->u);
    return 0;
}

/* Back to the point cx_step began at, keeping the failure's message. */
static int restore(cx_core* s) {
    s->t = s->saved.t, s->h = s->saved.h, s->h_previous = s->saved.h_previous;
    memcpy(s->w, s->saved.w, sizeof s->w);
    memcpy(s->u, s->saved.u, sizeof s->u);
    return -1;
}

int cx_step(cx_core* s, const double* u_new, double t_end) {
    double x1[CX_NQ1], y[CX_NY + 1], error;
    const double smallest = 1e-14 * fmax(1.0, fabs(t_end));
    s->saved.t = s->t, s->saved.h = s->h, s->saved.h_previous = s->h_previous;
    memcpy(s->saved.w, s->w, sizeof s->w);
    memcpy(s->saved.u, s->u, sizeof s->u);
    memcpy(s->u, u_new, sizeof s->u);
    if (cx_outputs(s, y)) return restore(s); /* inputs that leave the model's domain, named by its rule */
    if (!(s->h > 0.0)) s->h = t_end - s->t;
    while (s->t < t_end) {
        double remaining = t_end - s->t, h = s->h;
        if (h >= remaining * (1.0 - 1e-9) || remaining - h < 1e-3 * h) h = remaining;
        if (tr_bdf2(s, h, x1, &error)) {
            s->rejected++;
            s->h = 0.25 * h;
        } else {
            double factor = error > 0.0 ? fmin(5.0, fmax(0.2, 0.9 * pow(error, -1.0 / 3.0))) : 5.0;
            if (error > 1.0) {
                s->rejected++;
                s->h = h * factor;
            } else {
                memcpy(s->w, x1, sizeof x1[0] * CX_NQ);
                s->t = (h == remaining) ? t_end : s->t + h;
                s->h_previous = h;
                s->steps++;
                if (!(h == remaining && h < s->h)) s->h = h * factor; /* a short last step keeps the plan */
                continue;
            }
        }
        if (s->h < smallest) {
            snprintf(s->message, sizeof s->message,
                     "the time step fell below %g s at t = %.9g s: the state cannot be followed (it leaves the "
                     "model's domain at these inputs)", smallest, s->t);
            return restore(s);
        }
    }
    return cx_outputs(s, y) ? restore(s) : 0;
}

int cx_outputs(cx_core* s, double* y) {
    const double* arg[CX_SZ_ARG + 1] = {s->w, s->u, s->theta};
    double* res[CX_SZ_RES + 1] = {y};
    if (gen_outputs(arg, res, s->iw, s->work, 0) || !all_finite(y, CX_NY)) {
        snprintf(s->message, sizeof s->message, "the outputs are not finite at t = %.9g s (" CX_DOMAIN_RULE ")", s->t);
        return -1;
    }
    return 0;
}

int cx_margin(const cx_core* s, double* margin) {
    (void)margin;
    /* the core is the caller's, not a constant: only its message is written */
    snprintf(((cx_core*)s)->message, sizeof s->message, "this model (" CX_SCENE ") has no pull-in margin output");
    return -1;
}

int cx_rate(cx_core* s, double* rate) {
    if (rate_at(s, s->w, rate)) {
        snprintf(s->message, sizeof s->message, "the rates are not finite at t = %.9g s (" CX_DOMAIN_RULE ")", s->t);
        return -1;
    }
    return 0;
}

int cx_set_q(cx_core* s, const double* q) {
    memcpy(s->w, q, sizeof s->w[0] * CX_NQ);
    return 0;
}

void cx_nominals(const cx_core* s, double* nominals) {
    for (int i = 0; i < CX_NQ; ++i) nominals[i] = s->scale[i];
}

void cx_get_q(const cx_core* s, double* q) { memcpy(q, s->w, sizeof s->w[0] * CX_NQ); }

int cx_directional(cx_core* s, const double* dq, const double* du, double* dy, double* drate) {
    const double* arg[CX_SZ_ARG + 1] = {s->w, s->u, s->theta, dq, du};
    double* res_y[CX_SZ_RES + 1] = {dy};
    double* res_f[CX_SZ_RES + 1] = {drate};
    if (gen_outputs_fwd(arg, res_y, s->iw, s->work, 0) || gen_rate_fwd(arg, res_f, s->iw, s->work, 0) ||
        !all_finite(dy, CX_NY) || !all_finite(drate, CX_NQ)) {
        snprintf(s->message, sizeof s->message, "the derivatives are not finite at t = %.9g s", s->t);
        return -1;
    }
    return 0;
}

const char* cx_message(const cx_core* s) { return s->message; }

void cx_restored(cx_core* s) { (void)s; }
