/* The master's loop with a controller FMU, in C: `cosim run --controller-fmu FILE` without logs.
 *
 * cosim/cloop.py compiles this file once (cached next to the FMUs), opens both FMUs as the Python
 * loop does (fmpy: extract, load, instantiate, initialise, the controller's first sample computed in
 * initialization mode) and hands over their instances, function pointers and value references and
 * the run's arrays. loop_run then steps samples [k, k_end) exactly as cosim/controller_fmu_loop.py
 * does, with the same calls in the same order on the same values: read the plant (the first
 * sample's outputs are the ones read before initialising the controller), set the measured position
 * (and the move request's inputs when a new move is requested), step the controller, read its real
 * and integer outputs, set the current, fill the sample's values (the current last: a filled
 * current marks the sample as done, for a supervisor that sees the process die), step the plant.
 *
 * It returns after k_end or after budget_ns of wall time, so that the caller sees stop signals and
 * reports progress between calls. A call that returns an FMI status worse than a warning, a
 * non-finite plant position or a plant that asks to terminate ends it with the failure noted in the
 * struct: the caller raises the error the Python loop raises there. No allocation, no I/O.
 *
 * FMI 2.0 and 3.0 instances alike (each FMU its own version): only the types of the calls used are
 * declared here (the FMI headers' types: status and enums are int, fmi3Boolean is bool). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*get_real2_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real2_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_int2_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*set_int2_fn)(void *, const unsigned int *, size_t, const int *);
typedef int (*do_step2_fn)(void *, double, double, int);
typedef int (*get_real3_fn)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*set_real3_fn)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*get_int3_fn)(void *, const uint32_t *, size_t, int32_t *, size_t);
typedef int (*set_int3_fn)(void *, const uint32_t *, size_t, const int32_t *, size_t);
typedef int (*do_step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* What failed (loop_run's return value; 0: nothing). */
enum {
    LOOP_OK = 0,
    PLANT_GET = 1,       /* the plant's get of its outputs */
    PLANT_SET = 2,       /* the plant's set of the current */
    PLANT_STEP = 3,      /* the plant's doStep */
    PLANT_NONFINITE = 4, /* the plant's position is NaN or infinite (bad_value) */
    PLANT_TERMINATE = 5, /* the plant's FMI 3.0 doStep asked to terminate the simulation */
    CTRL_SET_REAL = 6,
    CTRL_SET_INT = 7,
    CTRL_DO_STEP = 8,
    CTRL_GET_REAL = 9,
    CTRL_GET_INT = 10
};

/* One FMU's instance and the calls the loop makes (get/set a real, get/set an integer, doStep). */
typedef struct {
    void *instance;
    int fmi_version; /* 2 or 3 */
    void *get_real, *set_real, *get_int, *set_int, *do_step;
} Fmu;

/* Mirrors cosim/cloop.py's _Loop field by field. */
typedef struct {
    Fmu plant, ctrl;
    /* the plant: its outputs (position first), the index of the disturbance among them (-1: none),
     * the current's value reference */
    const unsigned int *plant_out_vr;
    size_t plant_n_out;
    long plant_i_disturbance;
    unsigned int plant_u_vr;
    /* the controller: inputs (position, target, motion time), the move request, the real outputs
     * (current, d-hat, u_ref) and the integer outputs (N, K*, status, QPs, iterations) */
    const unsigned int *ctrl_in_vr, *ctrl_request_vr, *ctrl_real_vr, *ctrl_int_vr;
    long no_estimate; /* the controller has no disturbance estimate: d-hat is NaN */
    long delay;       /* actuation delay D [samples]: the plant gets the current computed that many samples earlier */
    const double *history; /* the currents the delay holds at the start (the hold's last ones), oldest first */
    long n_history;        /* how many: 0 to D */
    double dt;
    /* per sample, in: noise, move request (index, target, motion time), position reference */
    const double *noise;
    const int64_t *request_index;
    const double *target, *motion_time, *position_ref;
    /* per sample, out: the master's arrays */
    double *t, *ref, *measured, *true_position, *acting, *estimate, *horizon, *k_star, *qps, *took, *current,
        *computed;
    /* carried from call to call */
    double first_position, first_disturbance; /* the plant's outputs read before the controller's initialisation */
    double plant_time;                        /* the plant's time, accumulated by dt as fmu.Plant.step does */
    int64_t request;                          /* the move request the controller has */
    /* on a failure: the sample, the call's status, a non-finite position */
    long failed_k;
    int failed_status;
    double bad_value;
} Loop;

static double seconds(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

static int get_reals(const Fmu *f, const unsigned int *vr, size_t n, double *values) {
    if (f->fmi_version == 2) return ((get_real2_fn)f->get_real)(f->instance, vr, n, values);
    return ((get_real3_fn)f->get_real)(f->instance, (const uint32_t *)vr, n, values, n);
}

static int set_reals(const Fmu *f, const unsigned int *vr, size_t n, const double *values) {
    if (f->fmi_version == 2) return ((set_real2_fn)f->set_real)(f->instance, vr, n, values);
    return ((set_real3_fn)f->set_real)(f->instance, (const uint32_t *)vr, n, values, n);
}

static int get_ints(const Fmu *f, const unsigned int *vr, size_t n, int32_t *values) {
    if (f->fmi_version == 2) return ((get_int2_fn)f->get_int)(f->instance, vr, n, (int *)values);
    return ((get_int3_fn)f->get_int)(f->instance, (const uint32_t *)vr, n, values, n);
}

static int set_ints(const Fmu *f, const unsigned int *vr, size_t n, const int32_t *values) {
    if (f->fmi_version == 2) return ((set_int2_fn)f->set_int)(f->instance, vr, n, (const int *)values);
    return ((set_int3_fn)f->set_int)(f->instance, (const uint32_t *)vr, n, values, n);
}

/* doStep over [t, t + h); *terminate: an FMI 3.0 FMU asked to terminate the simulation. */
static int do_step(const Fmu *f, double t, double h, bool *terminate) {
    *terminate = false;
    if (f->fmi_version == 2) return ((do_step2_fn)f->do_step)(f->instance, t, h, 1);
    bool event = false, early = false;
    double last = 0.0;
    return ((do_step3_fn)f->do_step)(f->instance, t, h, true, &event, terminate, &early, &last);
}

static int fail(Loop *L, long k, int what, int status) {
    L->failed_k = k;
    L->failed_status = status;
    return what;
}

/* The controller's sample k at time t from the measured position y: reals (current, d-hat, u_ref)
 * and ints (N, K*, status, QPs, iterations); the failed call, or 0. */
static int control(Loop *L, long k, double t, double y, double reals[3], int32_t ints[5]) {
    const Fmu *c = &L->ctrl;
    int status;
    double in[3] = {y, L->target[k], L->motion_time[k]};
    if (L->request_index[k] != L->request) {
        const int32_t request = (int32_t)L->request_index[k];
        L->request = L->request_index[k];
        if ((status = set_reals(c, L->ctrl_in_vr, 3, in)) > 1) return fail(L, k, CTRL_SET_REAL, status);
        if ((status = set_ints(c, L->ctrl_request_vr, 1, &request)) > 1) return fail(L, k, CTRL_SET_INT, status);
    } else if ((status = set_reals(c, L->ctrl_in_vr, 1, in)) > 1) {
        return fail(L, k, CTRL_SET_REAL, status);
    }
    bool terminate;
    if ((status = do_step(c, t, L->dt, &terminate)) > 1) return fail(L, k, CTRL_DO_STEP, status);
    if ((status = get_reals(c, L->ctrl_real_vr, 3, reals)) > 1) return fail(L, k, CTRL_GET_REAL, status);
    if ((status = get_ints(c, L->ctrl_int_vr, 5, ints)) > 1) return fail(L, k, CTRL_GET_INT, status);
    return LOOP_OK;
}

/* The plant's outputs at sample k: position and disturbance (NaN when it has none). */
static int measure(Loop *L, long k, double *position, double *disturbance) {
    if (k == 0) {
        *position = L->first_position;
        *disturbance = L->first_disturbance;
        return LOOP_OK;
    }
    double values[8]; /* the plant's outputs: cosim/cloop.py runs the C loop for 8 at most */
    const int status = get_reals(&L->plant, L->plant_out_vr, L->plant_n_out, values);
    if (status > 1) return fail(L, k, PLANT_GET, status);
    if (!isfinite(values[0])) {
        L->bad_value = values[0];
        return fail(L, k, PLANT_NONFINITE, status);
    }
    *position = values[0];
    *disturbance = L->plant_i_disturbance >= 0 ? values[L->plant_i_disturbance] : NAN;
    return LOOP_OK;
}

/* The current the plant gets at sample k when the controller computed u_k, as cosim/actuation.py's
 * queue gives it: of the currents in flight at the start (H of them) followed by u_0, u_1, ..., the one
 * at max(0, H + k - D): u_k without a delay, u_(k-D) once the delay is full, the oldest before. */
static double applied(const Loop *L, long k, double u_k) {
    if (L->delay == 0) return u_k;
    long i = L->n_history + k - L->delay;
    if (i < 0) i = 0;
    if (i < L->n_history) return L->history[i];
    i -= L->n_history;
    return i == k ? u_k : L->computed[i];
}

/* Samples k, k + 1, ... up to k_end (excluded) or until budget_s of wall time has passed; *next is
 * the first sample not done. Returns what failed (0: nothing; the failing sample is L->failed_k). */
int loop_run(Loop *L, long k, long k_end, double budget_s, long *next) {
    const double start = seconds();
    int what = LOOP_OK;
    for (; k < k_end; k++) {
        const double t = (double)k * L->dt;
        double position, disturbance, reals[3];
        int32_t ints[5];
        if ((what = measure(L, k, &position, &disturbance)) != LOOP_OK) break;
        const double y = position + L->noise[k];
        const double tic = seconds();
        if ((what = control(L, k, t, y, reals, ints)) != LOOP_OK) break;
        const double elapsed = seconds() - tic;
        const double u = applied(L, k, reals[0]);
        int status = set_reals(&L->plant, &L->plant_u_vr, 1, &u);
        if (status > 1) {
            what = fail(L, k, PLANT_SET, status);
            break;
        }
        L->t[k] = t;
        L->ref[k] = L->position_ref[k];
        L->measured[k] = y;
        L->true_position[k] = position;
        L->acting[k] = disturbance;
        L->estimate[k] = L->no_estimate ? NAN : reals[1];
        L->horizon[k] = ints[0];
        L->k_star[k] = ints[1];
        L->qps[k] = ints[3];
        L->took[k] = elapsed;
        L->computed[k] = reals[0];
        L->current[k] = u; /* last: a filled current marks the sample as done */
        bool terminate;
        status = do_step(&L->plant, L->plant_time, L->dt, &terminate);
        if (status > 1) {
            what = fail(L, k, PLANT_STEP, status);
            break;
        }
        if (terminate) {
            what = fail(L, k, PLANT_TERMINATE, status);
            break;
        }
        L->plant_time += L->dt;
        if (tic - start >= budget_s) {
            k++;
            break;
        }
    }
    *next = k;
    return what;
}
