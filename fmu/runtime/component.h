/* contractile FMU runtime: one simulated membrane, independent of the FMI version.
 *
 * The FMI 2 and FMI 3 layers (fmi2.c, fmi3.c) map their calls onto these and
 * cast the status; every refusal leaves a message naming the problem in
 * `message`. Two kinds of refusal (docs/fmu.md, "Statuses"):
 *   CX_REFUSED   (Error)   misuse, or a state the FMU cannot continue from;
 *   CX_DISCARDED (Discard) the physics cannot take these inputs or states (no
 *                stable equilibrium): nothing changed, the state stays at the
 *                last accepted point, and other steps, inputs or states may follow.
 * A cx_component holds no pointers: an FMU state is a copy of it. A cx_instance
 * adds the host's callbacks, so that logging and the FMU states live here too.
 *
 * The model-specific part is the integrator behind the model interface
 * (reduced/runtime/cx_model.h: the rungs' solver.h, or a plain ODE's ode.h) and the
 * generated tables (fmu_data.h, fmu_parameters.h, model_data.h); the phases,
 * statuses, logging and FMU states here do not depend on it.
 */
#ifndef CONTRACTILE_COMPONENT_H
#define CONTRACTILE_COMPONENT_H

#include <stddef.h>

#include "fmu_data.h"
#include CX_MODEL_HEADER /* the model's integrator, named by fmu_data.h: its cx_core and cx_model.h */

/* The phases of an instance; CX_RUNNING is Co-Simulation's step mode and Model Exchange's event and
 * continuous-time modes, CX_FAILED the state after an Error that the FMU cannot continue from. */
typedef enum { CX_INSTANTIATED, CX_INITIALIZATION, CX_RUNNING, CX_TERMINATED, CX_FAILED } cx_phase;

/* The calls whose phase and interface component.c checks, all in one table (CALLS) and one place
 * (allowed), as the Modelica Reference-FMUs do; reset, free and the FMU-state calls are allowed
 * in every phase. */
typedef enum {
    CX_CALL_SETUP, CX_CALL_ENTER_INITIALIZATION, CX_CALL_EXIT_INITIALIZATION, CX_CALL_READ_STATE, CX_CALL_SET_INPUT,
    CX_CALL_SET_PARAMETER, CX_CALL_DO_STEP, CX_CALL_SET_TIME, CX_CALL_SET_STATES, CX_CALL_MODEL_EXCHANGE,
    CX_CALL_TERMINATE, CX_CALLS
} cx_call;

/* What the initial state was computed from: it is computed again only when one of these changed. */
typedef struct {
    double theta[CX_NP], u[CX_NU], t_start, rtol;
    int done, result;
    char message[512];
} cx_initial;

typedef struct {
    unsigned magic; /* CX_SNAPSHOT_MAGIC for serialized copies */
    char guid[64];  /* CX_GUID: a state fits only the model that made it */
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
    cx_initial initial;
    char message[1024];
    cx_core core; /* last: an FMU state is the CX_STATE_BYTES before the core's scratch memory */
} cx_component;

#define CX_SNAPSHOT_MAGIC 0x43584d31u
/* What an FMU state copies: the whole component but the core's scratch memory, which the core's
 * header puts last and measures (CX_CORE_STATE_BYTES: cx_model.h). */
#define CX_STATE_BYTES (offsetof(cx_component, core) + CX_CORE_STATE_BYTES)

/* Numbered as fmi2Status and fmi3Status are (the standards fix the numbers): the layers cast. */
typedef enum { CX_OK = 0, CX_DISCARD = 2, CX_ERROR = 3 } cx_status;

/* The results of the cx_ functions below: 0, or one of these with `message` set. */
#define CX_REFUSED (-1)   /* -> CX_ERROR */
#define CX_DISCARDED (-2) /* -> CX_DISCARD */

/* The start of each layer's instance: the component, and the host's callbacks as the layer adapts them. */
typedef struct cx_instance cx_instance;
struct cx_instance {
    cx_component c;
    /* the layer's: to the host's logger, with the status and log category the component chose */
    void (*log)(const cx_instance* inst, cx_status status, const char* category, const char* message);
    void* (*allocate)(size_t n, size_t size);                        /* zeroed: allocateMemory, or calloc */
    void (*release)(void* memory);                                   /* freeMemory, or free */
};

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
int cx_get_nominals(cx_component* c, double* nominals, size_t n);
int cx_model_exchange_only(cx_component* c, const char* function);
int cx_refuse(cx_component* c, const char* format, ...);
/* d(unknowns) along the seed on the knowns (inputs, continuous states), at the consistent state */
int cx_get_directional(cx_component* c, const unsigned* unknowns, size_t n_unknowns, const unsigned* knowns,
                       size_t n_knowns, const double* seed, double* sensitivity);

/* An instance's status for a cx_ result: OK, or Discard / Error with the component's message logged. */
cx_status cx_status_of(cx_instance* inst, int result);
cx_status cx_error(cx_instance* inst, const char* format, ...);
cx_status cx_set_debug_logging(cx_instance* inst, size_t n, const char* const categories[]);
/* FMU states: copies of the component, in the host's memory */
cx_status cx_get_state(cx_instance* inst, void** state);
cx_status cx_set_state(cx_instance* inst, const void* state);
cx_status cx_free_state(cx_instance* inst, void** state);
cx_status cx_serialized_size(cx_instance* inst, const void* state, size_t* size);
cx_status cx_serialize(cx_instance* inst, const void* state, void* bytes, size_t size);
cx_status cx_deserialize(cx_instance* inst, const void* bytes, size_t size, void** state);

#endif
