/* The compiled model's C interface: what an integrator of a generated model provides to the
 * FMU's component (fmu/runtime/component.c), whatever the model.
 *
 * Two implement it: reduced/runtime/solver.c, the rungs' DAE (solver.h), and
 * fmu/runtime/ode.c, a plain ODE (ode.h). Each header defines, before it includes this one:
 *   cx_core              the integrator's memory, without pointers, its state first: an FMU
 *                        state is its first CX_CORE_STATE_BYTES; it holds at least
 *                        double t (the time), double u[CX_NU] (the inputs it holds);
 *   CX_CORE_STATE_BYTES  the size of that state part (the rest is scratch memory);
 *   CX_NQ1               CX_NQ + 1, for arrays of states sized >= 1.
 * The generated fmu_data.h names the header of the FMU's integrator (CX_MODEL_HEADER), which
 * component.h includes. Sizes come from the generated model_data.h.
 *
 * All int functions return 0 on success; otherwise cx_message holds the reason, and the state
 * (t, the unknowns, u) is the one before the call.
 */
#ifndef CONTRACTILE_CX_MODEL_H
#define CONTRACTILE_CX_MODEL_H

int cx_initialize(cx_core* s, const double* theta, const double* u_start, double t_start, double rtol);
int cx_equilibrate(cx_core* s, const double* u_new);     /* the inputs change now, the states held */
int cx_step(cx_core* s, const double* u_new, double t_end); /* a host's step: u_new from now until t_end */
int cx_outputs(cx_core* s, double* y);                    /* CX_NY values */
int cx_margin(const cx_core* s, double* margin);          /* the pull-in margin, or refused */
int cx_rate(cx_core* s, double* rate);                    /* dq/dt at the consistent state, CX_NQ values */
int cx_set_q(cx_core* s, const double* q);                /* Model Exchange: the states from the integrator */
void cx_get_q(const cx_core* s, double* q);
void cx_nominals(const cx_core* s, double* nominals);     /* the states' scales, CX_NQ values */
/* d(outputs) (CX_NY) and d(rates) (CX_NQ) along (dq, du) at the consistent state */
int cx_directional(cx_core* s, const double* dq, const double* du, double* dy, double* drate);
const char* cx_message(const cx_core* s);                 /* why the last call failed */
void cx_restored(cx_core* s); /* the state part was copied in (an FMU state set): the scratch memory is stale */

#endif
