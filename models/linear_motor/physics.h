/* Linear motor physics: a mass-damper driven by a current, with Coulomb friction and cogging.
 *
 *   m x'' = Kf (u + d) - b x'        d: disturbance current [A], see README.md
 *
 * Pure functions of state, input and parameters: no FMI, no I/O, no logging. */
#ifndef LINEAR_MOTOR_PHYSICS_H
#define LINEAR_MOTOR_PHYSICS_H

typedef enum {
    FRICTION_OFF = 0,      /* no friction, no cogging: the plain mass-damper */
    FRICTION_PHYSICAL = 1, /* friction opposes motion, stick-slip with a static band */
    FRICTION_PAPER = 2     /* d = dir * Fc + cog(x) added to the current, Eq. (13) of the paper */
} FrictionModel;

typedef struct {
    double mass;                /* m [kg] */
    double damping;             /* b [N.s/m] */
    double force_constant;      /* Kf [N/A] */
    double coulomb_current;     /* Fc [A], kinetic friction level */
    double static_current;      /* Fs [A], breakaway level (physical model) */
    double cogging_scale;       /* [1], multiplies the cogging table */
    double cogging_period;      /* [m], the table is stretched to this period */
    double direction_hysteresis; /* [m], paper model: reverse travel that flips the direction */
    int friction_model;         /* FrictionModel */
} MotorParameters;

typedef struct {
    double x;  /* position [m] */
    double v;  /* velocity [m/s] */
    int dir;   /* held direction of motion, +1 or -1 */
    double x_ext; /* paper model: extreme position along dir since the last flip [m] */
} MotorState;

/* Cogging current at position x [A]: cogging_scale * table(x mod period), periodic linear interpolation. */
double motor_cogging(const MotorParameters *p, double x);

/* Disturbance current d = u_eff - u that acts from state s under input u from now on [A];
 * *stuck (may be NULL) tells whether static friction holds the carriage. */
double motor_disturbance(const MotorParameters *p, const MotorState *s, double u, int *stuck);

/* Advance the state by h seconds with the input u held constant (one internal step). The cogging is
 * held at its value at the step's predicted midpoint x + v h/2 (second order in h); stick, slip and
 * direction changes inside the step are located exactly and the step is split there (the cogging
 * taken again at the midpoint of what is left). */
MotorState motor_advance(const MotorParameters *p, MotorState s, double u, double h);

#endif
