/* The controller FMU's FMI 3.0 instance around the version-independent one (controller_instance.h):
 * what fmi3_controller.c and the plants' models/src/fmi3Unsupported.c (reused as is) share. */
#ifndef CTRL_FMI3_INSTANCE_H
#define CTRL_FMI3_INSTANCE_H

#include "fmi3Functions.h"
#include "instance.h"

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment environment;
} Fmi3Sink;

typedef struct {
    CtrlInstance *inst;
    Fmi3Sink sink;
} Fmi3Instance;

/* The log sink of controller_instance.c for FMI 3.0: environment is the Fmi3Sink. */
void fmi3_sink(void *environment, const char *name, Status status, const char *category, const char *message);

#define INSTANCE(c) (((Fmi3Instance *)(c))->inst)
#define CHECK(c) do { if (!(c)) return fmi3Error; } while (0)
#define NOT_SUPPORTED(c, name) do { CHECK(c); return (fmi3Status)instance_not_supported(INSTANCE(c), name); } while (0)

#endif
