/* eompc.h: the exported controller step of offset-free EOMPC (or EOMPC), plain C99.
 *
 * Generated with `cosim export`: eompc_config.h (sizes, sample time) and eompc_data.c (every
 * matrix as a constant table) belong to one scenario and controller kind; this header, eompc.c and
 * the vendored DAQP (daqp/, MIT licence) are the same for every export.
 *
 * One call per sample, from the drive's control loop:
 *
 *     eompc_controller *ctrl = eompc_create();        (allocates everything, once)
 *     eompc_reset(ctrl, y0);                           (at rest at the measured output y0)
 *     every dt:  eompc_step(ctrl, y, y_ref, k_star, &out);  apply out.u[0]
 *     eompc_destroy(ctrl);
 *
 * y is the measured output (EOMPC_P values), y_ref the set point and k_star the remaining
 * requested motion time in samples (K*: round(motion_time / dt) at the sample a move is requested,
 * then one less each sample, never below 0). Nothing is allocated after eompc_create; the bytes it
 * allocates are eompc_memory_bytes(). Neither call blocks or prints.
 */
#ifndef EOMPC_H
#define EOMPC_H

#include <stddef.h>

#include "eompc_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What eompc_step decided (out.status), >= 0; the text of each is eompc_status_text(). */
enum eompc_status {
    EOMPC_OPTIMAL = 0,                 /* N = max(K*, N_min) feasible: motion time kept, least energy */
    EOMPC_TIME_OPTIMAL = 1,            /* requested time too short: smallest feasible N > max(K*, N_min) */
    EOMPC_FALLBACK_CLIPPED_TARGET = 2, /* set point outside the output bounds: planned for the nearest one */
    EOMPC_FALLBACK_TARGET = 3,         /* target outside the bounds: least-violation plan */
    EOMPC_FALLBACK_INFEASIBLE = 4,     /* no feasible N <= N_max: least-violation plan */
    EOMPC_FALLBACK_OVERSHOOT = 5,      /* bounds cannot be met: least-overshoot plan (brakes) */
    EOMPC_FALLBACK_CLIPPED = 6         /* even that failed: least-norm plan clipped to the input bounds */
};

/* Errors (< 0), returned by eompc_step / eompc_reset; the controller's state is then unchanged. */
enum eompc_error {
    EOMPC_ERROR_INPUT = -1,  /* a NaN or infinite y, y_ref or y0, or k_star < 0 */
    EOMPC_ERROR_NULL = -2,   /* a NULL controller or argument */
    EOMPC_ERROR_SOLVER = -3  /* a QP could not be set up (eompc_create returns NULL then) */
};

typedef struct {
    double u[EOMPC_M];           /* the input to apply now (u_0 of the plan) */
    double x_hat[EOMPC_NX];      /* state estimate x_k|k */
    double d_hat[EOMPC_ND_SIZE]; /* disturbance estimate d_k|k (EOMPC_ND values; none for EOMPC) */
    double u_ref[EOMPC_M];       /* steady-state input target of Eq. (5) */
    int n;                       /* horizon N chosen */
    int k_star;                  /* K* as given */
    int status;                  /* enum eompc_status */
    int qps;                     /* QPs solved this sample (a closed-form candidate counts as one) */
    int iterations;              /* DAQP iterations this sample */
} eompc_output;

typedef struct eompc_controller eompc_controller;

/* Allocate and set up the controller (every QP workspace), at rest at y0 = 0; NULL on failure. */
eompc_controller *eompc_create(void);

/* Free what eompc_create allocated (NULL is ignored). */
void eompc_destroy(eompc_controller *ctrl);

/* The bytes eompc_create allocates (the controller and its QP workspaces). */
size_t eompc_memory_bytes(void);

/* At rest at the measured output y0 (EOMPC_P values): the state of a new run. */
int eompc_reset(eompc_controller *ctrl, const double *y0);

/* One sample: returns out->status (>= 0) or an enum eompc_error (< 0, nothing changed). */
int eompc_step(eompc_controller *ctrl, const double *y, const double *y_ref, int k_star, eompc_output *out);

/* The plan of the last step: u_plan (EOMPC_N_MAX * EOMPC_M values, u_0..u_(Nmax-1)) and y_plan
 * ((EOMPC_N_MAX + 1) * EOMPC_P values, y_0..y_Nmax); for diagnostics, not needed to control. */
void eompc_plan(const eompc_controller *ctrl, double *u_plan, double *y_plan);

/* The text of a status or error code (the Python controller's status strings). */
const char *eompc_status_text(int status);

#ifdef __cplusplus
}
#endif

#endif /* EOMPC_H */
