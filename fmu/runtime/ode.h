/* A plain ODE component's integrator: dx/dt = f(x, u, theta), y = g(x, u, theta).
 *
 * It implements the model interface (reduced/runtime/cx_model.h) as the rungs'
 * integrator (reduced/runtime/solver.h) does, so that component.c and the FMI layers
 * serve both: fmu_data.h names this header as CX_MODEL_HEADER. The model's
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

#include "cx_model.h" /* the model interface (reduced/runtime/cx_model.h); cx_margin refuses: no pull-in
                        * margin; cx_nominals: |x| at the start, per state */

#endif
