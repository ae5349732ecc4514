/* Linear motor: the model_* functions that the shared FMI glue calls (see ../src/model.h). */
#include <math.h>
#include <stdio.h>

#include "model.h"

static MotorParameters parameters(const ModelData *m) {
    MotorParameters p = {
        .mass = m->mass,
        .damping = m->damping,
        .force_constant = m->force_constant,
        .coulomb_current = m->coulomb_current,
        .static_current = m->static_current,
        .cogging_scale = m->cogging_scale,
        .cogging_period = m->cogging_period,
        .direction_hysteresis = m->direction_hysteresis,
        .friction_model = m->friction_model,
    };
    return p;
}

int model_check(const ModelData *m, char message[MODEL_MESSAGE_SIZE]) {
    if (m->friction_model == FRICTION_PHYSICAL && m->static_current < m->coulomb_current) {
        snprintf(message, MODEL_MESSAGE_SIZE,
                 "static_current = %.10g must be >= coulomb_current = %.10g for friction_model 'physical'",
                 m->static_current, m->coulomb_current);
        return 1;
    }
    return 0;
}

void model_initialize(ModelData *m) {
    m->state.x = m->initial_position;
    m->state.v = 0.0;
    m->state.dir = 1;
    m->state.x_ext = m->initial_position;
}

void model_update_outputs(ModelData *m) {
    const MotorParameters p = parameters(m);
    m->position = m->state.x;
    m->velocity = m->state.v;
    m->cogging = motor_cogging(&p, m->state.x);
    m->disturbance = motor_disturbance(&p, &m->state, m->u, &m->stuck);
}

void model_prepare_step(const ModelData *m, double dt, ModelStep *step) {
    step->parameters = parameters(m);
    step->dt = dt;
}

void model_advance(ModelData *m, const ModelStep *step) {
    m->state = motor_advance(&step->parameters, m->state, m->u, step->dt);
}

int model_check_state(const ModelData *m, char message[MODEL_MESSAGE_SIZE]) {
    const MotorState *s = &m->state;
    if (isfinite(s->x) && isfinite(s->v)) return 0;
    snprintf(message, MODEL_MESSAGE_SIZE, "the state became non-finite (position = %g, velocity = %g)", s->x, s->v);
    return 1;
}
