/* The plants' instance (instance.c implements instance.h over model.h): what an FMU state holds and the
 * instance around it. Included by instance.c, and by tests that look inside a plant's instance. */
#ifndef COSIM_PLANT_INSTANCE_H
#define COSIM_PLANT_INSTANCE_H

#include "instance_base.h"
#include "model.h"

/* Everything that an FMU state holds: plain data, copied and serialised bytewise. */
typedef struct {
    Mode mode;
    double time;
    ModelData data;
} Snapshot;

struct Instance {
    InstanceBase base; /* first: the name and the logger */
    Snapshot now;
};

#endif
