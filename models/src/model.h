/* The interface between the FMI glue (instance.c, fmi2Functions.c, fmi3*.c), written once, and
 * one plant (models/<plant>/plant.h, plant.c): the plant provides its physics, the glue the life cycle and
 * the co-simulation step (the split into internal steps). A plant provides:
 *   - plant.h: the plain-data struct ModelData, one field per model variable, named like the variable
 *     (double for Real/Float64, int for Integer/Enumeration/Boolean), plus its internal state; among them
 *     the fixed parameter `double internal_step`, the longest internal step [s];
 *   - plant.h: the struct ModelStep, what one internal step needs (the parameters, whatever is computed
 *     once per step length);
 *   - plant.c: the model_* functions below;
 *   - modelDescription.fmi2.xml / .fmi3.xml, from which the build generates model_variables.h (the
 *     table of value references, names, types, start values and ranges).
 * ModelData must hold plain data only (no pointers): FMU states are copied and serialised bytewise. */
#ifndef COSIM_MODEL_H
#define COSIM_MODEL_H

#include <stddef.h>

#include "instance.h" /* VariableType: a plant's variables are REAL, INTEGER (Enumeration too) or BOOLEAN */
#include "plant.h"

typedef enum {
    CAUSALITY_PARAMETER,
    CAUSALITY_INPUT,
    CAUSALITY_OUTPUT,
    CAUSALITY_LOCAL,
    CAUSALITY_INDEPENDENT
} Causality;

typedef enum {
    VARIABILITY_CONSTANT,
    VARIABILITY_FIXED,
    VARIABILITY_TUNABLE,
    VARIABILITY_DISCRETE,
    VARIABILITY_CONTINUOUS
} Variability;

typedef struct {
    unsigned int vr;
    const char *name;
    VariableType type;
    Causality causality;
    Variability variability;
    size_t offset;       /* of the field in ModelData (unused for the independent variable) */
    double start;
    double min, max;     /* inclusive range, -INFINITY/INFINITY when the description gives none */
} ModelVariable;

#define MODEL_MESSAGE_SIZE 256

/* Check the parameters together (each one is already inside its own range). Return 0 when they are
 * consistent, else non-zero with a one-line message naming the variables and values. */
int model_check(const ModelData *m, char message[MODEL_MESSAGE_SIZE]);

/* Set the internal state from the parameters (start of the simulation). */
void model_initialize(ModelData *m);

/* Compute the output fields from the state and the inputs. */
void model_update_outputs(ModelData *m);

/* Prepare the internal steps of dt > 0 seconds that follow, with the inputs held. */
void model_prepare_step(const ModelData *m, double dt, ModelStep *step);

/* Advance the state by one internal step. */
void model_advance(ModelData *m, const ModelStep *step);

/* Return 0 when the state is finite, else non-zero with a message naming the state's values. */
int model_check_state(const ModelData *m, char message[MODEL_MESSAGE_SIZE]);

#endif
