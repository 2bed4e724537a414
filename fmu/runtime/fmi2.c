/* contractile FMU runtime: the FMI 2.0 interface (Model Exchange and Co-Simulation
 * in one binary) over component.c. Every function of the standard is exported;
 * those whose capability flag is false return fmi2Error with a message. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "component.h"
#include "fmi2Functions.h"

typedef struct {
    cx_component c;
    fmi2CallbackFunctions callbacks;
    char name[256];
    int logging;
} instance;

static void log_message(instance* inst, fmi2Status status, const char* category, const char* message) {
    if (inst->callbacks.logger != NULL && (inst->logging || status >= fmi2Warning))
        inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, status, category, "%s", message);
}

/* The status of a component call: OK, or an error with its message logged. */
static fmi2Status status_of(instance* inst, int result) {
    if (result == 0) return fmi2OK;
    log_message(inst, fmi2Error, "logStatusError", inst->c.message);
    return fmi2Error;
}

static fmi2Status refuse(fmi2Component component, const char* format, ...) {
    instance* inst = (instance*)component;
    va_list args;
    va_start(args, format);
    vsnprintf(inst->c.message, sizeof inst->c.message, format, args);
    va_end(args);
    log_message(inst, fmi2Error, "logStatusError", inst->c.message);
    return fmi2Error;
}

#define CHECK(component)                    \
    do {                                    \
        if ((component) == NULL) return fmi2Error; \
    } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK(component);
    instance* inst = (instance*)component;
    for (size_t i = 0; i < nCategories; ++i)
        if (categories == NULL || categories[i] == NULL ||
            (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logAll") != 0))
            return refuse(component, "unknown log category %s", categories && categories[i] ? categories[i] : "(null)");
    inst->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    const char* name = instanceName ? instanceName : "(unnamed)";
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        if (functions->logger) functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                                                 "fmuType must be fmi2ModelExchange or fmi2CoSimulation");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, CX_GUID) != 0) {
        if (functions->logger) functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                                                 "GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(null)", CX_GUID);
        return NULL;
    }
    instance* inst = (instance*)functions->allocateMemory(1, sizeof(instance));
    if (inst == NULL) return NULL;
    cx_component_reset(&inst->c, fmuType == fmi2ModelExchange);
    inst->callbacks = *functions;
    snprintf(inst->name, sizeof inst->name, "%s", name);
    inst->logging = loggingOn ? 1 : 0;
    return inst;
}

void fmi2FreeInstance(fmi2Component component) {
    if (component == NULL) return;
    instance* inst = (instance*)component;
    inst->callbacks.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK(component);
    instance* inst = (instance*)component;
    return status_of(inst, cx_setup(&inst->c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    CHECK(component);
    return status_of((instance*)component, cx_enter_initialization(&((instance*)component)->c));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    CHECK(component);
    return status_of((instance*)component, cx_exit_initialization(&((instance*)component)->c));
}

fmi2Status fmi2Terminate(fmi2Component component) {
    CHECK(component);
    return status_of((instance*)component, cx_terminate(&((instance*)component)->c));
}

fmi2Status fmi2Reset(fmi2Component component) {
    CHECK(component);
    instance* inst = (instance*)component;
    cx_component_reset(&inst->c, inst->c.model_exchange);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(component, "fmi2GetReal: vr or value is NULL");
    for (size_t i = 0; i < nvr; ++i)
        if (cx_get_value(&inst->c, vr[i], &value[i])) return status_of(inst, -1);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(component, "fmi2SetReal: vr or value is NULL");
    for (size_t i = 0; i < nvr; ++i)
        if (cx_set_value(&inst->c, vr[i], value[i])) return status_of(inst, -1);
    return fmi2OK;
}

static fmi2Status no_variables(fmi2Component component, const char* type, size_t nvr) {
    CHECK(component);
    if (nvr == 0) return fmi2OK;
    return refuse(component, "the model has no %s variables", type);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr, (void)value;
    return no_variables(c, "Integer", nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr, (void)value;
    return no_variables(c, "Boolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr, (void)value;
    return no_variables(c, "String", nvr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr, (void)value;
    return no_variables(c, "Integer", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr, (void)value;
    return no_variables(c, "Boolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr, (void)value;
    return no_variables(c, "String", nvr);
}

/* --- FMU state: a copy of the component ----------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate* state) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (state == NULL) return refuse(component, "fmi2GetFMUstate: state is NULL");
    cx_component* copy = (cx_component*)*state;
    if (copy == NULL) copy = (cx_component*)inst->callbacks.allocateMemory(1, sizeof(cx_component));
    else if (cx_check_snapshot(copy, inst->c.message, sizeof inst->c.message)) return status_of(inst, -1);
    if (copy == NULL) return refuse(component, "fmi2GetFMUstate: out of memory");
    *copy = inst->c;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (cx_check_snapshot((const cx_component*)state, inst->c.message, sizeof inst->c.message)) return status_of(inst, -1);
    if (((const cx_component*)state)->model_exchange != inst->c.model_exchange)
        return refuse(component, "fmi2SetFMUstate: the state belongs to an instance of the other FMU type");
    inst->c = *(const cx_component*)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate* state) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (state == NULL) return refuse(component, "fmi2FreeFMUstate: state is NULL");
    if (*state != NULL) inst->callbacks.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t* size) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (size == NULL) return refuse(component, "fmi2SerializedFMUstateSize: size is NULL");
    if (cx_check_snapshot((const cx_component*)state, inst->c.message, sizeof inst->c.message)) return status_of(inst, -1);
    *size = sizeof(cx_component);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    CHECK(component);
    instance* inst = (instance*)component;
    if (cx_check_snapshot((const cx_component*)state, inst->c.message, sizeof inst->c.message)) return status_of(inst, -1);
    if (bytes == NULL || size < sizeof(cx_component))
        return refuse(component, "fmi2SerializeFMUstate: needs %zu bytes, got %zu", sizeof(cx_component), size);
    memcpy(bytes, state, sizeof(cx_component));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    CHECK(component);
    instance* inst = (instance*)component;
    cx_component incoming;
    if (bytes == NULL || state == NULL || size != sizeof(cx_component))
        return refuse(component, "fmi2DeSerializeFMUstate: expected %zu bytes, got %zu", sizeof(cx_component), size);
    memcpy(&incoming, bytes, sizeof incoming);
    if (cx_check_snapshot(&incoming, inst->c.message, sizeof inst->c.message)) return status_of(inst, -1);
    cx_component* copy = (cx_component*)*state;
    if (copy == NULL) copy = (cx_component*)inst->callbacks.allocateMemory(1, sizeof(cx_component));
    if (copy == NULL) return refuse(component, "fmi2DeSerializeFMUstate: out of memory");
    *copy = incoming;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    CHECK(component);
    instance* inst = (instance*)component;
    if ((nUnknown > 0 && (vUnknown_ref == NULL || dvUnknown == NULL)) || (nKnown > 0 && (vKnown_ref == NULL || dvKnown == NULL)))
        return refuse(component, "fmi2GetDirectionalDerivative: NULL argument");
    return status_of(inst, cx_get_directional(&inst->c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown));
}

/* --- Model Exchange ---------------------------------------------------------- */
static fmi2Status me_only(fmi2Component component, const char* function) {
    CHECK(component);
    if (!((instance*)component)->c.model_exchange) return refuse(component, "%s needs a Model Exchange instance", function);
    if (((instance*)component)->c.phase != CX_RUNNING) return refuse(component, "%s is allowed after initialization only", function);
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component component) { return me_only(component, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo* info) {
    fmi2Status status = me_only(component, "fmi2NewDiscreteStates");
    if (status != fmi2OK) return status;
    if (info == NULL) return refuse(component, "fmi2NewDiscreteStates: eventInfo is NULL");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) { return me_only(component, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    fmi2Status status = me_only(component, "fmi2CompletedIntegratorStep");
    if (status != fmi2OK) return status;
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return refuse(component, "fmi2CompletedIntegratorStep: NULL argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
    CHECK(component);
    return status_of((instance*)component, cx_set_time(&((instance*)component)->c, time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    CHECK(component);
    if (nx > 0 && x == NULL) return refuse(component, "fmi2SetContinuousStates: x is NULL");
    return status_of((instance*)component, cx_set_states(&((instance*)component)->c, x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    CHECK(component);
    if (nx > 0 && derivatives == NULL) return refuse(component, "fmi2GetDerivatives: derivatives is NULL");
    return status_of((instance*)component, cx_get_derivatives(&((instance*)component)->c, derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK(component);
    if (ni != 0) return refuse(component, "the model has no event indicators, got ni = %zu", ni);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
    CHECK(component);
    if (nx > 0 && x == NULL) return refuse(component, "fmi2GetContinuousStates: x is NULL");
    return status_of((instance*)component, cx_get_states(&((instance*)component)->c, x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    CHECK(component);
    if (nx != CX_NQ) return refuse(component, "the model has %d continuous states, got %zu", CX_NQ, nx);
    if (nx > 0 && x_nominal == NULL) return refuse(component, "fmi2GetNominalsOfContinuousStates: x_nominal is NULL");
    for (size_t i = 0; i < nx; ++i) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* --- Co-Simulation ----------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK(component);
    return refuse(component, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK(component);
    return refuse(component, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(component);
    instance* inst = (instance*)component;
    return status_of(inst, cx_do_step(&inst->c, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    CHECK(component);
    return refuse(component, "fmi2CancelStep: doStep never runs asynchronously");
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status* value) {
    (void)s, (void)value;
    CHECK(component);
    return refuse(component, "fmi2GetStatus: doStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real* value) {
    CHECK(component);
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return refuse(component, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
    *value = ((instance*)component)->c.core.t;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer* value) {
    (void)s, (void)value;
    CHECK(component);
    return refuse(component, "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean* value) {
    (void)s, (void)value;
    CHECK(component);
    return refuse(component, "fmi2GetBooleanStatus: no boolean status (terminateSimulation is never requested)");
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String* value) {
    (void)s, (void)value;
    CHECK(component);
    return refuse(component, "fmi2GetStringStatus: no string status");
}
