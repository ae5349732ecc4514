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

int model_do_step(ModelData *m, double h, char message[MODEL_MESSAGE_SIZE]) {
    const AxisParameters p = parameters(m);
    /* n equal internal steps of at most internal_step that end exactly at h */
    double n = ceil(h / m->internal_step * (1.0 - 1e-12));
    if (n < 1.0) n = 1.0;
    if (n > 1e9) {
        snprintf(message, MODEL_MESSAGE_SIZE,
                 "communicationStepSize = %.17g needs %.3g internal steps of internal_step = %.17g (limit 1e9)",
                 h, n, m->internal_step);
        return 1;
    }
    const AxisFlow flow = axis_flow(&p, h / n); /* the exact solution over one internal step, once */
    AxisState s = m->state;
    for (long k = 0; k < (long)n; k++) s = axis_advance(&p, &flow, s, m->motor_current);
    if (!isfinite(s.x1) || !isfinite(s.v1) || !isfinite(s.x2) || !isfinite(s.v2)) {
        snprintf(message, MODEL_MESSAGE_SIZE,
                 "the state became non-finite (motor_position = %g, motor_velocity = %g, load_position = %g, "
                 "load_velocity = %g)", s.x1, s.v1, s.x2, s.v2);
        return 1;
    }
    m->state = s;
    return 0;
}
