/* Flexible axis: the data of one FMU instance. Field names are the model variable names
 * (modelDescription.fmi2.xml / .fmi3.xml); the build checks them by compiling the generated table. */
#ifndef FLEXIBLE_AXIS_PLANT_H
#define FLEXIBLE_AXIS_PLANT_H

#include "physics.h"

typedef struct {
    /* parameters */
    double motor_mass;
    double load_mass;
    double stiffness;
    double coupling_damping;
    double motor_damping;
    double load_damping;
    double force_constant;
    double coulomb_current;
    double static_current;
    int friction;
    double initial_position;
    double internal_step;
    /* input */
    double motor_current;
    /* outputs */
    double load_position;
    double load_velocity;
    double motor_position;
    double motor_velocity;
    double friction_current;
    int stuck;
    /* state */
    AxisState state;
} ModelData;

/* What one internal step needs: the parameters and the exact solution over its length. */
typedef struct {
    AxisParameters parameters;
    AxisFlow flow;
} ModelStep;

#endif
