/* One FMU instance, independent of the FMI version: life cycle, variable access with validation,
 * co-simulation step, FMU state and its serialisation, and messages. fmi2Functions.c and
 * fmi3Functions.c (with fmi3Unsupported.c) translate the FMI calls into these functions; instance.c
 * implements them for the plants (over model.h), cosim/export/c/fmu/controller_instance.c for the
 * controller FMU. Status values equal fmi2Status and fmi3Status (OK 0, Warning 1, Discard 2, Error 3,
 * Fatal 4). */
#ifndef COSIM_INSTANCE_H
#define COSIM_INSTANCE_H

#include <stddef.h>

typedef enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3, STATUS_FATAL = 4 } Status;

/* The type of a variable as the FMI calls name it: REAL is fmi2Real and fmi3Float64, INTEGER fmi2Integer
 * and fmi3Int64 (Enumerations too), BOOLEAN fmi2Boolean and fmi3Boolean, INT32 fmi3Int32 (FMI 2.0 has one
 * integer type: INTEGER). */
typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN, TYPE_INT32 } VariableType;

/* Delivers one formatted message to the importer's logger. */
typedef void (*LogSink)(void *environment, const char *instance_name, Status status, const char *category,
                        const char *message);

typedef struct Instance Instance;

/* NULL (after a message through sink) when the token does not match this FMU's. */
Instance *instance_new(const char *function, const char *name, const char *token, LogSink sink, void *environment,
                       int logging_on);
void instance_free(Instance *inst);
Status instance_not_supported(Instance *inst, const char *function);

Status instance_set_debug_logging(Instance *inst, int logging_on);
Status instance_reset(Instance *inst);
/* fmi2SetupExperiment: the start time, before initialization mode. */
Status instance_setup_experiment(Instance *inst, const char *function, double start_time);
Status instance_enter_initialization(Instance *inst, const char *function, double start_time);
Status instance_exit_initialization(Instance *inst, const char *function);
Status instance_terminate(Instance *inst, const char *function);
/* The time the instance is at: the start time, then the end of the last step. */
double instance_time(const Instance *inst);

/* The value arrays of the FMI calls, whatever their element type: the FMI glue supplies how one element
 * is read or written as a double. */
typedef double (*LoadValue)(const void *values, size_t i);
typedef void (*StoreValue)(void *values, size_t i, double value);

/* Defines load_<name> and store_<name> for arrays of T. */
#define VALUE_ACCESS(T, name)                                                                                 \
    static double load_##name(const void *values, size_t i) { return (double)((const T *)values)[i]; }      \
    static void store_##name(void *values, size_t i, double v) { ((T *)values)[i] = (T)v; }

/* Set or get nvr variables of one type, stopping at the first error (NULL arrays are refused). n_values
 * is the length of values: an array variable (FMI 3.0) takes as many as it has elements (FMI 2.0: nvr). */
Status instance_set_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, const void *values, size_t n_values, LoadValue load);
Status instance_get_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, void *values, size_t n_values, StoreValue store);

Status instance_do_step(Instance *inst, const char *function, double current_time, double step);

/* FMU states (an FMU without them answers with instance_not_supported). */
Status instance_get_state(Instance *inst, const char *function, void **state);
Status instance_set_state(Instance *inst, const char *function, const void *state);
Status instance_free_state(Instance *inst, const char *function, void **state);
Status instance_serialized_size(Instance *inst, const char *function, size_t *size);
Status instance_serialize(Instance *inst, const char *function, const void *state, unsigned char *bytes, size_t size);
Status instance_deserialize(Instance *inst, const char *function, const unsigned char *bytes, size_t size,
                            void **state);

#endif
