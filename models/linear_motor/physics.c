/* Linear motor physics, see physics.h and README.md. */
#include <math.h>

#include "physics.h"
#include "cogging_table.h" /* COGGING_ROWS, COGGING_X [m], COGGING_Y [A]: generated from cogging.csv */

/* Stick, slip, turning or direction-flip events located inside one internal step (a few at most). */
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
    /* the bracket COGGING_X[lo] <= xi < COGGING_X[lo + 1] (unique: the positions increase strictly),
     * started from where an evenly spaced table would have it and corrected by steps: the same
     * bracket a bisection finds, in a step or two instead of six unpredictable branches (the
     * lookup was half of the plant's time) */
    int lo = (int)(xi / table_period * (COGGING_ROWS - 1));
    if (lo > COGGING_ROWS - 2) lo = COGGING_ROWS - 2;
    if (lo < 0) lo = 0;
    while (lo > 0 && COGGING_X[lo] > xi) lo--;
    while (lo < COGGING_ROWS - 2 && COGGING_X[lo + 1] <= xi) lo++;
    const int hi = lo + 1;
    /* cog = scale * (I_lo + w (I_hi - I_lo)) */
    const double w = (xi - COGGING_X[lo]) / (COGGING_X[hi] - COGGING_X[lo]);
    return p->cogging_scale * (COGGING_Y[lo] + w * (COGGING_Y[hi] - COGGING_Y[lo]));
}

static int sign_of(double value) { return value > 0.0 ? 1 : -1; }

/* Direction of the motion from s on under the effective current u_eff: the sign of the velocity, or
 * at rest the sign of the force (0: stays at rest). */
static int motion(const MotorParameters *p, const MotorState *s, double u_eff) {
    if (s->v != 0.0) return sign_of(s->v);
    const double force = p->force_constant * u_eff;
    return force > 0.0 ? 1 : (force < 0.0 ? -1 : 0);
}

/* Which regime acts from s on under u over the next h seconds (h = 0: at this instant); updates
 * s->dir on breakaway or reversal. The cogging is taken at the predicted midpoint x + v h/2 (the
 * midpoint rule: second order in h); at rest that is x itself, so holding and breakaway are decided
 * on the cogging where the carriage is. */
static Regime resolve(const MotorParameters *p, MotorState *s, double u, double h) {
    Regime r = {0.0, 0};
    const double cog = motor_cogging(p, s->x + 0.5 * h * s->v);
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
        /* d = dir Fc + cog; x_ext follows the motion along dir, and dir flips once the carriage has
         * travelled direction_hysteresis against it (with 0: as soon as it moves against dir) */
        if (s->dir * (s->x - s->x_ext) > 0.0) s->x_ext = s->x;
        r.d = s->dir * p->coulomb_current + cog;
        if (motion(p, s, u + r.d) == -s->dir && s->dir * (s->x_ext - s->x) >= p->direction_hysteresis) {
            s->dir = -s->dir;
            s->x_ext = s->x;
            r.d = s->dir * p->coulomb_current + cog;
        }
        return r;
    }
    default:
        if (s->v != 0.0) s->dir = sign_of(s->v);
        return r;
    }
}

/* Velocity at which the next event happens (NAN: none). */
static double event_velocity(const MotorParameters *p) {
    switch (p->friction_model) {
    case FRICTION_PHYSICAL: return 0.0;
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

/* Time t in [0, t_end] at which x(t) = xt under v' = f - a v, given that x is monotone on [0, t_end]
 * and x(0) - xt, x(t_end) - xt have opposite signs (or the latter is 0): safeguarded Newton. */
static double time_to_position(const MotorState *s, double a, double f, double xt, double t_end) {
    double lo = 0.0, hi = t_end;
    const double g_lo = s->x - xt;
    MotorState probe = *s;
    flow(&probe, a, f, t_end);
    const double g_hi = probe.x - xt;
    if (g_hi == 0.0 || g_lo == g_hi) return t_end;
    double t = t_end * g_lo / (g_lo - g_hi); /* secant start */
    for (int i = 0; i < 200; i++) {
        if (!(t > lo && t < hi)) t = 0.5 * (lo + hi);
        probe = *s;
        flow(&probe, a, f, t);
        const double g = probe.x - xt;
        if (g == 0.0) return t;
        if ((g > 0.0) == (g_lo > 0.0)) lo = t; else hi = t;
        if (hi - lo <= 4e-16 * hi) break;
        const double next = (probe.v != 0.0) ? t - g / probe.v : 0.5 * (lo + hi);
        if (next == t) break;
        t = next;
    }
    return hi; /* the side at which the crossing has happened */
}

static void update_extreme(MotorState *s) {
    if (s->dir * (s->x - s->x_ext) > 0.0) s->x_ext = s->x;
}

/* Paper model: d = dir Fc + cog (at the sub-step's predicted midpoint) held over each sub-step; the step is split where the velocity crosses
 * zero (a turning point: x_ext is reached there) and where the reverse travel reaches the hysteresis
 * (the flip: dir changes and d with it). Between splits x is monotone. */
static MotorState advance_paper(const MotorParameters *p, MotorState s, double u, double h, double a, double k) {
    double left = h;
    for (int events = 0; left > 0.0; events++) {
        const Regime r = resolve(p, &s, u, left); /* flips at once when the reverse travel is already reached */
        const double f = k * (u + r.d);
        if (events >= MAX_EVENTS) {
            flow(&s, a, f, left);
            update_extreme(&s);
            return s;
        }
        const double t_turn = time_to_velocity(s.v, 0.0, a, f);
        const double t_seg = t_turn < left ? t_turn : left;
        if (motion(p, &s, u + r.d) == -s.dir) {
            /* moving against dir: does x reach x_ext - dir hysteresis before the segment ends? */
            const double xt = s.x_ext - s.dir * p->direction_hysteresis;
            MotorState end = s;
            flow(&end, a, f, t_seg);
            if (s.dir * (end.x - xt) <= 0.0) {
                const double t = time_to_position(&s, a, f, xt, t_seg);
                flow(&s, a, f, t);
                s.x = xt;
                if (t >= t_turn) s.v = 0.0;
                s.dir = -s.dir;
                s.x_ext = s.x;
                left -= t;
                continue;
            }
            s = end;
        } else {
            flow(&s, a, f, t_seg);
        }
        if (t_turn <= left) s.v = 0.0; /* turning point (or at rest) exactly */
        update_extreme(&s);
        left -= t_seg;
    }
    return s;
}

double motor_disturbance(const MotorParameters *p, const MotorState *s, double u, int *stuck) {
    MotorState probe = *s;
    const Regime r = resolve(p, &probe, u, 0.0);
    if (stuck) *stuck = r.held;
    return r.d;
}

MotorState motor_advance(const MotorParameters *p, MotorState s, double u, double h) {
    const double a = p->damping / p->mass;
    const double k = p->force_constant / p->mass;
    if (p->friction_model == FRICTION_PAPER) return advance_paper(p, s, u, h, a, k);
    double left = h;
    for (int events = 0; left > 0.0; events++) {
        const Regime r = resolve(p, &s, u, left);
        if (r.held) {
            s.v = 0.0;
            return s;
        }
        /* m x'' = Kf (u + d) - b x' */
        const double f = k * (u + r.d);
        const double target = event_velocity(p);
        const double t = (isnan(target) || events >= MAX_EVENTS) ? INFINITY : time_to_velocity(s.v, target, a, f);
        if (t >= left) {
            flow(&s, a, f, left);
            return s;
        }
        flow(&s, a, f, t);
        s.v = target;
        left -= t;
    }
    return s;
}
