#include <math.h>
/* Times one RHS evaluation in C (no Python in the loop): phsym's generated templated RHS and
 * the hand-written one, on the same ring, state and parameters, in alternating batches (both
 * see the same machine load); the best batch of each. Prints JSON. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "formation_24.h"

#define ROUNDS 60

void hw_rhs(long N, long M, const int *head, const int *tail, const double *x, const double *pp,
            double *xdot, double *work);

/* CPU time of this process: time while descheduled by other processes on a shared machine is
 * not counted */
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    long N = argc > 1 ? atol(argv[1]) : 3000, M = N, n = 9 * N, i, r, k, reps;
    int *head = malloc(M * sizeof(int)), *tail = malloc(M * sizeof(int));
    double *x = malloc(n * sizeof(double)), *f1 = malloc(n * sizeof(double)), *f2 = malloc(n * sizeof(double));
    double p[16] = {9.69e-5, 0.06, 2.0, 0.2, 1.0, 1.0, 0.1, 3.0, 3.0, 1.0, 1.0, 2.0, 2.0, 0.167, 1.5707963267948966, 0.2};
    void *work = malloc(formation_24_work_size(N, M));
    double *hw = malloc(4 * N * sizeof(double)), t0, tg, th, err = 0.0;
    for (i = 0; i < M; ++i) {
        tail[i] = (int)i;
        head[i] = (int)((i + 1) % N);
    }
    for (i = 0; i < n; ++i) x[i] = 0.1 * ((double)((i * 7919) % 1000) / 1000.0 - 0.5);
    reps = 5e6 / (n + 1) + 3; /* a batch: a few ms; the best of ROUNDS alternating batches each */
    formation_24_rhs(N, M, head, tail, NULL, NULL, x, p, f1, work);
    hw_rhs(N, M, head, tail, x, p, f2, hw);
    for (i = 0; i < n; ++i) err = fabs(f1[i] - f2[i]) > err ? fabs(f1[i] - f2[i]) : err;
    tg = th = INFINITY;
    for (k = 0; k < ROUNDS; ++k) {
        t0 = now();
        for (r = 0; r < reps; ++r) formation_24_rhs(N, M, head, tail, NULL, NULL, x, p, f1, work);
        t0 = (now() - t0) / reps;
        tg = t0 < tg ? t0 : tg;
        t0 = now();
        for (r = 0; r < reps; ++r) hw_rhs(N, M, head, tail, x, p, f2, hw);
        t0 = (now() - t0) / reps;
        th = t0 < th ? t0 : th;
    }
    printf("{\"N\": %ld, \"phsym_ns_per_robot\": %.3f, \"handwritten_ns_per_robot\": %.3f, \"max_abs_diff\": %.3e}\n",
           N, 1e9 * tg / N, 1e9 * th / N, err);
    return 0;
}
