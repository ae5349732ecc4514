/* FMI 2.0 co-simulation interface of the controller FMU: translates the FMI 2.0 calls into
 * controller_instance.c. FMU states are not provided (canGetAndSetFMUstate is false). */
#include <stdlib.h>

#include "controller_instance.h"
#include "fmi2Functions.h"

typedef struct {
    CtrlInstance *inst;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
} Fmi2Controller;

/* The FMI 2.0 logger takes a printf format: pass the message with '%' escaped. */
static void fmi2_sink(void *environment, const char *name, CtrlStatus status, const char *category,
                      const char *message) {
    const Fmi2Controller *c = environment;
    if (!c || !c->logger) return;
    char escaped[1024];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    c->logger(c->environment, name, (fmi2Status)status, category, escaped);
}

#define INSTANCE(c) (((Fmi2Controller *)(c))->inst)
#define CHECK(c) do { if (!(c)) return fmi2Error; } while (0)
#define NOT_SUPPORTED(c, name) do { CHECK(c); return (fmi2Status)ctrl_not_supported(INSTANCE(c), name); } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK(c);
    return (fmi2Status)ctrl_set_debug_logging(INSTANCE(c), loggingOn);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    Fmi2Controller *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    if (functions) {
        c->logger = functions->logger;
        c->environment = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        fmi2_sink(c, instanceName ? instanceName : "", CTRL_ERROR, "logStatusError",
                  "fmi2Instantiate: this FMU supports co-simulation only (fmuType = fmi2ModelExchange)");
        free(c);
        return NULL;
    }
    c->inst = ctrl_new("fmi2Instantiate", instanceName, fmuGUID, fmi2_sink, c, loggingOn);
    if (!c->inst) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    ctrl_free(INSTANCE(c));
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK(c);
    return (fmi2Status)ctrl_setup(INSTANCE(c), "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)ctrl_enter_initialization(INSTANCE(c), "fmi2EnterInitializationMode",
                                                 ctrl_time(INSTANCE(c)));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)ctrl_exit_initialization(INSTANCE(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)ctrl_terminate(INSTANCE(c), "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)ctrl_reset(INSTANCE(c));
}

CTRL_VALUE_ACCESS(fmi2Real, real)
CTRL_VALUE_ACCESS(fmi2Integer, integer)

#define ALL ((size_t)-1) /* FMI 2.0 gives no array length: one value per value reference */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)ctrl_get_values(INSTANCE(c), "fmi2GetReal", CTRL_REAL, vr, nvr, value, ALL, store_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)ctrl_get_values(INSTANCE(c), "fmi2GetInteger", CTRL_INTEGER, vr, nvr, value, ALL,
                                       store_integer);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)ctrl_set_values(INSTANCE(c), "fmi2SetReal", CTRL_REAL, vr, nvr, value, ALL, load_real);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)ctrl_set_values(INSTANCE(c), "fmi2SetInteger", CTRL_INTEGER, vr, nvr, value, ALL,
                                       load_integer);
}

/* types this FMU has no variables of: an empty call is fine */
#define NO_SUCH_TYPE(c, name, nvr) do { CHECK(c); if ((nvr) == 0) return fmi2OK; \
    return (fmi2Status)ctrl_not_supported(INSTANCE(c), name " (this FMU has no variables of this type)"); } while (0)

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    NO_SUCH_TYPE(c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    NO_SUCH_TYPE(c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    NO_SUCH_TYPE(c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    NO_SUCH_TYPE(c, "fmi2SetString", nvr);
}

/* FMU states: the controller's workspaces live on the heap; not provided */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; NOT_SUPPORTED(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; NOT_SUPPORTED(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; NOT_SUPPORTED(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s; (void)size;
    NOT_SUPPORTED(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    (void)s; (void)bytes; (void)size;
    NOT_SUPPORTED(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    (void)s; (void)bytes; (void)size;
    NOT_SUPPORTED(c, "fmi2DeSerializeFMUstate");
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
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { (void)time; NOT_SUPPORTED(c, "fmi2SetTime"); }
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
    return (fmi2Status)ctrl_do_step(INSTANCE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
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
    *value = ctrl_time(INSTANCE(c));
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
