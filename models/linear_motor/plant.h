/* Linear motor: the data of one FMU instance. Field names are the model variable names
 * (modelDescription.fmi2.xml / .fmi3.xml); the build checks them by compiling the generated table. */
#ifndef LINEAR_MOTOR_PLANT_H
#define LINEAR_MOTOR_PLANT_H

#include "physics.h"

typedef struct {
    /* parameters */
    double mass;
    double damping;
    double force_constant;
    double coulomb_current;
    double static_current;
    double cogging_scale;
    double cogging_period;
    double initial_position;
    int friction_model;
    double internal_step;
    double direction_hysteresis;
    /* input */
    double u;
    /* outputs */
    double position;
    double velocity;
    double disturbance;
    double cogging;
    int stuck;
    /* state */
    MotorState state;
} ModelData;

/* What one internal step needs: the parameters and its length. */
typedef struct {
    MotorParameters parameters;
    double dt;
} ModelStep;

#endif
