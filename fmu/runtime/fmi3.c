/* contractile FMU runtime: the FMI 3.0 interface (Model Exchange and Co-Simulation
 * in one binary) over component.c. Every function of the standard is exported;
 * those whose capability flag is false return fmi3Error with a message. */
#include <stdlib.h>
#include <string.h>

#include "component.h"
#include "fmi3Functions.h"

typedef struct {
    cx_instance x; /* first: an fmi3Instance is a cx_instance to the shared functions */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
} instance;

static void log_refusal(const cx_instance* x, cx_status status, const char* category, const char* message) {
    const instance* inst = (const instance*)x;
    if (inst->logger != NULL) inst->logger(inst->environment, (fmi3Status)status, category, message);
}

static fmi3Status status_of(fmi3Instance handle, int result) { return (fmi3Status)cx_status_of(handle, result); }

/* a macro, so that the format's arguments go through to cx_error */
#define refuse(handle, ...) ((fmi3Status)cx_error((handle), __VA_ARGS__))
#define COMPONENT(handle) (&((instance*)(handle))->x.c)

#define CHECK(handle)                           \
    do {                                        \
        if ((handle) == NULL) return fmi3Error; \
    } while (0)

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance handle, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)loggingOn;
    CHECK(handle);
    return (fmi3Status)cx_set_debug_logging(handle, nCategories, categories);
}

static instance* instantiate(fmi3String token, fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger,
                             int model_exchange) {
    if (token == NULL || strcmp(token, CX_GUID) != 0) {
        if (logger) logger(environment, fmi3Error, "logStatusError", "instantiationToken does not match this FMU");
        return NULL;
    }
    instance* inst = (instance*)calloc(1, sizeof(instance));
    if (inst == NULL) return NULL;
    cx_component_reset(&inst->x.c, model_exchange);
    inst->x.log = log_refusal;
    inst->x.allocate = calloc;
    inst->x.release = free;
    inst->environment = environment;
    inst->logger = logger;
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)resourcePath, (void)visible, (void)loggingOn;
    return instantiate(instantiationToken, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)instanceName, (void)resourcePath, (void)visible, (void)loggingOn, (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables, (void)intermediateUpdate;
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "eventModeUsed and intermediate variables are not supported (hasEventMode = false)");
        return NULL;
    }
    return instantiate(instantiationToken, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not provided by this FMU");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance handle) { free(handle); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance handle, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CHECK(handle);
    if (cx_setup(COMPONENT(handle), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
        return status_of(handle, -1);
    return status_of(handle, cx_enter_initialization(COMPONENT(handle)));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance handle) {
    CHECK(handle);
    return status_of(handle, cx_exit_initialization(COMPONENT(handle)));
}

static fmi3Status me_only(fmi3Instance handle, const char* function) {
    CHECK(handle);
    return status_of(handle, cx_model_exchange_only(COMPONENT(handle), function));
}

fmi3Status fmi3EnterEventMode(fmi3Instance handle) { return me_only(handle, "fmi3EnterEventMode"); }

fmi3Status fmi3Terminate(fmi3Instance handle) {
    CHECK(handle);
    return status_of(handle, cx_terminate(COMPONENT(handle)));
}

fmi3Status fmi3Reset(fmi3Instance handle) {
    CHECK(handle);
    cx_component_reset(COMPONENT(handle), COMPONENT(handle)->model_exchange);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    CHECK(handle);
    cx_component* c = COMPONENT(handle);
    if (nvr > 0 && (vr == NULL || values == NULL)) return refuse(handle, "fmi3GetFloat64: NULL argument");
    if (nValues != nvr) return refuse(handle, "fmi3GetFloat64: all variables are scalars, so nValues must be %zu, got %zu", nvr, nValues);
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == 0) {
            values[i] = c->phase == CX_INSTANTIATED ? c->t_start : c->core.t;
            continue;
        }
        int result = cx_get_value(c, vr[i], &values[i]);
        if (result) return status_of(handle, result);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    CHECK(handle);
    if (nvr > 0 && (vr == NULL || values == NULL)) return refuse(handle, "fmi3SetFloat64: NULL argument");
    if (nValues != nvr) return refuse(handle, "fmi3SetFloat64: all variables are scalars, so nValues must be %zu, got %zu", nvr, nValues);
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == 0) return refuse(handle, "time (value reference 0) cannot be set with fmi3SetFloat64");
        int result = cx_set_value(COMPONENT(handle), vr[i], values[i]);
        if (result) return status_of(handle, result);
    }
    return fmi3OK;
}

/* The model has Float64 variables only. */
#define NO_VARIABLES(NAME, CTYPE, CONST)                                                                 \
    fmi3Status NAME(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, CONST CTYPE values[], \
                    size_t nValues) {                                                                    \
        (void)vr, (void)values, (void)nValues;                                                           \
        CHECK(handle);                                                                                   \
        return nvr == 0 ? fmi3OK : refuse(handle, #NAME ": the model has no variables of this type");   \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetInt32, fmi3Int32, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetInt32, fmi3Int32, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetBoolean, fmi3Boolean, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetBinary: the model has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetBinary: the model has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)values;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetClock: the model has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)values;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetClock: the model has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance handle, fmi3ValueReference valueReference, size_t* n) {
    (void)valueReference, (void)n;
    CHECK(handle);
    return refuse(handle, "fmi3GetNumberOfVariableDependencies: not provided (the dependencies are in modelDescription.xml)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance handle, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    CHECK(handle);
    return refuse(handle, "fmi3GetVariableDependencies: not provided (providesPerElementDependencies = false)");
}

/* --- FMU state: a copy of the component ----------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance handle, fmi3FMUState* state) {
    CHECK(handle);
    return (fmi3Status)cx_get_state(handle, state);
}

fmi3Status fmi3SetFMUState(fmi3Instance handle, fmi3FMUState state) {
    CHECK(handle);
    return (fmi3Status)cx_set_state(handle, state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance handle, fmi3FMUState* state) {
    CHECK(handle);
    return (fmi3Status)cx_free_state(handle, state);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance handle, fmi3FMUState state, size_t* size) {
    CHECK(handle);
    return (fmi3Status)cx_serialized_size(handle, state, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance handle, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    CHECK(handle);
    return (fmi3Status)cx_serialize(handle, state, bytes, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance handle, const fmi3Byte bytes[], size_t size, fmi3FMUState* state) {
    CHECK(handle);
    return (fmi3Status)cx_deserialize(handle, bytes, size, state);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance handle, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    CHECK(handle);
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return refuse(handle, "fmi3GetDirectionalDerivative: all variables are scalars, so nSeed must be nKnowns and "
                              "nSensitivity nUnknowns");
    if ((nUnknowns > 0 && (unknowns == NULL || sensitivity == NULL)) || (nKnowns > 0 && (knowns == NULL || seed == NULL)))
        return refuse(handle, "fmi3GetDirectionalDerivative: NULL argument");
    return status_of(handle, cx_get_directional(COMPONENT(handle), unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance handle, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    CHECK(handle);
    return refuse(handle, "fmi3GetAdjointDerivative: not provided (providesAdjointDerivatives = false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance handle) {
    CHECK(handle);
    return refuse(handle, "fmi3EnterConfigurationMode: the model has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance handle) {
    CHECK(handle);
    return refuse(handle, "fmi3ExitConfigurationMode: the model has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)intervals, (void)qualifiers;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetIntervalDecimal: the model has no clocks");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)counters, (void)resolutions, (void)qualifiers;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetIntervalFraction: the model has no clocks");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr, (void)shifts;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetShiftDecimal: the model has no clocks");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3GetShiftFraction: the model has no clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)intervals;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetIntervalDecimal: the model has no clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetIntervalFraction: the model has no clocks");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr, (void)shifts;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetShiftDecimal: the model has no clocks");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    CHECK(handle);
    return nvr == 0 ? fmi3OK : refuse(handle, "fmi3SetShiftFraction: the model has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance handle) {
    CHECK(handle);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance handle, fmi3Boolean* discreteStatesNeedUpdate,
                                    fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged,
                                    fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined,
                                    fmi3Float64* nextEventTime) {
    CHECK(handle);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* --- Model Exchange ---------------------------------------------------------- */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance handle) { return me_only(handle, "fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance handle, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    fmi3Status status = me_only(handle, "fmi3CompletedIntegratorStep");
    if (status != fmi3OK) return status;
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return refuse(handle, "fmi3CompletedIntegratorStep: NULL argument");
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance handle, fmi3Float64 time) {
    CHECK(handle);
    return status_of(handle, cx_set_time(COMPONENT(handle), time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance handle, const fmi3Float64 x[], size_t nx) {
    CHECK(handle);
    if (nx > 0 && x == NULL) return refuse(handle, "fmi3SetContinuousStates: continuousStates is NULL");
    return status_of(handle, cx_set_states(COMPONENT(handle), x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance handle, fmi3Float64 derivatives[], size_t nx) {
    CHECK(handle);
    if (nx > 0 && derivatives == NULL) return refuse(handle, "fmi3GetContinuousStateDerivatives: derivatives is NULL");
    return status_of(handle, cx_get_derivatives(COMPONENT(handle), derivatives, nx));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance handle, fmi3Float64 eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK(handle);
    return ni == 0 ? fmi3OK : refuse(handle, "the model has no event indicators, got %zu", ni);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance handle, fmi3Float64 x[], size_t nx) {
    CHECK(handle);
    if (nx > 0 && x == NULL) return refuse(handle, "fmi3GetContinuousStates: continuousStates is NULL");
    return status_of(handle, cx_get_states(COMPONENT(handle), x, nx));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance handle, fmi3Float64 nominals[], size_t nx) {
    CHECK(handle);
    if (nx > 0 && nominals == NULL) return refuse(handle, "fmi3GetNominalsOfContinuousStates: nominals is NULL");
    return status_of(handle, cx_get_nominals(COMPONENT(handle), nominals, nx));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance handle, size_t* n) {
    CHECK(handle);
    if (n == NULL) return refuse(handle, "fmi3GetNumberOfEventIndicators: NULL argument");
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance handle, size_t* n) {
    CHECK(handle);
    if (n == NULL) return refuse(handle, "fmi3GetNumberOfContinuousStates: NULL argument");
    *n = CX_NQ;
    return fmi3OK;
}

/* --- Co-Simulation ----------------------------------------------------------- */
fmi3Status fmi3EnterStepMode(fmi3Instance handle) {
    CHECK(handle);
    return refuse(handle, "fmi3EnterStepMode: the FMU has no event mode in Co-Simulation (it is in step mode after initialization)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    CHECK(handle);
    return refuse(handle, "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3DoStep(fmi3Instance handle, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded,
                      fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(handle);
    fmi3Status status = status_of(handle, cx_do_step(COMPONENT(handle), currentCommunicationPoint, communicationStepSize));
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = COMPONENT(handle)->core.t; /* after a Discard: where the step began */
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance handle, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    CHECK(handle);
    return refuse(handle, "fmi3ActivateModelPartition: Scheduled Execution is not provided by this FMU");
}
