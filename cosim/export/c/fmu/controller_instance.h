/* One instance of the controller FMU, independent of the FMI version: life cycle, variable access
 * with validation, the sampling of the controller step (eompc.h) in initialization mode and doStep,
 * and messages. fmi2_controller.c and fmi3_controller.c translate the FMI calls into these functions.
 * Status values equal fmi2Status and fmi3Status (OK 0, Warning 1, Discard 2, Error 3, Fatal 4).
 *
 * Sampling: sample k (t_k = k dt) is computed once, at the first moment y_k is known: in initialization
 * mode for the start time (recomputed from the reset state whenever an input changed, committed at
 * exitInitializationMode), else at the start of a doStep whose currentCommunicationPoint +
 * sample_offset is on the grid (within CTRL_GRID_TOLERANCE s of k dt). Outputs hold in between. A
 * step size that is not dt / n (n = 1, 2, ...), or a step that would pass a sample without starting
 * on it, is an error. target and motion_time are taken when move_request changes (a new request):
 * K* = round(motion_time / dt) at that sample, one less each sample after, never below 0. */
#ifndef CTRL_INSTANCE_H
#define CTRL_INSTANCE_H

#include <stddef.h>

typedef enum { CTRL_OK = 0, CTRL_WARNING = 1, CTRL_DISCARD = 2, CTRL_ERROR = 3, CTRL_FATAL = 4 } CtrlStatus;

typedef enum { CTRL_REAL, CTRL_INTEGER } CtrlType;

#define CTRL_GRID_TOLERANCE 1e-9 /* s: how close a communication point must be to k dt */

/* Delivers one formatted message to the importer's logger. */
typedef void (*CtrlLogSink)(void *environment, const char *instance_name, CtrlStatus status, const char *category,
                            const char *message);

typedef struct CtrlInstance CtrlInstance;

/* The value arrays of the FMI calls, whatever their element type, read and written as doubles. */
typedef double (*CtrlLoad)(const void *values, size_t i);
typedef void (*CtrlStore)(void *values, size_t i, double value);

#define CTRL_VALUE_ACCESS(T, name)                                                                          \
    static double load_##name(const void *values, size_t i) { return (double)((const T *)values)[i]; }    \
    static void store_##name(void *values, size_t i, double v) { ((T *)values)[i] = (T)v; }

/* NULL (after a message through sink) when the token does not match or memory is short. */
CtrlInstance *ctrl_new(const char *function, const char *name, const char *token, CtrlLogSink sink,
                       void *environment, int logging_on);
void ctrl_free(CtrlInstance *inst);
void ctrl_log(const CtrlInstance *inst, CtrlStatus status, const char *format, ...);

CtrlStatus ctrl_set_debug_logging(CtrlInstance *inst, int logging_on);
CtrlStatus ctrl_reset(CtrlInstance *inst);
CtrlStatus ctrl_setup(CtrlInstance *inst, const char *function, double start_time);
CtrlStatus ctrl_enter_initialization(CtrlInstance *inst, const char *function, double start_time);
CtrlStatus ctrl_exit_initialization(CtrlInstance *inst, const char *function);
CtrlStatus ctrl_terminate(CtrlInstance *inst, const char *function);
double ctrl_time(const CtrlInstance *inst);

/* nvr variables of `type` (an array variable of FMI 3.0 takes as many values as it has elements);
 * n_values is the length of `values` (FMI 3.0), or (size_t)-1 when the call does not give it (FMI 2.0). */
CtrlStatus ctrl_set_values(CtrlInstance *inst, const char *function, CtrlType type, const unsigned int vr[],
                           size_t nvr, const void *values, size_t n_values, CtrlLoad load);
CtrlStatus ctrl_get_values(CtrlInstance *inst, const char *function, CtrlType type, const unsigned int vr[],
                           size_t nvr, void *values, size_t n_values, CtrlStore store);

CtrlStatus ctrl_do_step(CtrlInstance *inst, const char *function, double current_time, double step);

CtrlStatus ctrl_not_supported(CtrlInstance *inst, const char *function);

#endif
