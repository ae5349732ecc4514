/* Flexible axis physics: two masses coupled by a spring-damper, driven by a current on the motor side,
 * with Coulomb friction and stick-slip on the motor.
 *
 *   m1 x1'' = Kf (i + d) - b1 x1' - k (x1 - x2) - c (x1' - x2')     motor
 *   m2 x2'' =                 k (x1 - x2) + c (x1' - x2') - b2 x2'   load
 *
 * d: friction current acting on the motor [A], see README.md. Pure functions of state, input and
 * parameters: no FMI, no I/O, no logging. */
#ifndef FLEXIBLE_AXIS_PHYSICS_H
#define FLEXIBLE_AXIS_PHYSICS_H

typedef enum {
    FRICTION_OFF = 0,     /* no friction: the linear two-mass model */
    FRICTION_PHYSICAL = 1 /* Coulomb friction on the motor, stick-slip with a static band */
} Friction;

typedef struct {
    double motor_mass;       /* m1 [kg] */
    double load_mass;        /* m2 [kg] */
    double stiffness;        /* k [N/m] */
    double coupling_damping; /* c [N.s/m] */
    double motor_damping;    /* b1 [N.s/m] */
    double load_damping;     /* b2 [N.s/m] */
    double force_constant;   /* Kf [N/A] */
    double coulomb_current;  /* Fc [A], kinetic friction level */
    double static_current;   /* Fs [A], breakaway level */
    int friction;            /* Friction */
} AxisParameters;

typedef struct {
    double x1; /* motor position [m] */
    double v1; /* motor velocity [m/s] */
    double x2; /* load position [m] */
    double v2; /* load velocity [m/s] */
} AxisState;

/* The exact solution of the linear parts over one step length h, computed once per step length. */
typedef struct {
    double h;
    double slip[4][4];  /* e^(A h) on (x1, v1, x2, v2), motor free */
    double gain[4];     /* int_0^h e^(A s) ds e_v1: response to a unit motor acceleration held over h */
    double stick[2][2]; /* e^(S h) on (x2 - x1, v2), motor held */
} AxisFlow;

AxisFlow axis_flow(const AxisParameters *p, double h);

/* Friction current acting on the motor from state s under the current i from now on [A];
 * *stuck (may be NULL) tells whether static friction holds the motor. */
double axis_friction(const AxisParameters *p, const AxisState *s, double i, int *stuck);

/* Advance the state by flow->h with the current i held (one internal step). Stick and slip inside
 * the step are located on the exact solution and the step is split there. */
AxisState axis_advance(const AxisParameters *p, const AxisFlow *flow, AxisState s, double i);

#endif
