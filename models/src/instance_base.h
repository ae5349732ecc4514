/* What every implementation of instance.h shares (the plants' instance.c and the controller FMU's
 * controller_instance.c): the instance's name and the importer's logger, instantiation with the token
 * check and freeing, the life-cycle modes and the messages of a call made in the wrong mode. */
#ifndef COSIM_INSTANCE_BASE_H
#define COSIM_INSTANCE_BASE_H

#include <stddef.h>

#include "instance.h"

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED } Mode;

/* The first member of every struct Instance: instance_base.c implements instance_set_debug_logging and
 * instance_not_supported of instance.h for every FMU through it. */
typedef struct {
    char *name;
    int logging_on;
    LogSink sink;
    void *environment;
} InstanceBase;

/* A zeroed instance of `size` bytes (its first member an InstanceBase) for `name`; NULL after a message
 * through sink when token is not `expected` or memory is short. */
void *instance_base_new(size_t size, const char *function, const char *name, const char *token,
                        const char *expected, LogSink sink, void *environment, int logging_on);
/* Frees the name and the instance made by instance_base_new (NULL: nothing). */
void instance_base_free(void *instance);

/* A message at `status` (STATUS_OK ones only when logging is on). */
void instance_base_log(const InstanceBase *base, Status status, const char *format, ...);

/* STATUS_ERROR after "function: not allowed in <mode> mode (expected <expected>)". */
Status instance_base_wrong_mode(const InstanceBase *base, const char *function, Mode mode, const char *expected);
/* Terminated from step or initialization mode, else the error of instance_base_wrong_mode. */
Status instance_base_terminate(const InstanceBase *base, const char *function, Mode *mode);
/* STATUS_ERROR after "function: not supported by this co-simulation FMU". */
Status instance_base_not_supported(const InstanceBase *base, const char *function);
/* STATUS_OK when the variable of value reference vr exists (name not NULL) and is of the type asked for,
 * else STATUS_ERROR after a message naming vr (and the types). */
Status instance_base_check_variable(const InstanceBase *base, const char *function, unsigned int vr,
                                    const char *name, VariableType type, VariableType asked);
/* What a get or set of a type the FMU has no variables of returns: OK for none, else an error. */
Status instance_base_no_such_type(const InstanceBase *base, const char *function, size_t nvr);

#endif
