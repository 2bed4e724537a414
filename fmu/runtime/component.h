/* contractile FMU runtime: one simulated membrane, independent of the FMI version.
 *
 * The FMI 2 and FMI 3 layers (fmi2.c, fmi3.c) map their calls onto these;
 * every refusal leaves a message naming the problem in `message`. A
 * cx_component holds no pointers: an FMU state is a copy of it.
 */
#ifndef CONTRACTILE_COMPONENT_H
#define CONTRACTILE_COMPONENT_H

#include <stddef.h>

#include "fmu_data.h"
#include "solver.h"

typedef enum { CX_INSTANTIATED, CX_INITIALIZATION, CX_RUNNING, CX_TERMINATED, CX_FAILED } cx_phase;

typedef struct {
    unsigned magic; /* CX_SNAPSHOT_MAGIC for serialized copies */
    char guid[64];  /* CX_GUID: a state fits only the model that made it */
    cx_core core;
    double theta[CX_NP];
    double u_set[CX_NU];
    double q_set[CX_NQ1];
    int q_pending; /* Model Exchange: states set, equilibrium not solved yet */
    double t_start, t_stop, rtol;
    int t_stop_defined;
    cx_phase phase;
    int model_exchange;
    double y[CX_NY + 2]; /* outputs, then the margin */
    int y_valid, margin_valid;
    char message[1024];
} cx_component;

#define CX_SNAPSHOT_MAGIC 0x43584d31u

void cx_component_reset(cx_component* c, int model_exchange);
int cx_setup(cx_component* c, int tolerance_defined, double tolerance, double t_start, int stop_defined,
             double t_stop);
int cx_enter_initialization(cx_component* c);
int cx_exit_initialization(cx_component* c);
int cx_get_value(cx_component* c, unsigned vr, double* value);
int cx_set_value(cx_component* c, unsigned vr, double value);
int cx_do_step(cx_component* c, double t, double h);
int cx_set_time(cx_component* c, double t);
int cx_set_states(cx_component* c, const double* q, size_t n);
int cx_get_states(cx_component* c, double* q, size_t n);
int cx_get_derivatives(cx_component* c, double* dq, size_t n);
int cx_terminate(cx_component* c);
int cx_check_snapshot(const cx_component* snapshot, char* message, size_t size);
int cx_refuse(cx_component* c, const char* format, ...);
/* d(unknowns) along the seed on the knowns (inputs, continuous states), at the consistent state */
int cx_get_directional(cx_component* c, const unsigned* unknowns, size_t n_unknowns, const unsigned* knowns,
                       size_t n_knowns, const double* seed, double* sensitivity);

#endif
