/* bench_step.c: time eompc_step on recorded inputs (benchmarks/bench_export.py writes them).
 *
 * Input file (binary, native doubles): count, then count rows of (y, y_ref, k_star). The whole
 * sequence is replayed `repeat` times from a reset; each eompc_step is timed with
 * CLOCK_MONOTONIC and kept in memory; after the last, one line per step goes to stdout: its time in
 * ns and the current it gave (nothing is written while steps are timed).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <time.h>

#include "eompc.h"

static long long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

int main(int argc, char **argv) {
    FILE *in;
    double count_d, *rows, *currents;
    long long *took;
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
    currents = malloc((size_t)count * (size_t)repeat * sizeof(double));
    if (took == NULL || currents == NULL) return 2;
    ctrl = eompc_create();
    if (ctrl == NULL) return 1;
    mlockall(MCL_CURRENT | MCL_FUTURE); /* as a drive would: no page fault inside a step (best effort) */
    for (r = 0; r < repeat; ++r) {
        eompc_reset(ctrl, &rows[0]);
        for (k = 0; k < count; ++k) {
            const long long t0 = now_ns();
            eompc_step(ctrl, &rows[3 * k], &rows[3 * k + 1], (int)rows[3 * k + 2], &out);
            took[r * count + k] = now_ns() - t0;
            currents[r * count + k] = out.u[0];
        }
    }
    for (k = 0; k < count * repeat; ++k) printf("%lld %.17g\n", took[k], currents[k]);
    eompc_destroy(ctrl);
    free(rows), free(took), free(currents);
    return 0;
}
