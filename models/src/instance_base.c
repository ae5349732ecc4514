/* The part every FMU instance shares, see instance_base.h. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance_base.h"

static const char *const MODE_NAMES[] = {"instantiated", "initialization", "step", "terminated"};
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "Int32"};
static const char *const CATEGORIES[] = {"logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                         "logStatusFatal"};

static void emit(LogSink sink, void *environment, const char *name, Status status, const char *format, va_list args) {
    char message[512];
    vsnprintf(message, sizeof message, format, args);
    if (sink) sink(environment, name ? name : "", status, CATEGORIES[status], message);
}

void instance_base_log(const InstanceBase *base, Status status, const char *format, ...) {
    if (status == STATUS_OK && !base->logging_on) return;
    va_list args;
    va_start(args, format);
    emit(base->sink, base->environment, base->name, status, format, args);
    va_end(args);
}

static void log_without_instance(LogSink sink, void *environment, const char *name, const char *format, ...) {
    va_list args;
    va_start(args, format);
    emit(sink, environment, name, STATUS_ERROR, format, args);
    va_end(args);
}

void *instance_base_new(size_t size, const char *function, const char *name, const char *token,
                        const char *expected, LogSink sink, void *environment, int logging_on) {
    if (!name || !token || strcmp(token, expected) != 0) {
        log_without_instance(sink, environment, name, "%s: instantiation token '%s' does not match this FMU's '%s'",
                             function, token ? token : "(null)", expected);
        return NULL;
    }
    InstanceBase *base = calloc(1, size);
    char *copy = malloc(strlen(name) + 1);
    if (!base || !copy) {
        free(base);
        free(copy);
        log_without_instance(sink, environment, name, "%s: out of memory", function);
        return NULL;
    }
    strcpy(copy, name);
    base->name = copy;
    base->sink = sink;
    base->environment = environment;
    base->logging_on = logging_on;
    return base;
}

void instance_base_free(void *instance) {
    InstanceBase *base = instance;
    if (!base) return;
    free(base->name);
    free(base);
}

Status instance_base_wrong_mode(const InstanceBase *base, const char *function, Mode mode, const char *expected) {
    instance_base_log(base, STATUS_ERROR, "%s: not allowed in %s mode (expected %s)", function, MODE_NAMES[mode],
                      expected);
    return STATUS_ERROR;
}

Status instance_base_terminate(const InstanceBase *base, const char *function, Mode *mode) {
    if (*mode != MODE_STEP && *mode != MODE_INITIALIZATION)
        return instance_base_wrong_mode(base, function, *mode, "step or initialization");
    *mode = MODE_TERMINATED;
    return STATUS_OK;
}

Status instance_base_not_supported(const InstanceBase *base, const char *function) {
    instance_base_log(base, STATUS_ERROR, "%s: not supported by this co-simulation FMU", function);
    return STATUS_ERROR;
}

/* struct Instance begins with its InstanceBase (instance_base.h): a pointer to one points to the other. */
Status instance_set_debug_logging(Instance *inst, int logging_on) {
    ((InstanceBase *)inst)->logging_on = logging_on;
    return STATUS_OK;
}

Status instance_not_supported(Instance *inst, const char *function) {
    return instance_base_not_supported((const InstanceBase *)inst, function);
}

Status instance_base_check_variable(const InstanceBase *base, const char *function, unsigned int vr,
                                    const char *name, VariableType type, VariableType asked) {
    if (!name) {
        instance_base_log(base, STATUS_ERROR, "%s: unknown value reference %u", function, vr);
        return STATUS_ERROR;
    }
    if (type != asked) {
        instance_base_log(base, STATUS_ERROR, "%s: variable '%s' (value reference %u) is of type %s, not %s",
                          function, name, vr, TYPE_NAMES[type], TYPE_NAMES[asked]);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

Status instance_base_no_such_type(const InstanceBase *base, const char *function, size_t nvr) {
    if (nvr == 0) return STATUS_OK;
    instance_base_log(base, STATUS_ERROR, "%s (this FMU has no variables of this type): not supported by this "
                      "co-simulation FMU", function);
    return STATUS_ERROR;
}
