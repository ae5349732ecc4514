/* FMI 3.0 co-simulation interface, shared by every plant and the controller FMU: translates the FMI 3.0
 * calls into an instance (instance.h). The functions of the interfaces these FMUs do not provide are in
 * fmi3Unsupported.c. */
#include <stdlib.h>

#include "fmi3Functions.h"
#include "fmi3Instance.h"
#include "instance.h"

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
    return (fmi3Status)instance_set_debug_logging(INSTANCE(c), loggingOn);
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
    c->inst = instance_new("fmi3InstantiateCoSimulation", instanceName, instantiationToken, fmi3_sink, &c->sink,
                           loggingOn);
    if (!c->inst) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (!c) return;
    instance_free(INSTANCE(c));
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK(c);
    return (fmi3Status)instance_enter_initialization(INSTANCE(c), "fmi3EnterInitializationMode", startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)instance_exit_initialization(INSTANCE(c), "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)instance_terminate(INSTANCE(c), "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)instance_reset(INSTANCE(c));
}

/* get and set: how an element of each array type travels as a double (the loop is instance.c's) */
VALUE_ACCESS(fmi3Float64, float64)
VALUE_ACCESS(fmi3Int64, int64)
VALUE_ACCESS(fmi3Int32, int32)
VALUE_ACCESS(fmi3Boolean, boolean)

/* FMI 3.0 passes the array length (nValues) apart from the number of value references */
#define GET(c, name, type, vr, nvr, values, nValues, store)                                                   \
    do {                                                                                                        \
        CHECK(c);                                                                                               \
        return (fmi3Status)instance_get_values(INSTANCE(c), name, type, vr, nvr, values, nValues, store);      \
    } while (0)

#define SET(c, name, type, vr, nvr, values, nValues, load)                                                    \
    do {                                                                                                        \
        CHECK(c);                                                                                               \
        return (fmi3Status)instance_set_values(INSTANCE(c), name, type, vr, nvr, values, nValues, load);       \
    } while (0)

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    GET(c, "fmi3GetFloat64", TYPE_REAL, vr, nvr, values, nValues, store_float64);
}

fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues) {
    GET(c, "fmi3GetInt64", TYPE_INTEGER, vr, nvr, values, nValues, store_int64);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    GET(c, "fmi3GetInt32", TYPE_INT32, vr, nvr, values, nValues, store_int32);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    GET(c, "fmi3GetBoolean", TYPE_BOOLEAN, vr, nvr, values, nValues, store_boolean);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    SET(c, "fmi3SetFloat64", TYPE_REAL, vr, nvr, values, nValues, load_float64);
}

fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues) {
    SET(c, "fmi3SetInt64", TYPE_INTEGER, vr, nvr, values, nValues, load_int64);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    SET(c, "fmi3SetInt32", TYPE_INT32, vr, nvr, values, nValues, load_int32);
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    SET(c, "fmi3SetBoolean", TYPE_BOOLEAN, vr, nvr, values, nValues, load_boolean);
}

/* types no FMU of this project has variables of (an instance answers for the others) */
#define NO_SUCH_TYPE(c, name, nvr) do { if ((nvr) == 0) { CHECK(c); return fmi3OK; } \
    NOT_SUPPORTED(c, name " (this FMU has no variables of this type)"); } while (0)

#define GETTER(T, Type)                                                                                         \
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

GETTER(fmi3Float32, Float32)
GETTER(fmi3Int8, Int8)
GETTER(fmi3UInt8, UInt8)
GETTER(fmi3Int16, Int16)
GETTER(fmi3UInt16, UInt16)
GETTER(fmi3UInt32, UInt32)
GETTER(fmi3UInt64, UInt64)
GETTER(fmi3String, String)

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

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)instance_get_state(INSTANCE(c), "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    CHECK(c);
    return (fmi3Status)instance_set_state(INSTANCE(c), "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)instance_free_state(INSTANCE(c), "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    CHECK(c);
    return (fmi3Status)instance_serialized_size(INSTANCE(c), "fmi3SerializedFMUStateSize", size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    CHECK(c);
    return (fmi3Status)instance_serialize(INSTANCE(c), "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)instance_deserialize(INSTANCE(c), "fmi3DeserializeFMUState", serializedState, size, FMUState);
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
    const Status status = instance_do_step(INSTANCE(c), "fmi3DoStep", currentCommunicationPoint,
                                           communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = instance_time(INSTANCE(c));
    return (fmi3Status)status;
}
