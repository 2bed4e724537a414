/* contractile FMU runtime: the FMI 2.0 interface (Model Exchange and Co-Simulation
 * in one binary) over component.c. Every function of the standard is exported;
 * those whose capability flag is false return fmi2Error with a message. */
#include <stdio.h>
#include <string.h>

#include "component.h"
#include "fmi2Functions.h"

/* A source build's prefix (FMI2_FUNCTION_PREFIX, the model identifier and an underscore): the standard's
 * header puts it in front of every fmi2 function's name; the copy fmpy ships, which the FMU carries, leaves
 * it out, so it is put back here, for the definitions below. */
#ifdef FMI2_FUNCTION_PREFIX
#undef fmi2FullName
#define cx_paste(a, b) a##b
#define cx_prefixed(a, b) cx_paste(a, b)
#define fmi2FullName(name) cx_prefixed(FMI2_FUNCTION_PREFIX, name)
#endif

typedef struct {
    cx_instance x; /* first: an fmi2Component is a cx_instance to the shared functions */
    fmi2CallbackFunctions callbacks;
    char name[256];
} instance;

static void log_refusal(const cx_instance* x, cx_status status, const char* category, const char* message) {
    const instance* inst = (const instance*)x;
    if (inst->callbacks.logger != NULL)
        inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, (fmi2Status)status, category, "%s",
                               message);
}

static fmi2Status status_of(fmi2Component component, int result) { return (fmi2Status)cx_status_of(component, result); }

/* a macro, so that the format's arguments go through to cx_error */
#define refuse(component, ...) ((fmi2Status)cx_error((component), __VA_ARGS__))
#define COMPONENT(component) (&((instance*)(component))->x.c)

#define CHECK(component)                           \
    do {                                           \
        if ((component) == NULL) return fmi2Error; \
    } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)loggingOn;
    CHECK(component);
    return (fmi2Status)cx_set_debug_logging(component, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation, (void)visible, (void)loggingOn;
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
    cx_component_reset(&inst->x.c, fmuType == fmi2ModelExchange);
    inst->x.log = log_refusal;
    inst->x.allocate = functions->allocateMemory;
    inst->x.release = functions->freeMemory;
    inst->callbacks = *functions;
    snprintf(inst->name, sizeof inst->name, "%s", name);
    return inst;
}

void fmi2FreeInstance(fmi2Component component) {
    if (component != NULL) ((instance*)component)->x.release(component);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK(component);
    return status_of(component, cx_setup(COMPONENT(component), toleranceDefined, tolerance, startTime, stopTimeDefined,
                                         stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    CHECK(component);
    return status_of(component, cx_enter_initialization(COMPONENT(component)));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    CHECK(component);
    return status_of(component, cx_exit_initialization(COMPONENT(component)));
}

fmi2Status fmi2Terminate(fmi2Component component) {
    CHECK(component);
    return status_of(component, cx_terminate(COMPONENT(component)));
}

fmi2Status fmi2Reset(fmi2Component component) {
    CHECK(component);
    cx_component_reset(COMPONENT(component), COMPONENT(component)->model_exchange);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(component);
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(component, "fmi2GetReal: vr or value is NULL");
    for (size_t i = 0; i < nvr; ++i) {
        int result = cx_get_value(COMPONENT(component), vr[i], &value[i]);
        if (result) return status_of(component, result);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(component);
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(component, "fmi2SetReal: vr or value is NULL");
    for (size_t i = 0; i < nvr; ++i) {
        int result = cx_set_value(COMPONENT(component), vr[i], value[i]);
        if (result) return status_of(component, result);
    }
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
    return (fmi2Status)cx_get_state(component, state);
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    CHECK(component);
    return (fmi2Status)cx_set_state(component, state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate* state) {
    CHECK(component);
    return (fmi2Status)cx_free_state(component, state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t* size) {
    CHECK(component);
    return (fmi2Status)cx_serialized_size(component, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    CHECK(component);
    return (fmi2Status)cx_serialize(component, state, bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    CHECK(component);
    return (fmi2Status)cx_deserialize(component, bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    CHECK(component);
    if ((nUnknown > 0 && (vUnknown_ref == NULL || dvUnknown == NULL)) || (nKnown > 0 && (vKnown_ref == NULL || dvKnown == NULL)))
        return refuse(component, "fmi2GetDirectionalDerivative: NULL argument");
    return status_of(component, cx_get_directional(COMPONENT(component), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                                   dvUnknown));
}

/* --- Model Exchange ---------------------------------------------------------- */
static fmi2Status me_only(fmi2Component component, const char* function) {
    CHECK(component);
    return status_of(component, cx_model_exchange_only(COMPONENT(component), function));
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
    return status_of(component, cx_set_time(COMPONENT(component), time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    CHECK(component);
    if (nx > 0 && x == NULL) return refuse(component, "fmi2SetContinuousStates: x is NULL");
    return status_of(component, cx_set_states(COMPONENT(component), x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    CHECK(component);
    if (nx > 0 && derivatives == NULL) return refuse(component, "fmi2GetDerivatives: derivatives is NULL");
    return status_of(component, cx_get_derivatives(COMPONENT(component), derivatives, nx));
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
    return status_of(component, cx_get_states(COMPONENT(component), x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    CHECK(component);
    if (nx > 0 && x_nominal == NULL) return refuse(component, "fmi2GetNominalsOfContinuousStates: x_nominal is NULL");
    return status_of(component, cx_get_nominals(COMPONENT(component), x_nominal, nx));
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
    return status_of(component, cx_do_step(COMPONENT(component), currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    CHECK(component);
    return refuse(component, "fmi2CancelStep: doStep never runs asynchronously");
}

/* The status queries other than the last successful time: doStep never runs asynchronously. */
#define NO_STATUS(NAME, CTYPE, WHY)                                                  \
    fmi2Status NAME(fmi2Component component, const fmi2StatusKind s, CTYPE* value) { \
        (void)s, (void)value;                                                        \
        CHECK(component);                                                            \
        return refuse(component, #NAME ": " WHY);                                    \
    }
NO_STATUS(fmi2GetStatus, fmi2Status, "doStep never returns fmi2Pending")
NO_STATUS(fmi2GetIntegerStatus, fmi2Integer, "no integer status")
NO_STATUS(fmi2GetBooleanStatus, fmi2Boolean, "no boolean status (terminateSimulation is never requested)")
NO_STATUS(fmi2GetStringStatus, fmi2String, "no string status")

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real* value) {
    CHECK(component);
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return refuse(component, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
    *value = COMPONENT(component)->core.t; /* after a Discard too: where the refused step began (docs/fmu.md) */
    return fmi2OK;
}
