/* What fmi3Functions.c and fmi3Unsupported.c share: the FMI 3.0 instance around the version-independent
 * one, its log sink, and the checks that open every call. */
#ifndef COSIM_FMI3_INSTANCE_H
#define COSIM_FMI3_INSTANCE_H

#include "fmi3Functions.h"
#include "instance.h"

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment environment;
} Fmi3Sink;

typedef struct {
    Instance *inst;
    Fmi3Sink sink;
} Fmi3Instance;

/* The LogSink of instance.c for FMI 3.0: environment is the Fmi3Sink. */
void fmi3_sink(void *environment, const char *name, Status status, const char *category, const char *message);

#define INSTANCE(c) (((Fmi3Instance *)(c))->inst)
#define CHECK(c) do { if (!(c)) return fmi3Error; } while (0)
#define NOT_SUPPORTED(c, name) do { CHECK(c); return (fmi3Status)instance_not_supported(INSTANCE(c), name); } while (0)

#endif
