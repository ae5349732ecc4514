/* Linear motor physics, see physics.h and README.md. */
#include <math.h>

#include "physics.h"
#include "cogging_table.h" /* COGGING_ROWS, COGGING_X [m], COGGING_Y [A]: generated from cogging.csv */

/* Stick, slip or direction events located inside one internal step (at most two can happen). */
#define MAX_EVENTS 8

typedef struct {
    double d; /* disturbance current acting [A] */
    int held; /* static friction holds the carriage at rest */
} Regime;

double motor_cogging(const MotorParameters *p, double x) {
    if (p->friction_model == FRICTION_OFF || p->cogging_scale == 0.0) return 0.0;
    const double table_period = COGGING_X[COGGING_ROWS - 1];
    /* xi = (x mod P) * P_table / P */
    double xi = fmod(x, p->cogging_period);
    if (xi < 0.0) xi += p->cogging_period;
    xi *= table_period / p->cogging_period;
    if (!(xi < table_period)) xi = 0.0;
    int lo = 0, hi = COGGING_ROWS - 1;
    while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (COGGING_X[mid] <= xi) lo = mid; else hi = mid;
    }
    /* cog = scale * (I_lo + w (I_hi - I_lo)) */
    const double w = (xi - COGGING_X[lo]) / (COGGING_X[hi] - COGGING_X[lo]);
    return p->cogging_scale * (COGGING_Y[lo] + w * (COGGING_Y[hi] - COGGING_Y[lo]));
}

static int sign_of(double value) { return value > 0.0 ? 1 : -1; }

/* Which regime acts from s on under u; updates s->dir on breakaway or reversal. */
static Regime resolve(const MotorParameters *p, MotorState *s, double u) {
    Regime r = {0.0, 0};
    const double cog = motor_cogging(p, s->x);
    switch (p->friction_model) {
    case FRICTION_PHYSICAL:
        if (s->v == 0.0) {
            /* at rest: held while |u + cog| <= Fs, static friction then cancels u + cog (u_eff = 0) */
            const double net = u + cog;
            if (fabs(net) <= p->static_current) {
                r.held = 1;
                r.d = -u;
                return r;
            }
            s->dir = sign_of(net); /* breakaway */
        } else {
            s->dir = sign_of(s->v);
        }
        /* d = cog - sign(v) Fc */
        r.d = cog - s->dir * p->coulomb_current;
        return r;
    case FRICTION_PAPER: {
        /* d = dir Fc + cog, dir flips only once the reverse speed reaches the threshold */
        const double vth = p->direction_threshold;
        const double along = s->dir * s->v;
        if (along < -vth) {
            s->dir = -s->dir;
        } else if (along == -vth) {
            const double force = p->force_constant * (u + s->dir * p->coulomb_current + cog) - p->damping * s->v;
            if (s->dir * force < 0.0) s->dir = -s->dir;
        }
        r.d = s->dir * p->coulomb_current + cog;
        return r;
    }
    default:
        if (s->v != 0.0) s->dir = sign_of(s->v);
        return r;
    }
}

/* Velocity at which the next event happens (NAN: none). */
static double event_velocity(const MotorParameters *p, const MotorState *s) {
    switch (p->friction_model) {
    case FRICTION_PHYSICAL: return 0.0;
    case FRICTION_PAPER: return -s->dir * p->direction_threshold;
    default: return NAN;
    }
}

/* Exact solution of v' = f - a v over t: v = v0 e^(-at) + f phi1, x = x0 + v0 phi1 + f phi2. */
static void flow(MotorState *s, double a, double f, double t) {
    const double z = a * t;
    const double e = exp(-z);
    double phi1, phi2;
    if (z < 1e-3) {
        /* phi1 = t (1 - z/2 + z^2/6 - ...), phi2 = t^2 (1/2 - z/6 + z^2/24 - ...) */
        phi1 = t * (1.0 - z / 2.0 * (1.0 - z / 3.0 * (1.0 - z / 4.0 * (1.0 - z / 5.0))));
        phi2 = t * t * (0.5 - z / 6.0 * (1.0 - z / 4.0 * (1.0 - z / 5.0 * (1.0 - z / 6.0))));
    } else {
        /* phi1 = (1 - e^(-at)) / a, phi2 = (t - phi1) / a */
        phi1 = -expm1(-z) / a;
        phi2 = (t - phi1) / a;
    }
    s->x += s->v * phi1 + f * phi2;
    s->v = s->v * e + f * phi1;
}

/* First t > 0 at which v(t) = vt under v' = f - a v (INFINITY if never). */
static double time_to_velocity(double v0, double vt, double a, double f) {
    if (v0 == vt) return INFINITY;
    if (a > 0.0) {
        /* e^(-at) - 1 = a (vt - v0) / (a v0 - f) */
        const double q = a * (vt - v0) / (a * v0 - f);
        return (q > -1.0 && q < 0.0) ? -log1p(q) / a : INFINITY;
    }
    const double t = (f != 0.0) ? (vt - v0) / f : INFINITY;
    return t > 0.0 ? t : INFINITY;
}

double motor_disturbance(const MotorParameters *p, const MotorState *s, double u, int *stuck) {
    MotorState probe = *s;
    const Regime r = resolve(p, &probe, u);
    if (stuck) *stuck = r.held;
    return r.d;
}

MotorState motor_advance(const MotorParameters *p, MotorState s, double u, double h) {
    const double a = p->damping / p->mass;
    const double k = p->force_constant / p->mass;
    double left = h;
    for (int events = 0; left > 0.0; events++) {
        const Regime r = resolve(p, &s, u);
        if (r.held) {
            s.v = 0.0;
            return s;
        }
        /* m x'' = Kf (u + d) - b x' */
        const double f = k * (u + r.d);
        const double target = event_velocity(p, &s);
        const double t = (isnan(target) || events >= MAX_EVENTS) ? INFINITY : time_to_velocity(s.v, target, a, f);
        if (t >= left) {
            flow(&s, a, f, left);
            return s;
        }
        flow(&s, a, f, t);
        s.v = target;
        if (p->friction_model == FRICTION_PAPER) s.dir = -s.dir;
        left -= t;
    }
    return s;
}
