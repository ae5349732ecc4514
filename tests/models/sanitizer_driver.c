/* Memory-safety driver for the plant FMUs (test only). Compiled together with an FMU's sources/ and
 * -fsanitize=address,undefined, with -DFMI_MAJOR=2 or 3: runs many instantiate/step/state/free cycles
 * and every bad-value case, and checks that each refusal returns an error status with a message. The
 * plant's variables come from its generated table (model_variables.h): the one input, the outputs, the
 * Integer/Enumeration parameter (cycled through its range), initial_position and internal_step, and
 * every parameter's range for the bad values, so one driver serves every plant.
 * Usage: driver CYCLES. Exit status 0 when every expectation held. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_variables.h"
#if FMI_MAJOR == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif

static int messages = 0;
static int failures = 0;
static char last[1024] = "";

#define EXPECT(cond, what)                                                                  \
    do {                                                                                    \
        if (!(cond)) {                                                                      \
            failures++;                                                                     \
            fprintf(stderr, "FAILED: %s (last message: %s)\n", what, last);                 \
        }                                                                                   \
    } while (0)

#define REFUSED(call, what)                                                                 \
    do {                                                                                    \
        const int before = messages;                                                        \
        const int status = (int)(call);                                                     \
        EXPECT(status >= 2 && messages > before, what);                                     \
    } while (0)

static unsigned int vr_of(const char *name) {
    for (size_t i = 0; i < MODEL_VARIABLE_COUNT; i++)
        if (strcmp(MODEL_VARIABLES[i].name, name) == 0) return MODEL_VARIABLES[i].vr;
    fprintf(stderr, "no variable %s\n", name);
    exit(2);
}

/* The first variable of this causality and type (-1: none). */
static int index_of(Causality causality, VariableType type) {
    for (size_t i = 0; i < MODEL_VARIABLE_COUNT; i++)
        if (MODEL_VARIABLES[i].causality == causality && MODEL_VARIABLES[i].type == type) return (int)i;
    return -1;
}

static void remember(const char *message) {
    messages++;
    snprintf(last, sizeof last, "%s", message);
}

#if FMI_MAJOR == 2
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    remember(message);
}
static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
typedef fmi2Component Handle;
static Handle make(const char *token) {
    return fmi2Instantiate("asan", fmi2CoSimulation, token, "file:///nonexistent", &callbacks, fmi2False, fmi2False);
}
static int set_real(Handle c, unsigned int vr, double v) { return fmi2SetReal(c, &vr, 1, &v); }
static int set_int(Handle c, unsigned int vr, int v) { return fmi2SetInteger(c, &vr, 1, &v); }
static int get_real(Handle c, unsigned int vr, double *v) { return fmi2GetReal(c, &vr, 1, v); }
static int get_bool(Handle c, unsigned int vr, int *v) { return fmi2GetBoolean(c, &vr, 1, v); }
static int init(Handle c) {
    int s = fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (!s) s = fmi2EnterInitializationMode(c);
    return s ? s : (int)fmi2ExitInitializationMode(c);
}
static int step(Handle c, double t, double h) { return fmi2DoStep(c, t, h, fmi2True); }
static int reset(Handle c) { return fmi2Reset(c); }
static void destroy(Handle c) { fmi2FreeInstance(c); }
/* the FMU-state calls, under one name for both versions (used by the helpers after #endif) */
typedef fmi2FMUstate State;
typedef fmi2Byte Byte;
#define GET_STATE fmi2GetFMUstate
#define SET_STATE fmi2SetFMUstate
#define FREE_STATE fmi2FreeFMUstate
#define STATE_SIZE fmi2SerializedFMUstateSize
#define SERIALIZE fmi2SerializeFMUstate
#define DESERIALIZE fmi2DeSerializeFMUstate
#else
static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)status; (void)category;
    remember(message);
}
typedef fmi3Instance Handle;
static Handle make(const char *token) {
    return fmi3InstantiateCoSimulation("asan", token, "/nonexistent/", fmi3False, fmi3False, fmi3False, fmi3False,
                                       NULL, 0, NULL, log_message, NULL);
}
static int set_real(Handle c, unsigned int vr, double v) { return fmi3SetFloat64(c, &vr, 1, &v, 1); }
static int set_int(Handle c, unsigned int vr, int v) {
    const fmi3Int64 value = v;
    return fmi3SetInt64(c, &vr, 1, &value, 1);
}
static int get_real(Handle c, unsigned int vr, double *v) { return fmi3GetFloat64(c, &vr, 1, v, 1); }
static int get_bool(Handle c, unsigned int vr, int *v) {
    fmi3Boolean b = fmi3False;
    const int s = fmi3GetBoolean(c, &vr, 1, &b, 1);
    *v = b;
    return s;
}
static int init(Handle c) {
    const int s = fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
    return s ? s : (int)fmi3ExitInitializationMode(c);
}
static int step(Handle c, double t, double h) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last_time;
    return fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last_time);
}
static int reset(Handle c) { return fmi3Reset(c); }
static void destroy(Handle c) { fmi3FreeInstance(c); }
typedef fmi3FMUState State;
typedef fmi3Byte Byte;
#define GET_STATE fmi3GetFMUState
#define SET_STATE fmi3SetFMUState
#define FREE_STATE fmi3FreeFMUState
#define STATE_SIZE fmi3SerializedFMUStateSize
#define SERIALIZE fmi3SerializeFMUState
#define DESERIALIZE fmi3DeserializeFMUState
#endif

/* get, serialise, deserialise and set a state, then overwrite an existing state */
static int state_roundtrip(Handle c) {
    State state = NULL, copy = NULL;
    size_t size = 0;
    int s = GET_STATE(c, &state);
    if (!s) s = STATE_SIZE(c, state, &size);
    Byte *bytes = malloc(size);
    if (!s) s = SERIALIZE(c, state, bytes, size);
    if (!s) s = DESERIALIZE(c, bytes, size, &copy);
    if (!s) s = SET_STATE(c, copy);
    if (!s) s = GET_STATE(c, &state); /* overwrite an existing state */
    free(bytes);
    FREE_STATE(c, &state);
    FREE_STATE(c, &copy);
    return s;
}

/* deserialise `size` zero bytes */
static int bad_state(Handle c, size_t size) {
    State state = NULL;
    Byte *bytes = calloc(size ? size : 1, 1);
    const int s = DESERIALIZE(c, bytes, size, &state);
    free(bytes);
    FREE_STATE(c, &state);
    return s;
}

static size_t state_size(Handle c) {
    size_t size = 0;
    STATE_SIZE(c, NULL, &size);
    return size;
}

/* The variables the driver uses: the Real input, the Integer/Enumeration model parameter (and how many
 * values it has), a Real output, initial_position and internal_step. */
typedef struct {
    int input, model, output;
    unsigned int u, friction, x0, internal_step;
    int models;
} Plant;

static int find_plant(Plant *p) {
    p->input = index_of(CAUSALITY_INPUT, TYPE_REAL);
    p->model = index_of(CAUSALITY_PARAMETER, TYPE_INTEGER);
    p->output = index_of(CAUSALITY_OUTPUT, TYPE_REAL);
    if (p->input < 0 || p->model < 0 || p->output < 0) return 0;
    p->u = MODEL_VARIABLES[p->input].vr;
    p->friction = MODEL_VARIABLES[p->model].vr;
    p->models = (int)MODEL_VARIABLES[p->model].max + 1;
    p->x0 = vr_of("initial_position");
    p->internal_step = vr_of("internal_step");
    return 1;
}

/* Read every output; their sum (Boolean outputs count 0). */
static double read_outputs(Handle c) {
    double sum = 0.0;
    for (size_t j = 0; j < MODEL_VARIABLE_COUNT; j++) {
        const ModelVariable *v = &MODEL_VARIABLES[j];
        if (v->causality != CAUSALITY_OUTPUT) continue;
        double value = 0.0;
        int flag = 0;
        if (v->type == TYPE_REAL) EXPECT(get_real(c, v->vr, &value) == 0, "get a Real output");
        else EXPECT(get_bool(c, v->vr, &flag) == 0, "get a Boolean output");
        sum += value;
    }
    return sum;
}

/* Many instantiate/step/state/reset/free cycles over every model; the checksum of the outputs. */
static double run_cycles(const Plant *p, int cycles) {
    double sum = 0.0;
    for (int i = 0; i < cycles; i++) {
        Handle c = make(MODEL_TOKEN);
        EXPECT(c != NULL, "instantiate");
        if (!c) continue;
        EXPECT(set_int(c, p->friction, i % p->models) == 0, "set the model parameter");
        EXPECT(set_real(c, p->x0, 0.001 * i) == 0, "set initial_position");
        EXPECT(set_real(c, p->internal_step, i % 2 ? 1e-4 : 3e-4) == 0, "set internal_step");
        EXPECT(init(c) == 0, "initialise");
        double t = 0.0;
        for (int k = 0; k < 20; k++) {
            const double h = k % 5 == 4 ? 0.00037 : 0.001;
            EXPECT(set_real(c, p->u, 1.5 * sin(0.3 * k + i)) == 0, "set the input");
            EXPECT(step(c, t, h) == 0, "step");
            t += h;
            sum += read_outputs(c);
        }
        if (i % 7 == 0) EXPECT(state_roundtrip(c) == 0, "state round trip");
        if (i % 11 == 0) {
            EXPECT(reset(c) == 0, "reset");
            EXPECT(init(c) == 0, "initialise after reset");
            EXPECT(step(c, 0.0, 0.003) == 0, "step after reset");
        }
        destroy(c);
    }
    return sum;
}

/* Every value out of the variable's range or not finite is refused. The first fixed parameter with a
 * positive minimum (-1: none). */
static int refuse_bad_real_values(Handle c) {
    char what[160];
    int fixed = -1;
    for (size_t j = 0; j < MODEL_VARIABLE_COUNT; j++) {
        const ModelVariable *v = &MODEL_VARIABLES[j];
        if (v->type != TYPE_REAL || (v->causality != CAUSALITY_PARAMETER && v->causality != CAUSALITY_INPUT)) continue;
        if (fixed < 0 && v->variability == VARIABILITY_FIXED && v->min > 0.0) fixed = (int)j;
        const double bad[] = {NAN, INFINITY, -INFINITY};
        for (int b = 0; b < 3; b++) {
            snprintf(what, sizeof what, "%s = %g", v->name, bad[b]);
            REFUSED(set_real(c, v->vr, bad[b]), what);
        }
        if (isfinite(v->min)) {
            snprintf(what, sizeof what, "%s below its minimum", v->name);
            REFUSED(set_real(c, v->vr, v->min - fmax(1.0, fabs(v->min))), what);
            if (v->min > 0.0) {
                snprintf(what, sizeof what, "%s = 0", v->name);
                REFUSED(set_real(c, v->vr, 0.0), what);
            }
        }
        if (isfinite(v->max)) {
            snprintf(what, sizeof what, "%s above its maximum", v->name);
            REFUSED(set_real(c, v->vr, v->max + fmax(1.0, fabs(v->max))), what);
        }
    }
    return fixed;
}

/* Every bad value and call is refused with an error status and a message, and nothing breaks. */
static void refuse_bad_calls(const Plant *p) {
    Handle c = make(MODEL_TOKEN);
    EXPECT(c != NULL, "instantiate for bad values");
    int fixed = refuse_bad_real_values(c);
    EXPECT(fixed >= 0, "a fixed parameter with a positive minimum");
    if (fixed < 0) fixed = p->input;
    REFUSED(set_int(c, p->friction, p->models), "model parameter above its range");
    REFUSED(set_int(c, p->friction, -1), "model parameter below its range");
    REFUSED(set_int(c, MODEL_VARIABLES[fixed].vr, 1), "a Real parameter set as an integer");
    REFUSED(set_real(c, 99999u, 1.0), "unknown value reference");
    REFUSED(set_real(c, MODEL_VARIABLES[p->output].vr, 1.0), "set an output");
    REFUSED(step(c, 0.0, 0.01), "step before initialisation");
    EXPECT(init(c) == 0, "initialise for bad values");
    REFUSED(set_real(c, MODEL_VARIABLES[fixed].vr, 2.0 * MODEL_VARIABLES[fixed].start),
            "fixed parameter after initialisation");
    REFUSED(step(c, 0.5, 0.01), "communication point is not the current time");
    REFUSED(step(c, 0.0, 0.0), "step size 0");
    REFUSED(step(c, 0.0, -0.01), "negative step size");
    REFUSED(step(c, 0.0, NAN), "NaN step size");
    REFUSED(step(c, NAN, 0.01), "NaN communication point");
    REFUSED(bad_state(c, state_size(c)), "zeroed serialised state");
    REFUSED(bad_state(c, 3), "short serialised state");
    REFUSED(bad_state(c, 0), "empty serialised state");
    EXPECT(step(c, 0.0, 0.01) == 0, "step after the refusals");
    destroy(c);

    /* instantiation that must fail, and calls on no instance */
    const int before = messages;
    EXPECT(make("{not-this-fmu}") == NULL, "wrong instantiation token");
    EXPECT(messages > before, "message for a wrong token");
    EXPECT(step(NULL, 0.0, 0.01) != 0, "step on NULL");
    EXPECT(set_real(NULL, p->u, 1.0) != 0, "set on NULL");
    destroy(NULL);
}

int main(int argc, char **argv) {
    const int cycles = argc > 1 ? atoi(argv[1]) : 1000;
    Plant plant;
    if (!find_plant(&plant)) {
        fprintf(stderr, "expected a Real input, an Integer/Enumeration parameter and a Real output\n");
        return 2;
    }
    const double sum = run_cycles(&plant, cycles);
    refuse_bad_calls(&plant);
    printf("cycles=%d messages=%d failures=%d checksum=%.6g\n", cycles, messages, failures, sum);
    return failures ? 1 : 0;
}
