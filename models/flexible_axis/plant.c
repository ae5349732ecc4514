/* Flexible axis: the model_* functions that the shared FMI glue calls (see ../src/model.h). */
#include <math.h>
#include <stdio.h>

#include "model.h"

static AxisParameters parameters(const ModelData *m) {
    AxisParameters p = {
        .motor_mass = m->motor_mass,
        .load_mass = m->load_mass,
        .stiffness = m->stiffness,
        .coupling_damping = m->coupling_damping,
        .motor_damping = m->motor_damping,
        .load_damping = m->load_damping,
        .force_constant = m->force_constant,
        .coulomb_current = m->coulomb_current,
        .static_current = m->static_current,
        .friction = m->friction,
    };
    return p;
}

int model_check(const ModelData *m, char message[MODEL_MESSAGE_SIZE]) {
    if (m->friction == FRICTION_PHYSICAL && m->static_current < m->coulomb_current) {
        snprintf(message, MODEL_MESSAGE_SIZE,
                 "static_current = %.10g must be >= coulomb_current = %.10g for friction 'physical'",
                 m->static_current, m->coulomb_current);
        return 1;
    }
    return 0;
}

void model_initialize(ModelData *m) {
    /* both masses at initial_position, at rest, the spring relaxed */
    m->state.x1 = m->initial_position;
    m->state.v1 = 0.0;
    m->state.x2 = m->initial_position;
    m->state.v2 = 0.0;
}

void model_update_outputs(ModelData *m) {
    const AxisParameters p = parameters(m);
    m->load_position = m->state.x2;
    m->load_velocity = m->state.v2;
    m->motor_position = m->state.x1;
    m->motor_velocity = m->state.v1;
    m->friction_current = axis_friction(&p, &m->state, m->motor_current, &m->stuck);
}

void model_prepare_step(const ModelData *m, double dt, ModelStep *step) {
    step->parameters = parameters(m);
    step->flow = axis_flow(&step->parameters, dt); /* the exact solution over one internal step, once */
}

void model_advance(ModelData *m, const ModelStep *step) {
    m->state = axis_advance(&step->parameters, &step->flow, m->state, m->motor_current);
}

int model_check_state(const ModelData *m, char message[MODEL_MESSAGE_SIZE]) {
    const AxisState *s = &m->state;
    if (isfinite(s->x1) && isfinite(s->v1) && isfinite(s->x2) && isfinite(s->v2)) return 0;
    snprintf(message, MODEL_MESSAGE_SIZE,
             "the state became non-finite (motor_position = %g, motor_velocity = %g, load_position = %g, "
             "load_velocity = %g)", s->x1, s->v1, s->x2, s->v2);
    return 1;
}
