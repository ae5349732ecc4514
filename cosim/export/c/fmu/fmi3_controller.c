/* FMI 3.0 co-simulation interface of the controller FMU: translates the FMI 3.0 calls into
 * controller_instance.c. The interfaces it does not provide (Model Exchange, Scheduled Execution, event
 * mode, clocks) are in models/src/fmi3Unsupported.c, shared with the plants; FMU states are not provided. */
#include <stdlib.h>

#include "controller_instance.h"
#include "fmi3Functions.h"
#include "fmi3Instance.h"

void fmi3_sink(void *environment, const char *name, Status status, const char *category, const char *message) {
    (void)name;
    const Fmi3Sink *sink = environment;
    if (sink && sink->log_message) sink->log_message(sink->environment, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK(c);
    return (fmi3Status)ctrl_set_debug_logging(INSTANCE(c), loggingOn);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    Fmi3Instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->sink.log_message = logMessage;
    c->sink.environment = instanceEnvironment;
    c->inst = ctrl_new("fmi3InstantiateCoSimulation", instanceName, instantiationToken, fmi3_sink, &c->sink,
                       loggingOn);
    if (!c->inst) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (!c) return;
    ctrl_free(INSTANCE(c));
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK(c);
    return (fmi3Status)ctrl_enter_initialization(INSTANCE(c), "fmi3EnterInitializationMode", startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)ctrl_exit_initialization(INSTANCE(c), "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)ctrl_terminate(INSTANCE(c), "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)ctrl_reset(INSTANCE(c));
}

CTRL_VALUE_ACCESS(fmi3Float64, float64)
CTRL_VALUE_ACCESS(fmi3Int32, int32)

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    CHECK(c);
    return (fmi3Status)ctrl_get_values(INSTANCE(c), "fmi3GetFloat64", CTRL_REAL, vr, nvr, values, nValues,
                                       store_float64);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    CHECK(c);
    return (fmi3Status)ctrl_get_values(INSTANCE(c), "fmi3GetInt32", CTRL_INTEGER, vr, nvr, values, nValues,
                                       store_int32);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    CHECK(c);
    return (fmi3Status)ctrl_set_values(INSTANCE(c), "fmi3SetFloat64", CTRL_REAL, vr, nvr, values, nValues,
                                       load_float64);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    CHECK(c);
    return (fmi3Status)ctrl_set_values(INSTANCE(c), "fmi3SetInt32", CTRL_INTEGER, vr, nvr, values, nValues,
                                       load_int32);
}

/* types this FMU has no variables of: an empty call is fine */
#define NO_SUCH_TYPE(c, name, nvr) do { CHECK(c); if ((nvr) == 0) return fmi3OK; \
    NOT_SUPPORTED(c, name " (this FMU has no variables of this type)"); } while (0)

#define ABSENT_TYPE(T, Type)                                                                                    \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[],            \
                             size_t nValues) {                                                                  \
        (void)vr; (void)values; (void)nValues;                                                                  \
        NO_SUCH_TYPE(c, "fmi3Get" #Type, nvr);                                                                  \
    }                                                                                                           \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T values[],      \
                             size_t nValues) {                                                                  \
        (void)vr; (void)values; (void)nValues;                                                                  \
        NO_SUCH_TYPE(c, "fmi3Set" #Type, nvr);                                                                  \
    }

ABSENT_TYPE(fmi3Float32, Float32)
ABSENT_TYPE(fmi3Int8, Int8)
ABSENT_TYPE(fmi3UInt8, UInt8)
ABSENT_TYPE(fmi3Int16, Int16)
ABSENT_TYPE(fmi3UInt16, UInt16)
ABSENT_TYPE(fmi3UInt32, UInt32)
ABSENT_TYPE(fmi3Int64, Int64)
ABSENT_TYPE(fmi3UInt64, UInt64)
ABSENT_TYPE(fmi3Boolean, Boolean)
ABSENT_TYPE(fmi3String, String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    NO_SUCH_TYPE(c, "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    NO_SUCH_TYPE(c, "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    NO_SUCH_TYPE(c, "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    NO_SUCH_TYPE(c, "fmi3SetClock", nvr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    NOT_SUPPORTED(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    NOT_SUPPORTED(c, "fmi3GetVariableDependencies");
}

/* FMU states: the controller's workspaces live on the heap; not provided */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *s) { (void)s; NOT_SUPPORTED(c, "fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) { (void)s; NOT_SUPPORTED(c, "fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *s) { (void)s; NOT_SUPPORTED(c, "fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t *size) {
    (void)s; (void)size;
    NOT_SUPPORTED(c, "fmi3SerializedFMUStateSize");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte bytes[], size_t size) {
    (void)s; (void)bytes; (void)size;
    NOT_SUPPORTED(c, "fmi3SerializeFMUState");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *s) {
    (void)s; (void)bytes; (void)size;
    NOT_SUPPORTED(c, "fmi3DeserializeFMUState");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(c, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(c, "fmi3GetAdjointDerivative");
}

/* Co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance c) { NOT_SUPPORTED(c, "fmi3EnterStepMode (the FMU has no event mode)"); }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    NOT_SUPPORTED(c, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    const CtrlStatus status = ctrl_do_step(INSTANCE(c), "fmi3DoStep", currentCommunicationPoint,
                                           communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = ctrl_time(INSTANCE(c));
    return (fmi3Status)status;
}
