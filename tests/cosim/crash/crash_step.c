/* Test only: linked into a copy of the linear motor FMU (tests/cosim/crash/build.py) with
 * -Wl,--wrap=instance_do_step, never into the shipped FMU. When the parameter mass is set to
 * CRASH_MASS, the step from t >= CRASH_TIME dereferences NULL: the FMU crashes its process; when it
 * is HANG_MASS, that step never returns (a busy loop), as an FMU stuck in a call. */
#include <stddef.h>

#include "plant_instance.h"

#define CRASH_MASS 4.321
#define HANG_MASS 4.322
#define CRASH_TIME 2.5

Status __real_instance_do_step(Instance *inst, const char *function, double current_time, double step);

Status __wrap_instance_do_step(Instance *inst, const char *function, double current_time, double step) {
    if (inst->now.data.mass == CRASH_MASS && current_time >= CRASH_TIME - 1e-9) {
        volatile int *nowhere = NULL;
        *nowhere = 1;
    }
    if (inst->now.data.mass == HANG_MASS && current_time >= CRASH_TIME - 1e-9) {
        for (volatile unsigned long spin = 0;; spin++) {
        }
    }
    return __real_instance_do_step(inst, function, current_time, step);
}
