/* FMI 2.0 co-simulation interface, shared by every plant and the controller FMU: translates the FMI 2.0
 * calls into an instance (instance.h). */
#include <stdlib.h>

#include "fmi2Functions.h"
#include "instance.h"

typedef struct {
    Instance *inst;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
} Fmi2Sink;

/* The FMI 2.0 logger takes a printf format: pass the message with '%' escaped. */
static void fmi2_sink(void *environment, const char *name, Status status, const char *category, const char *message) {
    const Fmi2Sink *sink = environment;
    if (!sink || !sink->logger) return;
    char escaped[1024];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    sink->logger(sink->environment, name, (fmi2Status)status, category, escaped);
}

#define INSTANCE(c) (((Fmi2Sink *)(c))->inst)
#define CHECK(c) do { if (!(c)) return fmi2Error; } while (0)
#define NOT_SUPPORTED(c, name) do { CHECK(c); return (fmi2Status)instance_not_supported(INSTANCE(c), name); } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK(c);
    return (fmi2Status)instance_set_debug_logging(INSTANCE(c), loggingOn);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    Fmi2Sink *sink = calloc(1, sizeof *sink);
    if (!sink) return NULL;
    if (functions) {
        sink->logger = functions->logger;
        sink->environment = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        fmi2_sink(sink, instanceName ? instanceName : "", STATUS_ERROR, "logStatusError",
                  "fmi2Instantiate: this FMU supports co-simulation only (fmuType = fmi2ModelExchange)");
        free(sink);
        return NULL;
    }
    sink->inst = instance_new("fmi2Instantiate", instanceName, fmuGUID, fmi2_sink, sink, loggingOn);
    if (!sink->inst) {
        free(sink);
        return NULL;
    }
    return sink;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    instance_free(INSTANCE(c));
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK(c);
    return (fmi2Status)instance_setup_experiment(INSTANCE(c), "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)instance_enter_initialization(INSTANCE(c), "fmi2EnterInitializationMode",
                                                     instance_time(INSTANCE(c)));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)instance_exit_initialization(INSTANCE(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)instance_terminate(INSTANCE(c), "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)instance_reset(INSTANCE(c));
}

/* get and set: how an element of each array type travels as a double (the loop is instance.c's) */
VALUE_ACCESS(fmi2Real, real)
VALUE_ACCESS(fmi2Integer, integer)
VALUE_ACCESS(fmi2Boolean, boolean)

#define GET(c, name, type, vr, nvr, value, store)                                                             \
    do {                                                                                                        \
        CHECK(c);                                                                                               \
        return (fmi2Status)instance_get_values(INSTANCE(c), name, type, vr, nvr, value, nvr, store);           \
    } while (0)

#define SET(c, name, type, vr, nvr, value, load)                                                              \
    do {                                                                                                        \
        CHECK(c);                                                                                               \
        return (fmi2Status)instance_set_values(INSTANCE(c), name, type, vr, nvr, value, nvr, load);            \
    } while (0)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GET(c, "fmi2GetReal", TYPE_REAL, vr, nvr, value, store_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    GET(c, "fmi2GetInteger", TYPE_INTEGER, vr, nvr, value, store_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    GET(c, "fmi2GetBoolean", TYPE_BOOLEAN, vr, nvr, value, store_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    NOT_SUPPORTED(c, "fmi2GetString (this FMU has no String variables)");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    SET(c, "fmi2SetReal", TYPE_REAL, vr, nvr, value, load_real);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    SET(c, "fmi2SetInteger", TYPE_INTEGER, vr, nvr, value, load_integer);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    SET(c, "fmi2SetBoolean", TYPE_BOOLEAN, vr, nvr, value, load_boolean);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    NOT_SUPPORTED(c, "fmi2SetString (this FMU has no String variables)");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)instance_get_state(INSTANCE(c), "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(c);
    return (fmi2Status)instance_set_state(INSTANCE(c), "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)instance_free_state(INSTANCE(c), "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK(c);
    return (fmi2Status)instance_serialized_size(INSTANCE(c), "fmi2SerializedFMUstateSize", size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    CHECK(c);
    return (fmi2Status)instance_serialize(INSTANCE(c), "fmi2SerializeFMUstate", FMUstate,
                                          (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)instance_deserialize(INSTANCE(c), "fmi2DeSerializeFMUstate",
                                            (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    NOT_SUPPORTED(c, "fmi2GetDirectionalDerivative");
}

/* Model exchange: not supported */
fmi2Status fmi2EnterEventMode(fmi2Component c) { NOT_SUPPORTED(c, "fmi2EnterEventMode"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    (void)eventInfo;
    NOT_SUPPORTED(c, "fmi2NewDiscreteStates");
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { NOT_SUPPORTED(c, "fmi2EnterContinuousTimeMode"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_SUPPORTED(c, "fmi2CompletedIntegratorStep");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    NOT_SUPPORTED(c, "fmi2SetTime");
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_SUPPORTED(c, "fmi2SetContinuousStates");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetDerivatives");
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    NOT_SUPPORTED(c, "fmi2GetEventIndicators");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetContinuousStates");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetNominalsOfContinuousStates");
}

/* Co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    NOT_SUPPORTED(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    NOT_SUPPORTED(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    return (fmi2Status)instance_do_step(INSTANCE(c), "fmi2DoStep", currentCommunicationPoint,
                                        communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) { NOT_SUPPORTED(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c);
    CHECK(value);
    if (s != fmi2LastSuccessfulTime) NOT_SUPPORTED(c, "fmi2GetRealStatus (other than fmi2LastSuccessfulTime)");
    *value = instance_time(INSTANCE(c));
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c);
    CHECK(value);
    if (s != fmi2Terminated) NOT_SUPPORTED(c, "fmi2GetBooleanStatus (other than fmi2Terminated)");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetStringStatus");
}
