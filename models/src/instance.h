/* One FMU instance, independent of the FMI version: life cycle, variable access with validation,
 * co-simulation step, FMU state and its serialisation, and messages. fmi2Functions.c and
 * fmi3Functions.c (with fmi3Unsupported.c) translate the FMI calls into these functions. Status
 * values equal fmi2Status and fmi3Status (OK 0, Warning 1, Discard 2, Error 3, Fatal 4). */
#ifndef COSIM_INSTANCE_H
#define COSIM_INSTANCE_H

#include <stddef.h>

#include "model.h"

typedef enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3, STATUS_FATAL = 4 } Status;

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED } Mode;

/* Delivers one formatted message to the importer's logger. */
typedef void (*LogSink)(void *environment, const char *instance_name, Status status, const char *category,
                        const char *message);

/* Everything that an FMU state holds: plain data, copied and serialised bytewise. */
typedef struct {
    Mode mode;
    double time;
    ModelData data;
} Snapshot;

typedef struct {
    Snapshot now;
    char *name;
    int logging_on;
    LogSink sink;
    void *environment;
} Instance;

/* NULL (after a message through sink) when the token does not match this FMU's. */
Instance *instance_new(const char *function, const char *name, const char *token, LogSink sink, void *environment,
                       int logging_on);
void instance_free(Instance *inst);
void instance_log(const Instance *inst, Status status, const char *format, ...);

Status instance_set_debug_logging(Instance *inst, int logging_on);
Status instance_reset(Instance *inst);
Status instance_enter_initialization(Instance *inst, const char *function, double start_time);
Status instance_exit_initialization(Instance *inst, const char *function);
Status instance_terminate(Instance *inst, const char *function);

/* Values travel as double whatever their type; vr is checked against the variable table. */
Status instance_set(Instance *inst, const char *function, unsigned int vr, VariableType type, double value);
Status instance_prepare_get(Instance *inst, const char *function);
Status instance_get(Instance *inst, const char *function, unsigned int vr, VariableType type, double *value);
Status instance_check_count(Instance *inst, const char *function, size_t n_refs, size_t n_values);

/* The value arrays of the FMI calls, whatever their element type: the FMI glue supplies how one element
 * is read or written as a double. */
typedef double (*LoadValue)(const void *values, size_t i);
typedef void (*StoreValue)(void *values, size_t i, double value);

/* Defines load_<name> and store_<name> for arrays of T. */
#define VALUE_ACCESS(T, name)                                                                                 \
    static double load_##name(const void *values, size_t i) { return (double)((const T *)values)[i]; }      \
    static void store_##name(void *values, size_t i, double v) { ((T *)values)[i] = (T)v; }

/* Set or get nvr variables of one type, stopping at the first error (NULL arrays are refused). */
Status instance_set_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, const void *values, LoadValue load);
Status instance_get_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, void *values, StoreValue store);

Status instance_do_step(Instance *inst, const char *function, double current_time, double step);

Status instance_get_state(Instance *inst, const char *function, void **state);
Status instance_set_state(Instance *inst, const char *function, const void *state);
Status instance_free_state(Instance *inst, const char *function, void **state);
size_t instance_serialized_size(void);
Status instance_serialize(Instance *inst, const char *function, const void *state, unsigned char *bytes, size_t size);
Status instance_deserialize(Instance *inst, const char *function, const unsigned char *bytes, size_t size,
                            void **state);

Status instance_not_supported(Instance *inst, const char *function);

#endif
