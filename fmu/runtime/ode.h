/* A plain ODE component's integrator: dx/dt = f(x, u, theta), y = g(x, u, theta).
 *
 * The same interface as the membrane's integrator (reduced/runtime/solver.h), so
 * that component.c and the FMI layers serve both: component.h includes this
 * header instead of solver.h when fmu_data.h defines CX_PLAIN_ODE. The model's
 * sizes and defaults come from the generated model_data.h, f, df/dx, g, x0 and
 * the forward products from CasADi's generated model.c (fmu/ode.py). No
 * algebraic unknowns: w is the state x, and every input acts at once through g.
 * A cx_core holds no pointers, so an FMU state is a plain copy of it.
 */
#ifndef CONTRACTILE_ODE_H
#define CONTRACTILE_ODE_H

#include <stddef.h>

#include "model_data.h"

#define CX_NQ1 (CX_NQ + 1) /* arrays of x sized >= 1 */

typedef struct {
    double t;
    double w[CX_NW]; /* the state x (CX_NW == CX_NQ) */
    double u[CX_NU];
    double theta[CX_NP];
    double scale[CX_NW]; /* |x0| + 1e-300: the error control's absolute scale per state */
    double h;            /* next sub-step [s] */
    double h_previous;
    double rtol;
    long steps, rejected, newton_iterations;
    long long iw[CX_SZ_IW + 1];
    double work[CX_SZ_W + 1];
    char message[512];
    struct { /* the point a failing step returns to (cx_step), left out of FMU states */
        double t, h, h_previous, w[CX_NW], u[CX_NU];
    } saved;
} cx_core;
#define CX_CORE_STATE_BYTES offsetof(cx_core, saved)

/* All return 0 on success; otherwise message holds the reason, and the state (t, x, u) is the one
 * before the call. */
int cx_initialize(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol);
int cx_equilibrate(cx_core* s, const double* u_new); /* no algebraic state: takes the inputs */
int cx_step(cx_core* s, const double* u_new, double t_end);
int cx_outputs(cx_core* s, double* y);
int cx_margin(const cx_core* s, double* margin); /* refused: a plain ODE has no pull-in margin */
int cx_rate(cx_core* s, double* rate);
int cx_set_q(cx_core* s, const double* q);
void cx_get_q(const cx_core* s, double* q);
void cx_nominals(const cx_core* s, double* nominals); /* |x| at the start, per state */
int cx_directional(cx_core* s, const double* dq, const double* du, double* dy, double* drate);
const char* cx_message(const cx_core* s);
void cx_restored(cx_core* s); /* the state part was copied in: nothing of the scratch depends on it */

#endif
