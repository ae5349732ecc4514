/* eompc.c: the controller step of eompc.h, the Python controller's algorithm line by line.
 *
 * Python reference (controller/): base.Controller.step (estimator, friction, target, planner),
 * eompc.EnergyOptimalPlanner (fast candidate at N0, then the horizon search with exact DAQP probes),
 * fallback.LeastViolation (least-violation, least-overshoot, clipped least-norm at N_max) and
 * friction.FrictionModel. Every matrix comes from eompc_data.c, written from the arrays the Python
 * controller prepared (controller/tables.py), so both take the same decisions; the sums here run in
 * index order, numpy's BLAS may round the last bit differently.
 *
 * Glossary: v the sample vector [x~ (NA) | u_prev (M) | y (P) | y_ref (P)], U the free inputs of a
 * horizon N, N0 = min(max(K*, N_min), N_max), b the bounded rows (u_k for k < N_max, then y_k).
 */
#include "eompc.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"
#include "constants.h"
#include "eompc_data.h"
#include "types.h"
#include "utils.h"

#define NA EOMPC_NA
#define NV EOMPC_NV
#define NB EOMPC_NB
#define NMAX EOMPC_N_MAX
#define NMIN EOMPC_N_MIN
#define NCOUNT (EOMPC_N_MAX - EOMPC_N_MIN + 1)
#define NU_MAX (EOMPC_N_MAX * EOMPC_M)
#define SL_U NA
#define SL_Y (NA + EOMPC_M)
#define SL_R (NA + EOMPC_M + EOMPC_P)
#define DAQP_EQUALITY 5
#define NO_HINT (-1)

/* ------------------------------------------------------------------ dense QPs (DAQP) */

/* A condensed QP min 1/2 U'HU + f'U, lower <= [U; A U] <= upper, set up once (as controller.qp.DenseQP). */
typedef struct {
    DAQPWorkspace work;
    DAQPProblem qp;
    double *H, *A, *f, *bu, *bl, *x, *lam;
    int *sense, *sense0;
    int n, m, ms;
    int ready;
} dense_qp;

static size_t daqp_bytes(int n, int m, int ms) {
    /* what allocate_daqp_workspace, allocate_daqp_ldp and allocate_daqp_settings take (no soft rows) */
    size_t d = sizeof(double), i = sizeof(int), nn = (size_t)n, mm = (size_t)m;
    size_t b = 5 * (nn + 1) * d + (nn + 1) * i + ((nn + 1) * (nn + 2) / 2) * d;
    b += 2 * nn * d + nn * i;
    b += 3 * mm * d + mm * i + nn * (mm - (size_t)ms) * d + (mm - (size_t)ms) * d;
    b += (nn * (nn + 1) / 2) * d + nn * d + sizeof(DAQPSettings);
    return b;
}

static size_t qp_bytes(int n, int m, int ms) { /* what qp_alloc allocates, and DAQP's part */
    size_t nn = (size_t)n, mm = (size_t)m + 1, rows = (size_t)(m - ms);
    return (nn * nn + rows * nn + 1 + 2 * nn + 3 * mm) * sizeof(double) + 2 * mm * sizeof(int) + daqp_bytes(n, m, ms);
}

static int qp_alloc(dense_qp *q, int n, int m, int ms) {
    size_t rows = (size_t)(m - ms);
    memset(q, 0, sizeof(*q));
    q->n = n, q->m = m, q->ms = ms;
    q->H = calloc((size_t)n * n, sizeof(double));
    q->A = calloc(rows * n + 1, sizeof(double));
    q->f = calloc((size_t)n, sizeof(double));
    q->bu = calloc((size_t)m + 1, sizeof(double));
    q->bl = calloc((size_t)m + 1, sizeof(double));
    q->x = calloc((size_t)n, sizeof(double));
    q->lam = calloc((size_t)m + 1, sizeof(double));
    q->sense = calloc((size_t)m + 1, sizeof(int));
    q->sense0 = calloc((size_t)m + 1, sizeof(int));
    return q->H && q->A && q->f && q->bu && q->bl && q->x && q->lam && q->sense && q->sense0;
}

/* Set up DAQP on H, A, sense0 and the current f and bounds: as DenseQP's first solve (setup with the
 * default settings, then the primal tolerance and the iteration cap). */
static int qp_setup(dense_qp *q) {
    memcpy(q->sense, q->sense0, (size_t)q->m * sizeof(int));
    q->qp.n = q->n, q->qp.m = q->m, q->qp.ms = q->ms;
    q->qp.H = q->H, q->qp.f = q->f, q->qp.A = q->A;
    q->qp.bupper = q->bu, q->qp.blower = q->bl, q->qp.sense = q->sense;
    q->qp.break_points = NULL, q->qp.nh = 0, q->qp.problem_type = 0;
    allocate_daqp_settings(&q->work);
    if (setup_daqp_main(&q->qp, &q->work, NULL, 0) < 0) return 0;
    q->work.settings->primal_tol = EOMPC_DAQP_PRIMAL_TOL;
    q->work.settings->iter_limit = EOMPC_DAQP_ITER_LIMIT;
    q->ready = 1;
    return 1;
}

static void qp_free(dense_qp *q) {
    if (q->ready) {
        free_daqp_workspace(&q->work);
        free_daqp_ldp(&q->work);
    }
    free(q->work.settings);
    free(q->H), free(q->A), free(q->f), free(q->bu), free(q->bl), free(q->x), free(q->lam);
    free(q->sense), free(q->sense0);
    memset(q, 0, sizeof(*q));
}

/* Solve with q->f, q->bu, q->bl as filled by the caller (as DenseQP.solve's update and solve): 1 when
 * optimal (x in q->x), 0 when infeasible or failed; adds the iterations. */
static int qp_solve(dense_qp *q, int *iterations) {
    DAQPResult res;
    memcpy(q->sense, q->sense0, (size_t)q->m * sizeof(int));
    q->qp.sense = q->sense;
    daqp_update_ldp(DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense, &q->work, &q->qp);
    memset(&res, 0, sizeof(res));
    res.x = q->x, res.lam = q->lam;
    daqp_solve(&res, &q->work);
    *iterations += res.iter;
    return res.exitflag == DAQP_EXIT_OPTIMAL || res.exitflag == DAQP_EXIT_SOFT_OPTIMAL;
}

/* ------------------------------------------------------------------ friction (friction.FrictionModel) */

/* landing.Landing: the measurements at rest (n, first, sum, sum_sq) and the landing in progress */
typedef struct {
    int active, n, samples;
    double first, sum, sum_sq, s, v, a, u, d;
} landing_state;

typedef struct {
    int holding, count, noise_count;
    double first, sum, sum_sq, last0, last1, d2_sum, d2_sum_sq, level, direction, known, last_input, noise_std;
    double scale; /* the plant's current in the model's units, 1 + g, from the arrival on (FrictionModel.arrive) */
    landing_state land;
} friction_state;

/* ------------------------------------------------------------------ adaptation (adaptation.Adaptation) */

#define AD_CH 4 /* regressor channels: u, v^, 1, u - w */

typedef struct {
    double plant[EOMPC_NX * AD_CH];  /* the regressor filters' model states (row-major n x 4) */
    double samples[NV * AD_CH];     /* their sample vectors (row-major nv x 4) */
    double theta[3], P[9], last[3]; /* the fit [g, h, c], its covariance, the last u, v^, u - w */
    double d0;                      /* d^ when the filters started */
    int has_last, k_prev;
} adaptation_state;

/* ------------------------------------------------------------------ the controller */

struct eompc_controller {
    double sample[NV];
    double plan_sample[NV]; /* the planning vector of the last plan (friction in d, clipped y_ref) */
    double U[NCOUNT][NU_MAX]; /* the free inputs a QP found, by horizon */
    int from_qp[NCOUNT];      /* the last probe of N: 1 a QP, 0 the candidate */
    double fallback_U[NU_MAX + 1];
    int plan_n, plan_kind; /* plan_kind: 0 candidate, 1 QP of plan_n, 2 fallback */
    int hint;
    friction_state fr;
    adaptation_state ad;
    dense_qp exact[NCOUNT];
    dense_qp fallback, overshoot;
};

typedef struct {
    int qps, iterations;
} effort;

static void adapt_reset(adaptation_state *a);

static double dot(const double *a, const double *b, int n) {
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

static size_t offset_of(int N, int per) { /* ragged tables: N' = NMIN..N-1 blocks of N' * per */
    return (size_t)per * (size_t)((N - 1) * N / 2 - (NMIN - 1) * NMIN / 2);
}

/* The exact QP of horizon N: U (N M), simple bounds, the NX terminal equalities, outputs k = 1..N-1. */
static int exact_setup(dense_qp *q, int N) {
    const int nu = N * EOMPC_M, ms = N * EOMPC_QU, m = ms + EOMPC_NX + (N - 1) * EOMPC_QY;
    const double *gamma = eompc_gamma + offset_of(N, EOMPC_NX * EOMPC_M);
    int i, j, k, r, c;
    if (!qp_alloc(q, nu, m, ms)) return 0;
    for (k = 0; k < N; ++k)
        for (r = 0; r < EOMPC_M; ++r)
            for (c = 0; c < EOMPC_M; ++c) q->H[(k * EOMPC_M + r) * nu + k * EOMPC_M + c] = 2.0 * eompc_R[r * EOMPC_M + c];
    memcpy(q->A, gamma, (size_t)EOMPC_NX * nu * sizeof(double));
    for (k = 1; k < N; ++k) /* output row k, input j < k: impulse[k - j] */
        for (i = 0; i < EOMPC_QY; ++i)
            for (j = 0; j < k; ++j)
                for (c = 0; c < EOMPC_M; ++c)
                    q->A[(size_t)(EOMPC_NX + (k - 1) * EOMPC_QY + i) * nu + j * EOMPC_M + c] =
                        eompc_impulse[((k - j) * EOMPC_QY + i) * EOMPC_M + c];
    for (i = 0; i < EOMPC_NX; ++i) q->sense0[ms + i] = DAQP_EQUALITY;
    for (i = 0; i < ms; ++i) q->bu[i] = eompc_hi_u[i % EOMPC_QU], q->bl[i] = eompc_lo_u[i % EOMPC_QU];
    for (i = 0; i < (N - 1) * EOMPC_QY; ++i)
        q->bu[ms + EOMPC_NX + i] = eompc_hi_y[i % EOMPC_QY], q->bl[ms + EOMPC_NX + i] = eompc_lo_y[i % EOMPC_QY];
    return qp_setup(q);
}

static int fallback_setup(dense_qp *q, const double *H, const double *A, int n, int rows, int ms) {
    if (!qp_alloc(q, n, ms + rows, ms)) return 0;
    memcpy(q->H, H, (size_t)n * n * sizeof(double));
    memcpy(q->A, A, (size_t)rows * n * sizeof(double));
    return qp_setup(q);
}

#define N_OUT (EOMPC_N_MAX * EOMPC_QY)
#define FALLBACK_MS (EOMPC_N_MAX * EOMPC_QU)

size_t eompc_memory_bytes(void) {
    size_t b = sizeof(eompc_controller);
    int N;
    for (N = NMIN; N <= NMAX; ++N) b += qp_bytes(N * EOMPC_M, N * EOMPC_QU + EOMPC_NX + (N - 1) * EOMPC_QY, N * EOMPC_QU);
    b += qp_bytes(NU_MAX, FALLBACK_MS + N_OUT, FALLBACK_MS);
    b += qp_bytes(NU_MAX + 1, FALLBACK_MS + 2 * N_OUT + 1, FALLBACK_MS);
    return b;
}

eompc_controller *eompc_create(void) {
    eompc_controller *c = calloc(1, sizeof(eompc_controller));
    double y0[EOMPC_P];
    int N, ok = c != NULL;
    for (N = NMIN; ok && N <= NMAX; ++N) ok = exact_setup(&c->exact[N - NMIN], N);
    ok = ok && fallback_setup(&c->fallback, eompc_fallback_H, eompc_fallback_A, NU_MAX, N_OUT, FALLBACK_MS);
    ok = ok && fallback_setup(&c->overshoot, eompc_overshoot_H, eompc_overshoot_A, NU_MAX + 1, 2 * N_OUT + 1,
                              FALLBACK_MS);
    if (!ok) {
        eompc_destroy(c);
        return NULL;
    }
    memset(y0, 0, sizeof(y0));
    eompc_reset(c, y0);
    return c;
}

void eompc_destroy(eompc_controller *c) {
    int i;
    if (c == NULL) return;
    for (i = 0; i < NCOUNT; ++i) qp_free(&c->exact[i]);
    qp_free(&c->fallback);
    qp_free(&c->overshoot);
    free(c);
}

static void start_hold(friction_state *f) {
    f->holding = 1;
    f->first = f->sum = f->sum_sq = 0.0;
    f->count = 0;
    f->last0 = f->last1 = f->d2_sum = f->d2_sum_sq = 0.0;
}

static int all_finite(const double *x, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

int eompc_reset(eompc_controller *c, const double *y0) {
    int i, j;
    if (c == NULL || y0 == NULL) return EOMPC_ERROR_NULL;
    if (!all_finite(y0, EOMPC_P)) return EOMPC_ERROR_INPUT;
    memset(c->sample, 0, sizeof(c->sample));
    for (i = 0; i < EOMPC_NX; ++i) c->sample[i] = dot(eompc_reset_x + i * EOMPC_P, y0, EOMPC_P);
    for (i = 0; i < EOMPC_M; ++i) c->sample[SL_U + i] = dot(eompc_reset_u + i * EOMPC_P, y0, EOMPC_P);
    for (j = 0; j < EOMPC_P; ++j) c->sample[SL_R + j] = y0[j];
    memcpy(c->plan_sample, c->sample, sizeof(c->sample));
    c->hint = NO_HINT;
    c->plan_n = NMAX < EOMPC_N_MIN_SETTLE ? NMAX : EOMPC_N_MIN_SETTLE, c->plan_kind = 0;
    start_hold(&c->fr);
    c->fr.level = EOMPC_COULOMB, c->fr.direction = 0.0, c->fr.known = 0.0, c->fr.last_input = 0.0;
    c->fr.noise_std = 0.0, c->fr.noise_count = 0, c->fr.scale = 1.0;
    memset(&c->fr.land, 0, sizeof(c->fr.land)); /* Landing.reset */
    adapt_reset(&c->ad);
    return 0;
}

/* ------------------------------------------------------------------ adaptation.Adaptation */

static void adapt_restart(adaptation_state *a, double d_hat) {
    memset(a->plant, 0, sizeof(a->plant));
    memset(a->samples, 0, sizeof(a->samples));
    a->has_last = 0;
    a->d0 = d_hat;
}

static void adapt_reset(adaptation_state *a) {
    adapt_restart(a, 0.0);
    memset(a->theta, 0, sizeof(a->theta));
    memset(a->P, 0, sizeof(a->P));
    a->P[0] = EOMPC_ADAPT_PRIOR_G, a->P[4] = EOMPC_ADAPT_PRIOR_H, a->P[8] = EOMPC_ADAPT_PRIOR_C;
    a->k_prev = 0;
}

#if EOMPC_ADAPTATION
/* Filter the last sample's regressors through H and add the sample to the fit (_rls). */
static void adapt_update(adaptation_state *a, double d_hat) {
    double plant[EOMPC_NX * AD_CH], est[NA * AD_CH], phi[AD_CH], Pp[3], k[3], psi[3], denom, err, z;
    int i, j, ch;
    if (!a->has_last) return;
    phi[0] = a->last[0], phi[1] = a->last[1], phi[2] = 1.0, phi[3] = a->last[2];
    for (i = 0; i < EOMPC_NX; ++i)
        for (ch = 0; ch < AD_CH; ++ch) {
            double s = 0.0;
            for (j = 0; j < EOMPC_NX; ++j) s += eompc_adapt_A[i * EOMPC_NX + j] * a->plant[j * AD_CH + ch];
            plant[i * AD_CH + ch] = s + eompc_adapt_B[i] * phi[ch];
        }
    memcpy(a->plant, plant, sizeof(plant));
    for (ch = 0; ch < AD_CH; ++ch) {
        double s = 0.0;
        for (j = 0; j < EOMPC_NX; ++j) s += eompc_adapt_C[j] * plant[j * AD_CH + ch];
        a->samples[SL_Y * AD_CH + ch] = s;
    }
    for (i = 0; i < NA; ++i)
        for (ch = 0; ch < AD_CH; ++ch) {
            double s = 0.0;
            for (j = 0; j < NV; ++j) s += eompc_estimate_moving[i * NV + j] * a->samples[j * AD_CH + ch];
            est[i * AD_CH + ch] = s;
        }
    memcpy(a->samples, est, sizeof(est));
    for (ch = 0; ch < 3; ++ch) psi[ch] = est[EOMPC_NX * AD_CH + ch];
    z = d_hat - a->d0 - est[EOMPC_NX * AD_CH + 3];
    for (i = 0; i < 3; ++i) Pp[i] = a->P[i * 3] * psi[0] + a->P[i * 3 + 1] * psi[1] + a->P[i * 3 + 2] * psi[2];
    denom = EOMPC_ADAPT_NOISE_VARIANCE + psi[0] * Pp[0] + psi[1] * Pp[1] + psi[2] * Pp[2];
    for (i = 0; i < 3; ++i) k[i] = Pp[i] / denom;
    err = z - (a->theta[0] * psi[0] + a->theta[1] * psi[1] + a->theta[2] * psi[2]);
    for (i = 0; i < 3; ++i) a->theta[i] = a->theta[i] + k[i] * err;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) a->P[i * 3 + j] = a->P[i * 3 + j] - k[i] * Pp[j];
}

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* The fitted gain error inside its trust range (gain). */
static double adapt_gain(const adaptation_state *a) { return clip(a->theta[0], EOMPC_ADAPT_GAIN_LO, EOMPC_ADAPT_GAIN_HI); }

/* The current that makes the plant behave as the model under the planner's input w (correct). */
static double adapt_correct(const adaptation_state *a, double w, double v_hat) {
    const double h = clip(a->theta[1], -EOMPC_ADAPT_DAMPING_LIMIT, EOMPC_ADAPT_DAMPING_LIMIT);
    return (w - h * v_hat) / (1.0 + adapt_gain(a));
}
#endif

/* ------------------------------------------------------------------ friction.FrictionModel.disturbance */
#if EOMPC_FRICTION

static double sign_of(double value) { return value > 0.0 ? 1.0 : value < 0.0 ? -1.0 : 0.0; }

/* FrictionModel.band: the hold band, or the noise's standard deviation when that is wider */
static double hold_band(const friction_state *f) {
    const double noise = EOMPC_NOISE_BANDS * f->noise_std;
    return noise > EOMPC_HOLD_BAND ? noise : EOMPC_HOLD_BAND;
}

static int hold_broken(friction_state *f, double y, double y_ref) {
    double dy, d2, spread, mean, variance, off, noise;
    int n, m;
    if (f->count == 0) f->first = y;
    dy = y - f->first;
    f->count += 1;
    f->sum += dy;
    f->sum_sq += dy * dy;
    n = f->count;
    if (n >= 3) { /* the second difference: white noise gives it 6 sigma^2, a constant acceleration nothing */
        d2 = dy - 2.0 * f->last0 + f->last1;
        f->d2_sum += d2;
        f->d2_sum_sq += d2 * d2;
    }
    f->last1 = f->last0, f->last0 = dy;
    noise = f->noise_std; /* from before this sample */
    if (n >= (int)EOMPC_NOISE_SAMPLES && n > f->noise_count) {
        m = n - 2;
        spread = (f->d2_sum_sq - f->d2_sum * f->d2_sum / m) / (m - 1);
        f->noise_std = sqrt((spread > 0.0 ? spread : 0.0) / 6.0), f->noise_count = n;
    }
    if (n < (int)EOMPC_MIN_HOLD_SAMPLES) return 0;
    mean = f->sum / n;
    variance = f->sum_sq / n - mean * mean;
    if (variance < 0.0) variance = 0.0;
    off = fabs(y_ref - f->first - mean);
    if (noise > 0.0) return off > hold_band(f) && off > EOMPC_KNOWN_SIGNIFICANCE * noise / sqrt((double)n);
    return off > hold_band(f) && off > EOMPC_SIGNIFICANCE * sqrt(variance / (n - 1));
}

/* FrictionModel._rest_at: at the end of a hold whose measurements are a carriage's at rest, x_hat at rest at
   their mean (1 when set) */
static int rest_at(const friction_state *f, double *x_hat) {
    const int n = f->count;
    double mean, spread;
    int i;
    if (EOMPC_REST_N == 0 || n < (int)EOMPC_MIN_HOLD_SAMPLES || f->noise_std <= 0.0) return 0;
    mean = f->sum / n, spread = EOMPC_REST_SPREAD * f->noise_std;
    if (f->sum_sq / n - mean * mean > spread * spread) return 0;
    for (i = 0; i < EOMPC_REST_N; ++i) x_hat[i] = eompc_friction_rest[i] * (f->first + mean);
    return 1;
}

#if EOMPC_LANDING
/* ------------------------------------------------------------------ landing.Landing */

/* Landing._broke_away: track the measurements at rest; the jump of y away from them (0: none). */
static double broke_away(landing_state *l, double y, double speed) {
    double mean, spread, jump, threshold, dy;
    const int n = l->n;
    if (n >= 1) {
        mean = l->sum / n;
        spread = 0.0;
        if (n >= 3) {
            spread = l->sum_sq / n - mean * mean;
            if (spread < 0.0) spread = 0.0;
            spread = sqrt(spread * n / (n - 1));
        }
        jump = y - l->first - mean;
        threshold = EOMPC_LAND_SPREADS * spread;
        if (EOMPC_LAND_JUMP >= threshold) threshold = EOMPC_LAND_JUMP;
        if (fabs(jump) > threshold) {
            l->n = 0;
            return jump;
        }
    }
    if (fabs(speed) > EOMPC_REST_VELOCITY) {
        l->n = 0;
        return 0.0;
    }
    if (l->n == 0) l->first = y, l->sum = 0.0, l->sum_sq = 0.0;
    dy = y - l->first;
    l->n += 1;
    l->sum += dy;
    l->sum_sq += dy * dy;
    return 0.0;
}

/* Landing._towards: the net acceleration (at most most) that brings the speed at the next sample into
 * the reach of a stop; the speed is predicted. */
static double towards(landing_state *l, double distance, double v, double most) {
    const double decay = exp(-EOMPC_LAND_ALPHA * EOMPC_LAND_DT), c = EOMPC_LAND_REACH / EOMPC_LAND_DT;
    double accel = (2.0 * c * (distance - v * EOMPC_LAND_PHI1) - v * decay) / (EOMPC_LAND_PHI1 + 2.0 * c * EOMPC_LAND_PHI2);
    if (most < accel) accel = most;
    l->v = v * decay + accel * EOMPC_LAND_PHI1;
    return accel;
}

/* Landing.step: 0 (nothing to land), or 1 with *acting, *u and *landed of this sample. */
static int landing_step(landing_state *l, double y, double y_ref, double speed, double last_input, double level,
                        double *acting, double *u, int *landed) {
    double jump, s, v, a, u_b, k, distance, cog, accel, band, lo, hi;
    if (!l->active) {
        jump = broke_away(l, y, speed);
        if (jump == 0.0) return 0;
        s = jump > 0.0 ? 1.0 : -1.0;
        l->active = 1, l->samples = 0, l->s = s;
        l->a = fabs(jump) / EOMPC_LAND_PHI2;
        l->v = fabs(jump) * EOMPC_LAND_PHI1 / EOMPC_LAND_PHI2;
        l->u = s * last_input;
        l->d = l->a / EOMPC_LAND_GAIN - l->u;
    }
    s = l->s, v = l->v, a = l->a, u_b = l->u, k = EOMPC_LAND_GAIN;
    l->samples += 1;
    distance = s * (y_ref - y);
    cog = l->d + level;
    *landed = 1;
    if (distance <= 0.0) {
        accel = a - k * (cog + u_b);
    } else if (v * v / (2.0 * distance) < v / EOMPC_LAND_DT && l->samples <= EOMPC_LAND_MAX_SAMPLES) {
        accel = towards(l, distance, v, k * level);
        *landed = 0;
    } else {
        accel = -v * v / (2.0 * distance) + 0.5 * EOMPC_LAND_ALPHA * v;
    }
    *u = u_b + (accel - a) / k;
    if (*landed) {
        band = EOMPC_LAND_BRAKE * fabs(u_b + cog);
        lo = -cog - band, hi = -cog + band;
        if (*u < lo) *u = lo;
        if (hi < *u) *u = hi;
        l->active = 0;
    }
    *acting = s * l->d;
    *u = s * *u;
    return 1;
}
#endif /* EOMPC_LANDING */

/* The known disturbance of this sample; *hold = 1 and *u_hold the input when held. */
static double friction_disturbance(friction_state *f, double *x_hat, double y, double y_ref, int k_star, int *hold,
                                   double *u_hold) {
    double y_hat = dot(eompc_friction_rows, x_hat, NA), speed = dot(eompc_friction_rows + NA, x_hat, NA);
    const double d_hat = x_hat[NA - 1];
    double error = y_ref - y_hat;
    double direction, half;
    int moving;
    if (k_star > 0) f->scale = 1.0;
#if EOMPC_LANDING
    double acting, u;
    int landed;
    if (k_star > 0) {
        memset(&f->land, 0, sizeof(f->land));
    } else if (!f->holding && landing_step(&f->land, y, y_ref, speed, f->last_input, f->level, &acting, &u, &landed)) {
        f->known = acting - d_hat; /* the estimator sees the acting disturbance */
        if (landed) start_hold(f);
        *hold = 1, *u_hold = u;
        return f->known;
    }
#endif
    if (f->holding) { /* _update_hold */
        if (k_star > 0 || hold_broken(f, y, y_ref)) {
            f->holding = 0;
            if (rest_at(f, x_hat)) { /* the estimate at rest where the hold measured the carriage */
                y_hat = dot(eompc_friction_rows, x_hat, NA), speed = dot(eompc_friction_rows + NA, x_hat, NA);
                error = y_ref - y_hat;
            }
        }
    } else if (k_star == 0 && fabs(error) <= EOMPC_ENTRY * hold_band(f) && fabs(speed) <= EOMPC_REST_VELOCITY) {
        start_hold(f);
        hold_broken(f, y, y_ref);
    }
    if (f->holding) {
        half = 0.5 * EOMPC_COULOMB * f->scale;
        *u_hold = -d_hat - half > 0.0 ? -d_hat - half : 0.0;
        if (-d_hat + half < *u_hold) *u_hold = -d_hat + half;
        f->known = -(*u_hold + d_hat);
        *hold = 1;
        return f->known;
    }
    moving = fabs(speed) > EOMPC_REST_VELOCITY;
    direction = sign_of(moving ? speed : error);
    if (k_star > 0)
        f->level = EOMPC_COULOMB;
    else if (moving && f->direction != 0.0 && direction != f->direction) {
        f->level = EOMPC_DECAY * f->level;
        if (f->level < EOMPC_FLOOR * EOMPC_COULOMB) f->level = EOMPC_FLOOR * EOMPC_COULOMB;
    }
    if (moving) f->direction = direction;
    f->known = -(moving || EOMPC_REST_DECAY ? f->level : EOMPC_COULOMB) * direction * f->scale;
    *hold = 0;
    return f->known;
}
#endif /* EOMPC_FRICTION */

/* ------------------------------------------------------------------ the planner (eompc.EnergyOptimalPlanner) */

/* The least-norm candidate of N: its u_0 when every bound holds (Candidate.evaluate). */
static int candidate(int N, const double *v, double *u0) {
    const double *map = eompc_candidate + (size_t)(N - NMIN) * (EOMPC_M + NB) * NV;
    int i;
    for (i = 0; i < NB; ++i) {
        const double b = dot(map + (size_t)(EOMPC_M + i) * NV, v, NV);
        if (!(b <= eompc_upper[i]) || !(-b <= -eompc_lower[i])) return 0;
    }
    for (i = 0; i < EOMPC_M; ++i) u0[i] = dot(map + (size_t)i * NV, v, NV);
    return 1;
}

/* u_ref and y_ref (or F x_ref) inside the bounds (target_ok). */
static int target_ok(const double *v) {
    double x_ref[EOMPC_NX];
    int i;
    for (i = 0; i < EOMPC_M; ++i) {
        const double u_ref = dot(eompc_u_ref_map + i * NV, v, NV);
        if (u_ref > eompc_hi_u[i] + EOMPC_FEAS_TOL || u_ref < eompc_lo_u[i] - EOMPC_FEAS_TOL) return 0;
    }
    for (i = 0; i < EOMPC_NX; ++i) x_ref[i] = dot(eompc_x_ref_map + i * NV, v, NV);
    for (i = 0; i < EOMPC_QY; ++i) {
        double y;
#if EOMPC_HAS_F
        y = dot(eompc_F + i * EOMPC_NX, x_ref, EOMPC_NX);
#else
        y = dot(eompc_C + i * EOMPC_NX, x_ref, EOMPC_NX) + (EOMPC_ND ? dot(eompc_Cd + i * EOMPC_ND_SIZE, v + EOMPC_NX, EOMPC_ND) : 0.0);
#endif
        if (!(y <= eompc_hi_y[i] + EOMPC_FEAS_TOL && y >= eompc_lo_y[i] - EOMPC_FEAS_TOL)) return 0;
    }
    return 1;
}

/* y_ref clipped into the output bounds (bounds on y only): 1 when it moved (_clip_set_point). */
static int clip_set_point(double *v) {
#if EOMPC_HAS_F
    (void)v;
    return 0;
#else
    int i, moved = 0;
    for (i = 0; i < EOMPC_P; ++i) {
        const double shift = EOMPC_ND ? dot(eompc_Cd + i * EOMPC_ND_SIZE, v + EOMPC_NX, EOMPC_ND) : 0.0;
        const double lo = EOMPC_ND ? eompc_lo_y[i] - shift : eompc_lo_y[i];
        const double hi = EOMPC_ND ? eompc_hi_y[i] - shift : eompc_hi_y[i];
        double y = v[SL_R + i];
        y = y < lo ? lo : y;
        y = y > hi ? hi : y;
        if (y != v[SL_R + i]) moved = 1;
        v[SL_R + i] = y;
    }
    return moved;
#endif
}

/* Problem C at N, exactly: the candidate, else DAQP (_probe). */
static int probe(eompc_controller *c, int N, const double *v, effort *e) {
    dense_qp *q = &c->exact[N - NMIN];
    const int ms = N * EOMPC_QU;
    const double *rhs = eompc_terminal_rhs + (size_t)(N - NMIN) * EOMPC_NX * NV;
    double u0[EOMPC_M];
    int i;
    e->qps += 1;
    if (candidate(N, v, u0)) {
        c->from_qp[N - NMIN] = 0;
        return 1;
    }
    for (i = 0; i < ms; ++i) q->bu[i] = eompc_hi_u[i % EOMPC_QU], q->bl[i] = eompc_lo_u[i % EOMPC_QU];
    for (i = 0; i < EOMPC_NX; ++i) q->bu[ms + i] = q->bl[ms + i] = 0.0 + dot(rhs + i * NV, v, NV);
    for (i = 0; i < (N - 1) * EOMPC_QY; ++i) {
        const double moved = -dot(eompc_free_out + (size_t)i * NV, v, NV);
        q->bu[ms + EOMPC_NX + i] = eompc_hi_y[i % EOMPC_QY] + moved;
        q->bl[ms + EOMPC_NX + i] = eompc_lo_y[i % EOMPC_QY] + moved;
    }
    memset(q->f, 0, (size_t)q->n * sizeof(double));
    e->qps += 1;
    if (!qp_solve(q, &e->iterations)) return 0;
    memcpy(c->U[N - NMIN], q->x, (size_t)q->n * sizeof(double));
    c->from_qp[N - NMIN] = 1;
    return 1;
}

/* The smallest feasible N in [lowest, NMAX] (feasibility is monotone in N), or -1 (smallest_feasible). */
static int smallest_feasible(eompc_controller *c, const double *v, int lowest, int hint, effort *e) {
    int lo = lowest, hi = -1;
    if (probe(c, lowest, v, e)) return lowest;
    if (hint != NO_HINT && lo < hint && hint <= NMAX) {
        if (probe(c, hint, v, e))
            hi = hint;
        else
            lo = hint;
    }
    if (hi < 0 && lo < NMAX && probe(c, NMAX, v, e)) hi = NMAX;
    if (hi < 0) return -1;
    if (hi - 1 > lo && probe(c, hi - 1, v, e)) {
        hi = hi - 1;
        while (hi - lo > 1) {
            const int mid = (lo + hi) / 2;
            if (probe(c, mid, v, e))
                hi = mid;
            else
                lo = mid;
        }
    }
    return hi;
}

/* The least-violation plan at N_max, else the least-overshoot plan, else the clipped least-norm plan. */
static int fallback_plan(eompc_controller *c, const double *v, int status, effort *e) {
    const double *rhs = eompc_terminal_rhs + (size_t)(NMAX - NMIN) * EOMPC_NX * NV;
    double b[EOMPC_NX], o[EOMPC_NX * EOMPC_P], shift[N_OUT];
    dense_qp *q = &c->fallback, *s = &c->overshoot;
    int i;
    for (i = 0; i < EOMPC_NX; ++i) b[i] = dot(rhs + i * NV, v, NV);
    for (i = 0; i < EOMPC_NX * EOMPC_P; ++i) o[i] = dot(eompc_observability + i * EOMPC_NX, b, EOMPC_NX);
    for (i = 0; i < NU_MAX; ++i) q->f[i] = dot(eompc_fallback_f_map + i * EOMPC_NX * EOMPC_P, o, EOMPC_NX * EOMPC_P);
    for (i = 0; i < N_OUT; ++i) shift[i] = dot(eompc_free_out + (size_t)i * NV, v, NV);
    for (i = 0; i < FALLBACK_MS; ++i) q->bu[i] = eompc_hi_u[i % EOMPC_QU], q->bl[i] = eompc_lo_u[i % EOMPC_QU];
    for (i = 0; i < N_OUT; ++i) {
        q->bu[FALLBACK_MS + i] = eompc_upper[FALLBACK_MS + i] - shift[i];
        q->bl[FALLBACK_MS + i] = eompc_lower[FALLBACK_MS + i] - shift[i];
    }
    c->hint = NO_HINT;
    c->plan_kind = 2, c->plan_n = NMAX;
    e->qps += 1;
    if (qp_solve(q, &e->iterations)) {
        memcpy(c->fallback_U, q->x, NU_MAX * sizeof(double));
        return status;
    }
    /* least overshoot: output rows twice (y - s <= upper, y + s >= lower), then s >= 0 */
    for (i = 0; i < NU_MAX; ++i) s->f[i] = q->f[i] / EOMPC_FALLBACK_SCALE * EOMPC_FALLBACK_ENERGY_WEIGHT;
    s->f[NU_MAX] = 0.0;
    for (i = 0; i < FALLBACK_MS; ++i) s->bu[i] = q->bu[i], s->bl[i] = q->bl[i];
    for (i = 0; i < N_OUT; ++i) {
        s->bu[FALLBACK_MS + i] = q->bu[FALLBACK_MS + i], s->bl[FALLBACK_MS + i] = -EOMPC_NO_BOUND;
        s->bu[FALLBACK_MS + N_OUT + i] = EOMPC_NO_BOUND, s->bl[FALLBACK_MS + N_OUT + i] = q->bl[FALLBACK_MS + i];
    }
    s->bu[FALLBACK_MS + 2 * N_OUT] = EOMPC_NO_BOUND, s->bl[FALLBACK_MS + 2 * N_OUT] = 0.0;
    e->qps += 1;
    if (qp_solve(s, &e->iterations)) {
        memcpy(c->fallback_U, s->x, NU_MAX * sizeof(double));
        return EOMPC_FALLBACK_OVERSHOOT;
    }
    { /* the least-norm plan at N_max clipped to the input bounds */
        const double *K = eompc_least_norm_gain + offset_of(NMAX, EOMPC_M * EOMPC_NX);
        for (i = 0; i < NU_MAX; ++i) {
            double u = dot(K + i * EOMPC_NX, b, EOMPC_NX);
            u = u < eompc_lo_u[i % EOMPC_QU] ? eompc_lo_u[i % EOMPC_QU] : u;
            c->fallback_U[i] = u > eompc_hi_u[i % EOMPC_QU] ? eompc_hi_u[i % EOMPC_QU] : u;
        }
    }
    return EOMPC_FALLBACK_CLIPPED;
}

/* Problem D on the planning vector v (modified: a clipped set point): status, and *n, u0. */
static int search(eompc_controller *c, double *v, int N0, int *n, double *u0, effort *e) {
    int best, clipped = 0, status;
    if (!target_ok(v)) {
        clipped = clip_set_point(v);
        if (!clipped || !target_ok(v)) {
            status = fallback_plan(c, v, EOMPC_FALLBACK_TARGET, e);
            *n = NMAX, memcpy(u0, c->fallback_U, EOMPC_M * sizeof(double));
            return status;
        }
    }
    best = smallest_feasible(c, v, N0, c->hint, e);
    if (best < 0) {
        status = fallback_plan(c, v, EOMPC_FALLBACK_INFEASIBLE, e);
        *n = NMAX, memcpy(u0, c->fallback_U, EOMPC_M * sizeof(double));
        return status;
    }
    c->hint = best > N0 ? best - 1 : NO_HINT;
    c->plan_n = best;
    if (c->from_qp[best - NMIN]) {
        c->plan_kind = 1;
        memcpy(u0, c->U[best - NMIN], EOMPC_M * sizeof(double));
    } else {
        c->plan_kind = 0;
        candidate(best, v, u0);
    }
    *n = best;
    status = best == N0 ? EOMPC_OPTIMAL : EOMPC_TIME_OPTIMAL;
    return clipped ? EOMPC_FALLBACK_CLIPPED_TARGET : status;
}

static int plan(eompc_controller *c, double *v, int k_star, int *n, double *u0, effort *e) {
    const int lowest = k_star > 0 ? EOMPC_N_MIN_MOVING : EOMPC_N_MIN_SETTLE;
    int N0 = k_star > lowest ? k_star : lowest;
    if (NMAX < N0) N0 = NMAX;
    if (candidate(N0, v, u0)) {
        c->hint = NO_HINT;
        c->plan_n = N0, c->plan_kind = 0;
        *n = N0;
        e->qps = 1, e->iterations = 0;
        return EOMPC_OPTIMAL;
    }
    return search(c, v, N0, n, u0, e);
}

/* ------------------------------------------------------------------ one sample (base.Controller.step) */

int eompc_step(eompc_controller *c, const double *y, const double *y_ref, int k_star, eompc_output *out) {
    double x_hat[NA], v[NV], u[EOMPC_M], u_hold = 0.0;
#if EOMPC_FRICTION
    double known;
#endif
    const double *estimate;
    effort e = {0, 0};
    int i, status, n = NMAX, hold = 0;
    if (c == NULL || y == NULL || y_ref == NULL || out == NULL) return EOMPC_ERROR_NULL;
    if (!all_finite(y, EOMPC_P) || !all_finite(y_ref, EOMPC_P) || k_star < 0) return EOMPC_ERROR_INPUT;
    for (i = 0; i < EOMPC_P; ++i) c->sample[SL_Y + i] = y[i], c->sample[SL_R + i] = y_ref[i];
#if EOMPC_FRICTION && EOMPC_IN_FLIGHT
    c->sample[EOMPC_NX] += c->fr.known; /* the friction acts on the plant now, not through the delay */
#elif EOMPC_FRICTION
    c->sample[SL_U] += c->fr.known; /* the input the model saw: u_prev plus the known friction */
#endif
    estimate = k_star > 0 ? eompc_estimate_moving : eompc_estimate; /* estimator_moving while a move is active */
    for (i = 0; i < NA; ++i) x_hat[i] = dot(estimate + i * NV, c->sample, NV);
#if EOMPC_FRICTION && EOMPC_IN_FLIGHT
    x_hat[EOMPC_NX] -= c->fr.known;
#endif
    memcpy(c->sample, x_hat, sizeof(x_hat));
#if EOMPC_ADAPTATION
    if (k_star > c->ad.k_prev)
        adapt_restart(&c->ad, x_hat[EOMPC_NX]);
    else if (k_star > 0)
        adapt_update(&c->ad, x_hat[EOMPC_NX]);
#if EOMPC_FRICTION
    else if (c->ad.k_prev > 0) { /* arrived: the friction in the model's units (FrictionModel.arrive) */
        const double g = adapt_gain(&c->ad);
        c->fr.scale = 1.0 + g;
        x_hat[EOMPC_NX] += g * EOMPC_COULOMB * c->fr.direction;
        c->sample[EOMPC_NX] = x_hat[EOMPC_NX];
    }
#endif
    c->ad.k_prev = k_star;
#endif
#if EOMPC_FRICTION
    known = friction_disturbance(&c->fr, x_hat, y[0], y_ref[0], k_star, &hold, &u_hold);
    memcpy(c->sample, x_hat, sizeof(x_hat)); /* at the end of a hold the estimate may be set at rest */
#endif
    memcpy(v, c->sample, sizeof(v));
#if EOMPC_FRICTION
    v[EOMPC_NX] += known;
#endif
    status = plan(c, v, k_star, &n, u, &e);
    memcpy(c->plan_sample, v, sizeof(v));
    if (hold) u[0] = u_hold;
#if EOMPC_FRICTION
    c->fr.last_input = u[0]; /* a breakaway's current tells the friction level */
#endif
    for (i = 0; i < EOMPC_M; ++i) c->sample[SL_U + i] = u[i];
    for (i = 0; i < EOMPC_M; ++i) out->u[i] = u[i], out->u_ref[i] = dot(eompc_input_target + i * NV, c->sample, NV);
#if EOMPC_ADAPTATION
    if (hold || k_star == 0) { /* after the arrival: the gain correction alone, a current of the plant */
        c->ad.has_last = 0;
        out->u[0] = clip(u[0] / (1.0 + adapt_gain(&c->ad)), EOMPC_ADAPT_U_LO, EOMPC_ADAPT_U_HI);
    } else { /* moving: the planner's input w stays in the sample (the model's input), the plant gets the correction */
        const double w = u[0], v_hat = dot(eompc_adapt_velocity, x_hat, NA);
        const double applied = clip(adapt_correct(&c->ad, w, v_hat), EOMPC_ADAPT_U_LO, EOMPC_ADAPT_U_HI);
        c->ad.last[0] = applied, c->ad.last[1] = v_hat, c->ad.last[2] = applied - w, c->ad.has_last = 1;
        out->u[0] = applied;
    }
#endif
    for (i = 0; i < EOMPC_NX; ++i) out->x_hat[i] = x_hat[i];
    for (i = 0; i < EOMPC_ND_SIZE; ++i) out->d_hat[i] = i < EOMPC_ND ? x_hat[EOMPC_NX + i] : 0.0;
    out->n = n, out->k_star = k_star, out->status = status, out->qps = e.qps, out->iterations = e.iterations;
    return status;
}

/* ------------------------------------------------------------------ diagnostics */

void eompc_plan(const eompc_controller *c, double *u_plan, double *y_plan) {
    const double *v = c->plan_sample;
    const int N = c->plan_n;
    double U[NU_MAX];
    int i, j, k;
    if (c->plan_kind == 2) {
        memcpy(U, c->fallback_U, sizeof(U));
    } else if (c->plan_kind == 1) {
        memcpy(U, c->U[N - NMIN], (size_t)N * EOMPC_M * sizeof(double));
    } else { /* U = K_N b_N */
        const double *K = eompc_least_norm_gain + offset_of(N, EOMPC_M * EOMPC_NX);
        const double *rhs = eompc_terminal_rhs + (size_t)(N - NMIN) * EOMPC_NX * NV;
        double b[EOMPC_NX];
        for (i = 0; i < EOMPC_NX; ++i) b[i] = dot(rhs + i * NV, v, NV);
        for (i = 0; i < N * EOMPC_M; ++i) U[i] = dot(K + i * EOMPC_NX, b, EOMPC_NX);
    }
    for (k = 0; k < NMAX; ++k)
        for (i = 0; i < EOMPC_M; ++i)
            u_plan[k * EOMPC_M + i] = k < N ? U[k * EOMPC_M + i] : dot(eompc_u_ref_map + i * NV, v, NV);
    for (k = 0; k <= NMAX; ++k)
        for (i = 0; i < EOMPC_P; ++i) {
            const size_t row = ((size_t)k * EOMPC_P + i) * NV, tail = ((size_t)(k > N ? k - N : 0) * EOMPC_P + i) * NV;
            double y = dot(eompc_plan_free + row, v, NV) + dot(eompc_plan_tail + tail, v, NV);
            for (j = 0; j < N && j < k; ++j) y += dot(eompc_plan_pulse + ((size_t)(k - j) * EOMPC_P + i) * EOMPC_M, U + j * EOMPC_M, EOMPC_M);
            y_plan[k * EOMPC_P + i] = y;
        }
}

const char *eompc_status_text(int status) {
    switch (status) {
    case EOMPC_OPTIMAL: return "optimal";
    case EOMPC_TIME_OPTIMAL: return "time-optimal";
    case EOMPC_FALLBACK_CLIPPED_TARGET: return "fallback: set point outside the output bounds, clipped to them";
    case EOMPC_FALLBACK_TARGET: return "fallback: target outside bounds, least-violation plan";
    case EOMPC_FALLBACK_INFEASIBLE: return "fallback: no feasible N <= N_max, least-violation plan";
    case EOMPC_FALLBACK_OVERSHOOT: return "fallback: bounds cannot be met, least-overshoot plan at N_max";
    case EOMPC_FALLBACK_CLIPPED: return "fallback: bounds cannot be met, clipped least-norm plan at N_max";
    case EOMPC_ERROR_INPUT: return "error: a NaN or infinite input, or k_star < 0";
    case EOMPC_ERROR_NULL: return "error: a NULL argument";
    case EOMPC_ERROR_SOLVER: return "error: a QP could not be set up";
    default: return "unknown";
    }
}
