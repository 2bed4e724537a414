/* contractile FMU runtime: value references, range checks, phases, statuses, and the
 * lazy equilibrium (outputs depend on the inputs at once: quasi-static). */
#include "component.h"
#include "fmu_parameters.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static const char* const INPUT_NAMES[CX_NU] = CX_INPUT_NAMES; /* generated from the reduced model's names */
static const char* const PARAMETER_NAMES[CX_NP] = CX_PARAMETER_NAMES;
/* Each input's bounds and the words of its rule, generated into fmu_data.h (the membrane's
 * from contractile/inputs.py). */
static const double INPUT_MIN[CX_NU] = CX_INPUT_MIN, INPUT_MAX[CX_NU] = CX_INPUT_MAX;
static const char* const INPUT_UNITS[CX_NU] = CX_INPUT_UNITS; /* " Pa", or "" for a number */
static const char* const INPUT_RULES[CX_NU] = CX_INPUT_RULES;

/* --- which calls each phase allows: one table, checked in one place (allowed) ----------- */
#define IN(phase) (1u << (phase))
#define ANY_PHASE (IN(CX_INSTANTIATED) | IN(CX_INITIALIZATION) | IN(CX_RUNNING) | IN(CX_TERMINATED) | IN(CX_FAILED))
#define WITH_STATE (IN(CX_INITIALIZATION) | IN(CX_RUNNING) | IN(CX_TERMINATED)) /* a state to read */
#define CS 1u /* the interfaces a call needs */
#define ME 2u

/* How each phase reads in a refusal ("doStep is allowed after initialization only, not after
 * instantiation"), and what to do about it there. */
static const char* const PHASE_WORDS[] = {"after instantiation", "in initialization mode", "after initialization",
                                          "after termination", "after an error"};
static const char* const PHASE_HINTS[] = {"", "", "", "", " (terminate, reset or set an FMU state)"};

static const struct {
    const char* name; /* a format with one %s: the call's subject (a parameter's name), or none */
    unsigned phases, interfaces;
} CALLS[CX_CALLS] = {
    [CX_CALL_SETUP] = {"setting up the experiment (tolerance, start and stop time)", IN(CX_INSTANTIATED), CS | ME},
    [CX_CALL_ENTER_INITIALIZATION] = {"enterInitializationMode", IN(CX_INSTANTIATED), CS | ME},
    [CX_CALL_EXIT_INITIALIZATION] = {"exitInitializationMode", IN(CX_INITIALIZATION), CS | ME},
    [CX_CALL_READ_STATE] = {"reading outputs, states or derivatives", WITH_STATE, CS | ME},
    [CX_CALL_SET_INPUT] = {"setting input %s", IN(CX_INSTANTIATED) | IN(CX_INITIALIZATION) | IN(CX_RUNNING), CS | ME},
    [CX_CALL_SET_PARAMETER] = {"parameter %s is fixed: setting it", IN(CX_INSTANTIATED) | IN(CX_INITIALIZATION), CS | ME},
    [CX_CALL_DO_STEP] = {"doStep", IN(CX_RUNNING), CS},
    [CX_CALL_SET_TIME] = {"setTime", IN(CX_RUNNING), ME},
    [CX_CALL_SET_STATES] = {"setting the continuous states", IN(CX_RUNNING), ME},
    [CX_CALL_MODEL_EXCHANGE] = {"%s", IN(CX_RUNNING), ME},
    [CX_CALL_TERMINATE] = {"terminate", ANY_PHASE, CS | ME}, /* a host must always be able to end a run */
};

/* 0 when the table allows `call` in the current phase and interface; otherwise refused, naming the
 * phases that allow it. */
static int allowed(cx_component* c, cx_call call, const char* subject) {
    char name[160];
    snprintf(name, sizeof name, CALLS[call].name, subject ? subject : "");
    if (!(CALLS[call].interfaces & (c->model_exchange ? ME : CS)))
        return cx_refuse(c, "%s needs a %s instance", name, c->model_exchange ? "Co-Simulation" : "Model Exchange");
    if (CALLS[call].phases & IN(c->phase)) return 0;
    char where[160] = "";
    size_t n = 0;
    for (int p = CX_INSTANTIATED; p <= CX_FAILED && n < sizeof where; ++p)
        if (CALLS[call].phases & IN(p)) n += (size_t)snprintf(where + n, sizeof where - n, "%s%s", n ? " or " : "", PHASE_WORDS[p]);
    return cx_refuse(c, "%s is allowed %s only, not %s%s", name, where, PHASE_WORDS[c->phase], PHASE_HINTS[c->phase]);
}

int cx_refuse(cx_component* c, const char* format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(c->message, sizeof c->message, format, args);
    va_end(args);
    return CX_REFUSED;
}

/* Parameter k, unless the FMU leaves it out: it cannot act in this model (fmu/description.py). */
static int parameter(cx_component* c, unsigned vr, unsigned* k) {
    *k = vr - CX_VR_PARAMETER;
    if (CX_PARAMETER_EXPOSED[*k]) return 0;
    return cx_refuse(c, "unknown value reference %u: parameter %s cannot act in scene " CX_SCENE
                        ", so this FMU leaves it out", vr, PARAMETER_NAMES[*k]);
}

/* A state the FMU cannot continue from: Error, and only terminate, reset, free and FMU states follow. */
static int fail(cx_component* c, const char* what) {
    snprintf(c->message, sizeof c->message, "%s: %s", what, cx_message(&c->core));
    c->phase = CX_FAILED;
    return CX_REFUSED;
}

/* The physics refused (no stable equilibrium on the way): the solver left the state at the last
 * accepted point (solver.h), so the host may retry with a shorter step, other inputs or states. */
static int discard(cx_component* c, const char* what) {
    size_t n = (size_t)snprintf(c->message, sizeof c->message, "%s (Discard: the state stays at t = %.17g s, with",
                                what, c->core.t);
    for (int k = 0; k < CX_NU && n < sizeof c->message; ++k)
        n += (size_t)snprintf(c->message + n, sizeof c->message - n, "%s %s = %g%s", k ? "," : "", INPUT_NAMES[k],
                              c->core.u[k], INPUT_UNITS[k]);
    if (n < sizeof c->message) snprintf(c->message + n, sizeof c->message - n, "): %s", cx_message(&c->core));
    return CX_DISCARDED;
}

void cx_component_reset(cx_component* c, int model_exchange) {
    memset(c, 0, sizeof *c);
    c->magic = CX_SNAPSHOT_MAGIC;
    snprintf(c->guid, sizeof c->guid, "%s", CX_GUID);
    memcpy(c->theta, CX_THETA_DEFAULT, sizeof c->theta);
    memcpy(c->u_set, CX_INPUT_START, sizeof c->u_set);
    c->rtol = 1e-6;
    c->phase = CX_INSTANTIATED;
    c->model_exchange = model_exchange;
}

int cx_setup(cx_component* c, int tolerance_defined, double tolerance, double t_start, int stop_defined,
             double t_stop) {
    if (allowed(c, CX_CALL_SETUP, NULL)) return CX_REFUSED;
    if (!isfinite(t_start)) return cx_refuse(c, "startTime must be finite, got %g", t_start);
    if (stop_defined && !(isfinite(t_stop) && t_stop >= t_start))
        return cx_refuse(c, "stopTime must be finite and >= startTime = %g, got %g", t_start, t_stop);
    if (tolerance_defined) {
        if (!(isfinite(tolerance) && tolerance >= 1e-12 && tolerance <= 1e-1))
            return cx_refuse(c, "tolerance must lie in [1e-12, 0.1], got %g", tolerance);
        c->rtol = tolerance;
    }
    c->t_start = t_start;
    c->t_stop = t_stop;
    c->t_stop_defined = stop_defined;
    return 0;
}

int cx_enter_initialization(cx_component* c) {
    if (allowed(c, CX_CALL_ENTER_INITIALIZATION, NULL)) return CX_REFUSED;
    c->phase = CX_INITIALIZATION;
    return 0;
}

/* The initial state for the parameters, start inputs, start time and tolerance as set: computed
 * once per change of any of them, however often it is read (the outcome, a refusal too, is kept). */
static int initialize(cx_component* c) {
    cx_initial* in = &c->initial;
    int same = in->done && memcmp(in->theta, c->theta, sizeof in->theta) == 0 &&
               memcmp(in->u, c->u_set, sizeof in->u) == 0 && in->t_start == c->t_start && in->rtol == c->rtol;
    if (!same) {
        memcpy(in->theta, c->theta, sizeof in->theta);
        memcpy(in->u, c->u_set, sizeof in->u);
        in->t_start = c->t_start, in->rtol = c->rtol, in->done = 1;
        in->result = cx_initialize(&c->core, c->theta, c->u_set, c->t_start, c->rtol);
        snprintf(in->message, sizeof in->message, "%s", in->result ? cx_message(&c->core) : "");
        c->q_pending = 0;
        c->y_valid = c->margin_valid = 0;
    }
    if (in->result)
        return cx_refuse(c, "no initial state at these parameters and start values: %s", in->message);
    return 0;
}

int cx_exit_initialization(cx_component* c) {
    if (allowed(c, CX_CALL_EXIT_INITIALIZATION, NULL)) return CX_REFUSED;
    if (initialize(c)) {
        c->phase = CX_FAILED;
        return CX_REFUSED;
    }
    c->phase = CX_RUNNING;
    return 0;
}

static int has_state(cx_component* c) { return allowed(c, CX_CALL_READ_STATE, NULL); }

/* The consistent state for the inputs and states as set. An equilibrium that does not exist
 * (ME: a trial state of the integrator, or inputs past a limit point) is a Discard from the call
 * that needs it; the state stays at the last consistent one, and the next call tries again. */
static int update(cx_component* c) {
    if (has_state(c)) return CX_REFUSED;
    if (c->phase == CX_INITIALIZATION) return initialize(c);
    if (c->q_pending) {
        if (cx_set_q(&c->core, c->q_set)) return discard(c, "no stable equilibrium at the continuous states as set");
        c->q_pending = 0;
        c->y_valid = c->margin_valid = 0;
    }
    if (memcmp(c->u_set, c->core.u, sizeof c->u_set) != 0) {
        if (cx_equilibrate(&c->core, c->u_set)) return discard(c, "no stable equilibrium at the inputs as set");
        c->y_valid = c->margin_valid = 0;
    }
    return 0;
}

int cx_get_value(cx_component* c, unsigned vr, double* value) {
    if (vr >= CX_VR_INPUT && vr < CX_VR_INPUT + CX_NU) {
        *value = c->u_set[vr - CX_VR_INPUT];
        return 0;
    }
    if (vr >= CX_VR_PARAMETER && vr < CX_VR_PARAMETER + CX_NP) {
        unsigned k;
        if (parameter(c, vr, &k)) return -1;
        *value = c->theta[k];
        return 0;
    }
    int output = vr >= CX_VR_OUTPUT && vr < CX_VR_OUTPUT + CX_NY + 1;
    int state = vr >= CX_VR_STATE && vr < CX_VR_STATE + CX_NQ;
    int derivative = vr >= CX_VR_DERIVATIVE && vr < CX_VR_DERIVATIVE + CX_NQ;
    if (!output && !state && !derivative) return cx_refuse(c, "unknown value reference %u", vr);
    if (state) { /* as set, without solving the equilibrium */
        double q[CX_NQ1];
        int result = cx_get_states(c, q, CX_NQ);
        if (result == 0) *value = q[vr - CX_VR_STATE];
        return result;
    }
    int result = update(c);
    if (result) return result;
    if (derivative) {
        double rate[CX_NQ1];
        if (cx_rate(&c->core, rate)) return fail(c, "the viscous rates are not finite");
        *value = rate[vr - CX_VR_DERIVATIVE];
        return 0;
    }
    unsigned k = vr - CX_VR_OUTPUT;
    if (k == CX_NY) {
        if (!c->margin_valid) {
            if (cx_margin(&c->core, &c->y[CX_NY])) return cx_refuse(c, "%s", cx_message(&c->core));
            c->margin_valid = 1;
        }
    } else if (!c->y_valid) {
        if (cx_outputs(&c->core, c->y)) return fail(c, "the outputs cannot be evaluated");
        c->y_valid = 1;
    }
    *value = c->y[k];
    return 0;
}


static int check_input(cx_component* c, unsigned k, double value) {
    if (!isfinite(value)) return cx_refuse(c, "input %s must be finite, got %g", INPUT_NAMES[k], value);
    if (!(value >= INPUT_MIN[k] && value <= INPUT_MAX[k]))
        return cx_refuse(c, "input %s = %g%s %s", INPUT_NAMES[k], value, INPUT_UNITS[k], INPUT_RULES[k]);
    return 0;
}

int cx_set_value(cx_component* c, unsigned vr, double value) {
    if (vr >= CX_VR_INPUT && vr < CX_VR_INPUT + CX_NU) {
        unsigned k = vr - CX_VR_INPUT;
        if (allowed(c, CX_CALL_SET_INPUT, INPUT_NAMES[k])) return CX_REFUSED;
        if (check_input(c, k, value)) return -1;
        c->u_set[k] = value;
        return 0;
    }
    if (vr >= CX_VR_PARAMETER && vr < CX_VR_PARAMETER + CX_NP) {
        unsigned k;
        if (parameter(c, vr, &k)) return -1;
        if (allowed(c, CX_CALL_SET_PARAMETER, PARAMETER_NAMES[k])) return CX_REFUSED;
        if (!(isfinite(value) && value >= CX_THETA_MIN[k] && value <= CX_THETA_MAX[k]))
            return cx_refuse(c, "parameter %s must lie in [%g, %g], got %g", PARAMETER_NAMES[k], CX_THETA_MIN[k],
                             CX_THETA_MAX[k], value);
        c->theta[k] = value;
        return 0;
    }
    if ((vr >= CX_VR_OUTPUT && vr < CX_VR_OUTPUT + CX_NY + 1) ||
        (vr >= CX_VR_DERIVATIVE && vr < CX_VR_DERIVATIVE + CX_NQ))
        return cx_refuse(c, "value reference %u is an output or a derivative: it cannot be set", vr);
    if (vr >= CX_VR_STATE && vr < CX_VR_STATE + CX_NQ)
        return cx_refuse(c, "value reference %u is a continuous state: set it with SetContinuousStates", vr);
    return cx_refuse(c, "unknown value reference %u", vr);
}

int cx_do_step(cx_component* c, double t, double h) {
    if (allowed(c, CX_CALL_DO_STEP, NULL)) return CX_REFUSED;
    if (!(isfinite(h) && h > 0.0)) return cx_refuse(c, "communicationStepSize must be > 0 and finite, got %g", h);
    if (!isfinite(t) || fabs(t - c->core.t) > 1e-9 * fmax(1.0, fabs(t)))
        return cx_refuse(c, "currentCommunicationPoint = %.17g differs from the FMU's time %.17g", t, c->core.t);
    if (c->t_stop_defined && t + h > c->t_stop * (1.0 + 1e-12) + 1e-12)
        return cx_refuse(c, "the step to %.17g goes beyond stopTime = %.17g", t + h, c->t_stop);
    if (c->q_pending) {
        int result = update(c);
        if (result) return result;
    }
    c->y_valid = c->margin_valid = 0;
    if (cx_step(&c->core, c->u_set, t + h)) {
        char what[96];
        snprintf(what, sizeof what, "doStep from t = %.17g s to %.17g s cannot reach its end", t, t + h);
        return discard(c, what);
    }
    return 0;
}

int cx_set_time(cx_component* c, double t) {
    if (allowed(c, CX_CALL_SET_TIME, NULL)) return CX_REFUSED;
    if (!isfinite(t)) return cx_refuse(c, "time must be finite, got %g", t);
    c->core.t = t;
    return 0;
}

int cx_set_states(cx_component* c, const double* q, size_t n) {
    if (allowed(c, CX_CALL_SET_STATES, NULL)) return CX_REFUSED;
    if (n != CX_NQ) return cx_refuse(c, "the model has %d continuous states, got %zu", CX_NQ, n);
    for (size_t i = 0; i < n; ++i)
        if (!isfinite(q[i])) return cx_refuse(c, "continuous state %zu is not finite (%g)", i, q[i]);
    memcpy(c->q_set, q, n * sizeof *q);
    c->q_pending = 1;
    return 0;
}

int cx_get_states(cx_component* c, double* q, size_t n) {
    if (n != CX_NQ) return cx_refuse(c, "the model has %d continuous states, got %zu", CX_NQ, n);
    if (has_state(c)) return CX_REFUSED;
    if (c->phase == CX_INITIALIZATION && initialize(c)) return CX_REFUSED;
    if (c->q_pending) memcpy(q, c->q_set, n * sizeof *q);
    else cx_get_q(&c->core, q);
    return 0;
}

int cx_get_derivatives(cx_component* c, double* dq, size_t n) {
    double rate[CX_NQ1];
    if (n != CX_NQ) return cx_refuse(c, "the model has %d continuous states, got %zu", CX_NQ, n);
    int result = update(c);
    if (result) return result;
    if (cx_rate(&c->core, rate)) return fail(c, "the viscous rates are not finite");
    memcpy(dq, rate, n * sizeof *dq);
    return 0;
}

int cx_get_nominals(cx_component* c, double* nominals, size_t n) {
    if (n != CX_NQ) return cx_refuse(c, "the model has %d continuous states, got %zu", CX_NQ, n);
    for (size_t i = 0; i < n; ++i) nominals[i] = 1.0;
    if (c->phase != CX_INSTANTIATED) cx_nominals(&c->core, nominals); /* the supply's gas mass: 1e-5 kg */
    return 0;
}

int cx_model_exchange_only(cx_component* c, const char* function) {
    return allowed(c, CX_CALL_MODEL_EXCHANGE, function);
}

/* From every phase, after a refusal of either kind too (CALLS). */
int cx_terminate(cx_component* c) {
    if (allowed(c, CX_CALL_TERMINATE, NULL)) return CX_REFUSED;
    c->phase = CX_TERMINATED;
    return 0;
}

int cx_get_directional(cx_component* c, const unsigned* unknowns, size_t n_unknowns, const unsigned* knowns,
                       size_t n_knowns, const double* seed, double* sensitivity) {
    double dq[CX_NQ1] = {0}, du[CX_NU] = {0}, dy[CX_NY], drate[CX_NQ1];
    for (size_t i = 0; i < n_knowns; ++i) {
        unsigned vr = knowns[i];
        if (!isfinite(seed[i])) return cx_refuse(c, "directional derivative: seed %zu is not finite", i);
        if (vr >= CX_VR_INPUT && vr < CX_VR_INPUT + CX_NU) du[vr - CX_VR_INPUT] += seed[i];
        else if (vr >= CX_VR_STATE && vr < CX_VR_STATE + CX_NQ) dq[vr - CX_VR_STATE] += seed[i];
        else return cx_refuse(c, "directional derivative: value reference %u is not an input or a continuous state", vr);
    }
    int result = update(c);
    if (result) return result;
    if (cx_directional(&c->core, dq, du, dy, drate)) return cx_refuse(c, "%s", cx_message(&c->core));
    for (size_t i = 0; i < n_unknowns; ++i) {
        unsigned vr = unknowns[i];
        if (vr >= CX_VR_OUTPUT && vr < CX_VR_OUTPUT + CX_NY) sensitivity[i] = dy[vr - CX_VR_OUTPUT];
        else if (vr >= CX_VR_DERIVATIVE && vr < CX_VR_DERIVATIVE + CX_NQ) sensitivity[i] = drate[vr - CX_VR_DERIVATIVE];
        else if (vr >= CX_VR_STATE && vr < CX_VR_STATE + CX_NQ) sensitivity[i] = dq[vr - CX_VR_STATE];
        else if (vr == CX_VR_OUTPUT + CX_NY)
            return cx_refuse(c, "directional derivative: pullin_margin (an eigenvalue) has none here");
        else return cx_refuse(c, "directional derivative: value reference %u is not an output, state or derivative", vr);
    }
    return 0;
}

/* --- an instance: the host's logger and memory ------------------------------ */
cx_status cx_status_of(cx_instance* inst, int result) {
    cx_status status = result == 0 ? CX_OK : result == CX_DISCARDED ? CX_DISCARD : CX_ERROR;
    if (status != CX_OK)
        inst->log(inst, status, status == CX_DISCARD ? "logStatusDiscard" : "logStatusError", inst->c.message);
    return status;
}

cx_status cx_error(cx_instance* inst, const char* format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(inst->c.message, sizeof inst->c.message, format, args);
    va_end(args);
    return cx_status_of(inst, CX_REFUSED);
}

/* Every message is a refusal (Error or Discard), logged whether logging is on or not: only the categories are checked. */
cx_status cx_set_debug_logging(cx_instance* inst, size_t n, const char* const categories[]) {
    for (size_t i = 0; i < n; ++i)
        if (categories == NULL || categories[i] == NULL ||
            (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logStatusDiscard") != 0 &&
             strcmp(categories[i], "logAll") != 0))
            return cx_error(inst, "unknown log category %s", categories && categories[i] ? categories[i] : "(null)");
    return CX_OK;
}

/* Nonzero, with the error logged, unless the bytes at `state` begin as an FMU state of this model
 * does (magic and GUID, read without assuming the bytes aligned). */
static int foreign(cx_instance* inst, const void* state) {
    unsigned magic = 0;
    char guid[sizeof((cx_component*)0)->guid];
    if (state != NULL) {
        memcpy(&magic, (const char*)state + offsetof(cx_component, magic), sizeof magic);
        memcpy(guid, (const char*)state + offsetof(cx_component, guid), sizeof guid);
        if (magic == CX_SNAPSHOT_MAGIC && strncmp(guid, CX_GUID, sizeof guid) == 0) return 0;
    }
    cx_error(inst, "not an FMU state of this model (" CX_SCENE ", " CX_GUID ")");
    return 1;
}

cx_status cx_get_state(cx_instance* inst, void** state) {
    if (state == NULL) return cx_error(inst, "GetFMUState: state is NULL");
    cx_component* copy = *state;
    if (copy == NULL) copy = inst->allocate(1, CX_STATE_BYTES);
    else if (foreign(inst, copy)) return CX_ERROR;
    if (copy == NULL) return cx_error(inst, "GetFMUState: out of memory");
    memcpy(copy, &inst->c, CX_STATE_BYTES);
    *state = copy;
    return CX_OK;
}

cx_status cx_set_state(cx_instance* inst, const void* state) {
    const cx_component* saved = state;
    if (foreign(inst, state)) return CX_ERROR;
    if (saved->model_exchange != inst->c.model_exchange)
        return cx_error(inst, "SetFMUState: the state belongs to an instance of the other interface type");
    memcpy(&inst->c, saved, CX_STATE_BYTES); /* the instance keeps its own scratch memory, */
    cx_restored(&inst->c.core);              /* which no longer belongs to its state */
    return CX_OK;
}

cx_status cx_free_state(cx_instance* inst, void** state) {
    if (state == NULL) return cx_error(inst, "FreeFMUState: state is NULL");
    if (*state != NULL) inst->release(*state);
    *state = NULL;
    return CX_OK;
}

cx_status cx_serialized_size(cx_instance* inst, const void* state, size_t* size) {
    if (size == NULL) return cx_error(inst, "SerializedFMUStateSize: size is NULL");
    if (foreign(inst, state)) return CX_ERROR;
    *size = CX_STATE_BYTES;
    return CX_OK;
}

cx_status cx_serialize(cx_instance* inst, const void* state, void* bytes, size_t size) {
    if (foreign(inst, state)) return CX_ERROR;
    if (bytes == NULL || size < CX_STATE_BYTES)
        return cx_error(inst, "SerializeFMUState: needs %zu bytes, got %zu", (size_t)CX_STATE_BYTES, size);
    memcpy(bytes, state, CX_STATE_BYTES);
    return CX_OK;
}

/* The bytes are checked in place before anything is copied: no component on the stack. */
cx_status cx_deserialize(cx_instance* inst, const void* bytes, size_t size, void** state) {
    if (bytes == NULL || state == NULL || size != CX_STATE_BYTES)
        return cx_error(inst, "DeserializeFMUState: expected %zu bytes, got %zu", (size_t)CX_STATE_BYTES, size);
    if (foreign(inst, bytes)) return CX_ERROR;
    cx_component* copy = *state;
    if (copy == NULL) copy = inst->allocate(1, CX_STATE_BYTES);
    if (copy == NULL) return cx_error(inst, "DeserializeFMUState: out of memory");
    memcpy(copy, bytes, CX_STATE_BYTES);
    *state = copy;
    return CX_OK;
}
