/* Memory-safety driver of the controller FMU (tests/cosim/test_export_fmu_sanitizer.py): the FMU's own
 * sources/ compiled with AddressSanitizer and UndefinedBehaviorSanitizer into this program, which runs
 * the FMI calls of a co-simulation for CYCLES samples against a small mass-damper, with move requests
 * (reachable, too short: time-optimal, outside the bounds), then NaN, infinite and out-of-range inputs,
 * wrong calls (value references, types, step sizes, NULL arrays, NULL instance), and a reset after
 * which it runs again. Exit 0 when every call returned what it should; the sanitizers abort on any
 * memory or undefined-behaviour error. Build with -DFMI_MAJOR=2 or 3. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if FMI_MAJOR == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif
#include "eompc_config.h"

#ifndef CYCLES
#define CYCLES 3000
#endif

enum { Y = 1, TARGET = 2, MOTION = 3, REQUEST = 4, OFFSET = 5, U = 6, HORIZON = 9, STATUS = 11, PLAN_U = 20 };

static int failures = 0;
static int errors_logged = 0;

#define EXPECT(cond, ...)                                                                                      \
    do {                                                                                                       \
        if (!(cond)) {                                                                                         \
            fprintf(stderr, "FAILED %s:%d: ", __FILE__, __LINE__);                                            \
            fprintf(stderr, __VA_ARGS__);                                                                      \
            fprintf(stderr, "\n");                                                                             \
            failures++;                                                                                        \
        }                                                                                                      \
    } while (0)

#if FMI_MAJOR == 2
typedef fmi2Component Inst;
#define OK fmi2OK
#define ERROR fmi2Error
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    if (status >= fmi2Error) errors_logged++;
    char text[1024];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    if (getenv("DRIVER_VERBOSE")) fprintf(stderr, "[%d] %s\n", (int)status, text);
}
static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};
static Inst make(const char *token) {
    return fmi2Instantiate("controller", fmi2CoSimulation, token, "", &CALLBACKS, fmi2False, fmi2True);
}
static int start(Inst c, double t0) {
    if (fmi2SetupExperiment(c, fmi2False, 0.0, t0, fmi2False, 0.0) != OK) return ERROR;
    return fmi2EnterInitializationMode(c);
}
static int exit_init(Inst c) { return fmi2ExitInitializationMode(c); }
static int set_real(Inst c, unsigned vr, double v) { return fmi2SetReal(c, &vr, 1, &v); }
static int set_int(Inst c, unsigned vr, int v) { return fmi2SetInteger(c, &vr, 1, &v); }
static int get_real(Inst c, unsigned vr, double *v) { return fmi2GetReal(c, &vr, 1, v); }
static int get_int(Inst c, unsigned vr, int *v) { return fmi2GetInteger(c, &vr, 1, v); }
static int do_step(Inst c, double t, double h) { return fmi2DoStep(c, t, h, fmi2True); }
static int reset(Inst c) { return fmi2Reset(c); }
static void release(Inst c) { fmi2FreeInstance(c); }
static int get_plan(Inst c, double *u) {
    fmi2ValueReference vrs[EOMPC_N_MAX];
    for (unsigned i = 0; i < EOMPC_N_MAX; i++) vrs[i] = 100000u + i;
    return fmi2GetReal(c, vrs, EOMPC_N_MAX, u);
}
static int wrong_count(Inst c) { (void)c; return ERROR; } /* FMI 2.0 has no count to get wrong */
static int null_instance(void) { return fmi2DoStep(NULL, 0.0, EOMPC_DT, fmi2True); }
#else
typedef fmi3Instance Inst;
#define OK fmi3OK
#define ERROR fmi3Error
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)category;
    if (status >= fmi3Error) errors_logged++;
    if (getenv("DRIVER_VERBOSE")) fprintf(stderr, "[%d] %s\n", (int)status, message);
}
static Inst make(const char *token) {
    return fmi3InstantiateCoSimulation("controller", token, "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0,
                                       NULL, logger, NULL);
}
static int start(Inst c, double t0) { return fmi3EnterInitializationMode(c, fmi3False, 0.0, t0, fmi3False, 0.0); }
static int exit_init(Inst c) { return fmi3ExitInitializationMode(c); }
static int set_real(Inst c, unsigned vr, double v) { return fmi3SetFloat64(c, &vr, 1, &v, 1); }
static int set_int(Inst c, unsigned vr, int v) {
    fmi3Int32 x = v;
    return fmi3SetInt32(c, &vr, 1, &x, 1);
}
static int get_real(Inst c, unsigned vr, double *v) { return fmi3GetFloat64(c, &vr, 1, v, 1); }
static int get_int(Inst c, unsigned vr, int *v) {
    fmi3Int32 x = 0;
    const int status = fmi3GetInt32(c, &vr, 1, &x, 1);
    *v = x;
    return status;
}
static int do_step(Inst c, double t, double h) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last);
}
static int reset(Inst c) { return fmi3Reset(c); }
static void release(Inst c) { fmi3FreeInstance(c); }
static int get_plan(Inst c, double *u) {
    const fmi3ValueReference vr = PLAN_U;
    return fmi3GetFloat64(c, &vr, 1, u, EOMPC_N_MAX);
}
static int wrong_count(Inst c) {
    double u[EOMPC_N_MAX + 1];
    const fmi3ValueReference vr = PLAN_U;
    return fmi3GetFloat64(c, &vr, 1, u, EOMPC_N_MAX + 1); /* one value too many */
}
static int null_instance(void) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return fmi3DoStep(NULL, 0.0, EOMPC_DT, fmi3True, &event, &terminate, &early, &last);
}
#endif

/* x'' = (kf u - c x') / m, advanced in 10 internal steps per sample (explicit Euler), a crude plant */
typedef struct {
    double x, v;
} Plant;

static void advance(Plant *p, double u) {
    const double h = EOMPC_DT / 10.0;
    for (int i = 0; i < 10; i++) {
        const double a = (20.93 * u - 92.5 * p->v) / 5.0;
        p->x += h * p->v;
        p->v += h * a;
    }
}

static double noise(unsigned *seed) { /* uniform in [-1, 1] um */
    *seed = *seed * 1103515245u + 12345u;
    return ((double)((*seed >> 8) & 0xffff) / 32768.0 - 1.0) * 1e-6;
}

/* CYCLES samples with a move request every 300 samples; returns the samples with an error status. */
static int run(Inst c, int cycles) {
    static const double targets[] = {0.2, -0.1, 0.05, 1e3, 0.0, 1e-5};
    static const double motions[] = {0.6, 0.05, 0.0, 0.5, 2.0, 0.3};
    Plant plant = {0.0, 0.0};
    unsigned seed = 7u;
    int bad = 0, request = 0;
    double plan[EOMPC_N_MAX];
    EXPECT(start(c, 0.0) == OK, "enter initialization");
    EXPECT(set_real(c, Y, 0.0) == OK, "set y0");
    EXPECT(exit_init(c) == OK, "exit initialization");
    for (int k = 0; k < cycles; k++) {
        const double t = k * EOMPC_DT;
        if (k % 300 == 10) {
            const int i = (k / 300) % 6;
            EXPECT(set_real(c, TARGET, targets[i]) == OK, "set target");
            EXPECT(set_real(c, MOTION, motions[i]) == OK, "set motion_time");
            EXPECT(set_int(c, REQUEST, ++request) == OK, "set move_request");
        }
        EXPECT(set_real(c, Y, plant.x + noise(&seed)) == OK, "set y at k = %d", k);
        if (do_step(c, t, EOMPC_DT) != OK) bad++;
        double u = 0.0;
        int status = 0, n = 0;
        EXPECT(get_real(c, U, &u) == OK && isfinite(u), "current at k = %d", k);
        EXPECT(get_int(c, STATUS, &status) == OK && get_int(c, HORIZON, &n) == OK, "status at k = %d", k);
        if (k % 97 == 0) EXPECT(get_plan(c, plan) == OK, "plan at k = %d", k);
        advance(&plant, u);
        if (!isfinite(plant.x) || fabs(plant.x) > 1e6) plant.x = plant.v = 0.0;
    }
    return bad;
}

static void bad_inputs(Inst c, double t) {
    const double bad_values[] = {NAN, INFINITY, -INFINITY};
    for (int i = 0; i < 3; i++) {
        EXPECT(set_real(c, Y, bad_values[i]) == ERROR, "y = %g refused", bad_values[i]);
        EXPECT(set_real(c, TARGET, bad_values[i]) == ERROR, "target = %g refused", bad_values[i]);
        EXPECT(set_real(c, MOTION, bad_values[i]) == ERROR, "motion_time = %g refused", bad_values[i]);
    }
    EXPECT(set_real(c, MOTION, -0.1) == ERROR, "motion_time < 0 refused");
    EXPECT(set_real(c, MOTION, 1e300) == ERROR, "motion_time too long refused");
    EXPECT(set_real(c, OFFSET, 0.001) == ERROR, "sample_offset is fixed after initialization");
    EXPECT(set_real(c, U, 1.0) == ERROR, "an output cannot be set");
    EXPECT(set_real(c, 999u, 1.0) == ERROR, "unknown value reference");
    EXPECT(set_int(c, Y, 1) == ERROR, "wrong type");
    EXPECT(do_step(c, t, EOMPC_DT * 0.7) == ERROR, "step size not dt / n");
    EXPECT(do_step(c, t, EOMPC_DT * 2.0) == ERROR, "step passing a sample");
    EXPECT(do_step(c, t + 0.5, EOMPC_DT) == ERROR, "communication point not the FMU's time");
    EXPECT(do_step(c, t, -1.0) == ERROR && do_step(c, t, NAN) == ERROR, "bad step size");
    EXPECT(wrong_count(c) == ERROR, "wrong value count");
    EXPECT(null_instance() == ERROR, "NULL instance");
#if FMI_MAJOR == 2
    EXPECT(fmi2GetReal(c, NULL, 1, NULL) == ERROR, "NULL arrays");
#else
    EXPECT(fmi3GetFloat64(c, NULL, 1, NULL, 1) == ERROR, "NULL arrays");
#endif
    /* the instance still steps with good inputs */
    EXPECT(set_real(c, Y, 0.0) == OK, "good y after bad inputs");
    EXPECT(do_step(c, t, EOMPC_DT) == OK, "step after bad inputs");
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s TOKEN\n", argv[0]);
        return 2;
    }
    EXPECT(make("{wrong-token}") == NULL, "a wrong token is refused");
    Inst c = make(argv[1]);
    if (!c) {
        fprintf(stderr, "instantiation failed\n");
        return 1;
    }
    const int bad = run(c, CYCLES);
    EXPECT(bad == 0, "%d samples returned an error with good inputs", bad);
    bad_inputs(c, CYCLES * EOMPC_DT);
    EXPECT(reset(c) == OK, "reset");
    EXPECT(run(c, 200) == 0, "samples after reset");
    EXPECT(reset(c) == OK && start(c, 1e300) == ERROR && start(c, NAN) == ERROR, "start times refused");
    /* sub-steps: dt / 4 */
    EXPECT(reset(c) == OK, "reset");
    EXPECT(start(c, 0.0) == OK && exit_init(c) == OK, "initialise again");
    for (int i = 0; i < 40; i++) EXPECT(do_step(c, i * EOMPC_DT / 4.0, EOMPC_DT / 4.0) == OK, "sub-step %d", i);
    release(c);
    fprintf(stderr, "%d errors logged, %d failures\n", errors_logged, failures);
    printf("cycles %d, errors logged %d, failures %d\n", CYCLES, errors_logged, failures);
    return failures ? 1 : 0;
}
