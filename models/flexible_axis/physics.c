/* Flexible axis physics, see physics.h and README.md. */
#include <math.h>
#include <string.h>

#include "physics.h"

/* Stick and slip events located inside one internal step (a few at most). */
#define MAX_EVENTS 16
/* Largest matrix exponentiated: the motor-free system with its input column. */
#define N_MAX 5
#define TAYLOR_DEGREE 18

typedef struct {
    double d;  /* friction current acting on the motor [A] */
    int held;  /* static friction holds the motor at rest */
    int dir;   /* direction of the motor's motion (+1, -1; 0 without friction) */
} Regime;

/* E = e^M for an n x n matrix M (n <= N_MAX): scaling and squaring of a Taylor polynomial. */
static void expm(int n, const double M[N_MAX][N_MAX], double E[N_MAX][N_MAX]) {
    double norm = 0.0;
    for (int j = 0; j < n; j++) {
        double column = 0.0;
        for (int i = 0; i < n; i++) column += fabs(M[i][j]);
        if (column > norm) norm = column;
    }
    int squarings = 0;
    while (norm > 0.5 && squarings < 1000) {
        norm *= 0.5;
        squarings++;
    }
    double X[N_MAX][N_MAX], T[N_MAX][N_MAX], P[N_MAX][N_MAX];
    const double scale = ldexp(1.0, -squarings);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) X[i][j] = M[i][j] * scale;
    /* e^X = I + X/1 (I + X/2 (I + ... (I + X/N))) */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) T[i][j] = (i == j);
    for (int k = TAYLOR_DEGREE; k >= 1; k--) {
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double sum = 0.0;
                for (int l = 0; l < n; l++) sum += X[i][l] * T[l][j];
                P[i][j] = (i == j) + sum / k;
            }
        memcpy(T, P, sizeof T);
    }
    /* e^M = (e^X)^(2^squarings) */
    for (int s = 0; s < squarings; s++) {
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double sum = 0.0;
                for (int l = 0; l < n; l++) sum += T[i][l] * T[l][j];
                P[i][j] = sum;
            }
        memcpy(T, P, sizeof T);
    }
    memcpy(E, T, sizeof T);
}

AxisFlow axis_flow(const AxisParameters *p, double h) {
    const double m1 = p->motor_mass, m2 = p->load_mass, k = p->stiffness, c = p->coupling_damping;
    const double b1 = p->motor_damping, b2 = p->load_damping;
    AxisFlow flow;
    flow.h = h;
    double M[N_MAX][N_MAX] = {{0.0}}, E[N_MAX][N_MAX];
    /* (x1, v1, x2, v2, a)' = [A e_v1; 0 0] (x1, v1, x2, v2, a): the motor free, a its held acceleration */
    M[0][1] = h;
    M[1][0] = -k / m1 * h, M[1][1] = -(b1 + c) / m1 * h, M[1][2] = k / m1 * h, M[1][3] = c / m1 * h, M[1][4] = h;
    M[2][3] = h;
    M[3][0] = k / m2 * h, M[3][1] = c / m2 * h, M[3][2] = -k / m2 * h, M[3][3] = -(c + b2) / m2 * h;
    expm(N_MAX, M, E);
    for (int i = 0; i < 4; i++) {
        for (int j = 0; j < 4; j++) flow.slip[i][j] = E[i][j];
        flow.gain[i] = E[i][4];
    }
    /* (q, v2)' = [0 1; -k/m2 -(c + b2)/m2] (q, v2), q = x2 - x1: the motor held */
    double S[N_MAX][N_MAX] = {{0.0}}, F[N_MAX][N_MAX];
    S[0][1] = h;
    S[1][0] = -k / m2 * h, S[1][1] = -(c + b2) / m2 * h;
    expm(2, S, F);
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) flow.stick[i][j] = F[i][j];
    return flow;
}

static int sign_of(double value) { return value > 0.0 ? 1 : -1; }

/* Current equivalent of every force on the motor but friction, at rest: i - (k (x1 - x2) - c v2) / Kf. */
static double net_current(const AxisParameters *p, const AxisState *s, double i) {
    const double coupling = -p->stiffness * (s->x1 - s->x2) - p->coupling_damping * (s->v1 - s->v2);
    return i + coupling / p->force_constant;
}

/* Which regime acts from s on under the current i. */
static Regime resolve(const AxisParameters *p, const AxisState *s, double i) {
    Regime r = {0.0, 0, 0};
    if (p->friction != FRICTION_PHYSICAL) return r;
    if (s->v1 != 0.0) {
        r.dir = sign_of(s->v1);
    } else {
        /* at rest: held while |net| <= Fs, static friction then cancels the net current */
        const double net = net_current(p, s, i);
        if (fabs(net) <= p->static_current) {
            r.held = 1;
            r.d = 0.0 - net; /* +0 when net = 0 */
            return r;
        }
        r.dir = sign_of(net); /* breakaway */
    }
    /* d = -sign(v1) Fc */
    r.d = -r.dir * p->coulomb_current;
    return r;
}

/* The state after t in regime r: the motor free with acceleration a = Kf (i + d) / m1, or held. */
static AxisState flow_by(const AxisFlow *f, const AxisState *s, const Regime *r, double a) {
    AxisState out;
    if (r->held) {
        /* (q, v2)(t) = e^(S t) (q, v2)(0), x1 and v1 = 0 held */
        const double q = s->x2 - s->x1;
        out.x1 = s->x1;
        out.v1 = 0.0;
        out.x2 = s->x1 + (f->stick[0][0] * q + f->stick[0][1] * s->v2);
        out.v2 = f->stick[1][0] * q + f->stick[1][1] * s->v2;
        return out;
    }
    /* X(t) = e^(A t) X(0) + int_0^t e^(A s) ds e_v1 a */
    const double x[4] = {s->x1, s->v1, s->x2, s->v2};
    double y[4];
    for (int i = 0; i < 4; i++)
        y[i] = f->slip[i][0] * x[0] + f->slip[i][1] * x[1] + f->slip[i][2] * x[2] + f->slip[i][3] * x[3] + f->gain[i] * a;
    out.x1 = y[0], out.v1 = y[1], out.x2 = y[2], out.v2 = y[3];
    return out;
}

/* > 0 once the regime's event has happened at state s: the breakaway (held) or the motor stopping or
 * reversing (moving, >= 0 counts). */
static double gauge(const AxisParameters *p, const AxisState *s, const Regime *r, double i) {
    if (r->held) return fabs(net_current(p, s, i)) - p->static_current;
    return -r->dir * s->v1;
}

static int happened(const Regime *r, double g) { return r->held ? g > 0.0 : g >= 0.0; }

/* First time in (0, t_end] at which the event of regime r happens, given that it has not at 0 and has
 * at t_end: Illinois regula falsi with a bisection every fourth iteration, to rounding. *at receives
 * the state there (on the side where the event has happened). */
static double locate(const AxisParameters *p, const AxisState *s, const Regime *r, double i, double a, double t_end,
                     const AxisState *s_end, AxisState *at) {
    double lo = 0.0, hi = t_end;
    double g_lo = gauge(p, s, r, i), g_hi = gauge(p, s_end, r, i);
    *at = *s_end;
    int side = 0;
    for (int iteration = 0; iteration < 200 && hi - lo > 4e-16 * hi; iteration++) {
        double t = (iteration % 4 != 3 && g_hi > g_lo) ? lo + (hi - lo) * (-g_lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
        if (!(t > lo && t < hi)) t = 0.5 * (lo + hi);
        if (!(t > lo && t < hi)) break;
        const AxisFlow f = axis_flow(p, t);
        const AxisState probe = flow_by(&f, s, r, a);
        const double g = gauge(p, &probe, r, i);
        if (happened(r, g)) {
            hi = t, g_hi = g, *at = probe;
            if (side == 1) g_lo *= 0.5;
            side = 1;
        } else {
            lo = t, g_lo = g;
            if (side == -1) g_hi *= 0.5;
            side = -1;
        }
    }
    return hi;
}

double axis_friction(const AxisParameters *p, const AxisState *s, double i, int *stuck) {
    const Regime r = resolve(p, s, i);
    if (stuck) *stuck = r.held;
    return r.d;
}

AxisState axis_advance(const AxisParameters *p, const AxisFlow *flow, AxisState s, double i) {
    double left = flow->h;
    for (int events = 0; left > 0.0; events++) {
        const Regime r = resolve(p, &s, i);
        /* m1 a = Kf (i + d), the rest of the motor's forces is in A */
        const double a = p->force_constant * (i + r.d) / p->motor_mass;
        AxisFlow local;
        const AxisFlow *f = flow;
        if (left != flow->h) {
            local = axis_flow(p, left);
            f = &local;
        }
        AxisState end = flow_by(f, &s, &r, a);
        if (r.dir == 0 && !r.held) return end; /* no friction */
        if (!happened(&r, gauge(p, &end, &r, i))) return end;
        if (events >= MAX_EVENTS) {
            if (!r.held) end.v1 = 0.0; /* never a sign change of the motor velocity */
            return end;
        }
        AxisState at;
        const double t = locate(p, &s, &r, i, a, left, &end, &at);
        s = at;
        if (!r.held) s.v1 = 0.0; /* stopped (or turning) exactly */
        left -= t;
    }
    return s;
}
