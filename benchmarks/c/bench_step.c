/* bench_step.c: time eompc_step on recorded inputs (benchmarks/bench_export.py writes them).
 *
 * Input file (binary, native doubles): count, then count rows of (y, y_ref, k_star). The whole
 * sequence is replayed `repeat` times from a reset; each eompc_step is timed with
 * CLOCK_MONOTONIC and kept in memory; after the last, one line per step goes to stdout: its time in
 * ns, the current it gave and the time of the machine's control that followed it (nothing is written
 * while steps are timed).
 *
 * The control: after each step, a busy wait of NULL_NS (as long as a step, no work), timed the same
 * way. Interleaved with the steps it meets the same interruptions of the machine (a hypervisor taking
 * the virtual CPU, a timer interrupt): a step whose time is far above its replays' is such an
 * interruption when the control's maximum is as high.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <time.h>

#include "eompc.h"

#define NULL_NS 500 /* the control's length: about a step's median (0.3-0.5 us on the built-in scenarios) */

static long long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

int main(int argc, char **argv) {
    FILE *in;
    double count_d, *rows, *currents;
    long long *took, *control;
    long count, k;
    int r, repeat;
    eompc_controller *ctrl;
    eompc_output out;
    if (argc != 3) {
        fprintf(stderr, "usage: bench_step INPUTS REPEAT\n");
        return 2;
    }
    repeat = atoi(argv[2]);
    in = fopen(argv[1], "rb");
    if (in == NULL || fread(&count_d, sizeof(double), 1, in) != 1) return 2;
    count = (long)count_d;
    rows = malloc((size_t)count * 3 * sizeof(double));
    if (rows == NULL || fread(rows, sizeof(double), (size_t)count * 3, in) != (size_t)count * 3) return 2;
    fclose(in);
    took = malloc((size_t)count * (size_t)repeat * sizeof(long long));
    control = malloc((size_t)count * (size_t)repeat * sizeof(long long));
    currents = malloc((size_t)count * (size_t)repeat * sizeof(double));
    if (took == NULL || control == NULL || currents == NULL) return 2;
    ctrl = eompc_create();
    if (ctrl == NULL) return 1;
    mlockall(MCL_CURRENT | MCL_FUTURE); /* as a drive would: no page fault inside a step (best effort) */
    for (r = 0; r < repeat; ++r) {
        eompc_reset(ctrl, &rows[0]);
        for (k = 0; k < count; ++k) {
            const long long t0 = now_ns();
            eompc_step(ctrl, &rows[3 * k], &rows[3 * k + 1], (int)rows[3 * k + 2], &out);
            const long long t1 = now_ns();
            long long t2 = t1;
            took[r * count + k] = t1 - t0;
            currents[r * count + k] = out.u[0];
            while (t2 - t1 < NULL_NS) t2 = now_ns();
            control[r * count + k] = t2 - t1;
        }
    }
    for (k = 0; k < count * repeat; ++k) printf("%lld %.17g %lld\n", took[k], currents[k], control[k]);
    eompc_destroy(ctrl);
    free(rows), free(took), free(control), free(currents);
    return 0;
}
