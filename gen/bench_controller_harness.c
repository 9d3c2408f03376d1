/* C side of `python -m gen.bench_controller`: times NAME_controller_step of generated/wam7
 * (clock, supervisor, law, inverse dynamics, status; every limit of the default configuration
 * on, RC on every joint) over pre-generated states near a reference, so that no limit trips,
 * one sample period apart.
 * Usage: bench_controller BATCHES CALLS -> one line per batch: ns per call. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "wam7_controller.h"

#define N WAM7_NDOF
#define STATES 1024

static double inputs[STATES][5][N];
static double delay_line[WAM7_CONTROLLER_DELAY_LINE_LENGTH(WAM7_CONTROLLER_DEFAULT_DELAY_SAMPLES)];

/* The measured loop; callgrind collects only inside it (--toggle-collect=run_steps). */
__attribute__((noinline)) double run_steps(wam7_controller *controller, long calls, int64_t *time)
{
    wam7_controller_status status;
    const int64_t period = wam7_controller_period(controller);
    double tau[N], checksum = 0.0;
    long i;
    for (i = 0; i < calls; i++) {
        double (*x)[N] = inputs[i % STATES];
        *time += period;
        wam7_controller_step(controller, *time, x[0], x[1], x[2], x[3], x[4], tau, &status);
        checksum += tau[0] + (double)status.timing;
    }
    return checksum;
}

int main(int argc, char **argv)
{
    wam7_controller controller;
    wam7_controller_config config;
    const long batches = argc > 1 ? atol(argv[1]) : 51, calls = argc > 2 ? atol(argv[2]) : 20000;
    double checksum = 0.0;
    int64_t time = 0;
    long b;
    int s, i;
    srand(1);
    wam7_controller_default_config(&config);
    for (i = 0; i < N; i++) {
        config.mode[i] = WAM7_RC;
    }
    for (s = 0; s < STATES; s++) {
        for (i = 0; i < N; i++) {
            const double centre = 0.5 * (config.position_min[i] + config.position_max[i]);
            const double half = 0.4 * (config.position_max[i] - config.position_min[i]);
            const double u = (double)rand() / RAND_MAX - 0.5;
            inputs[s][2][i] = centre + half * u;                                  /* r */
            inputs[s][0][i] = inputs[s][2][i] + 1e-4 * ((double)rand() / RAND_MAX - 0.5); /* q */
            inputs[s][1][i] = 0.5 * ((double)rand() / RAND_MAX - 0.5);            /* qd */
            inputs[s][3][i] = inputs[s][1][i];                                    /* r' */
            inputs[s][4][i] = 0.1 * ((double)rand() / RAND_MAX - 0.5);            /* r'' */
        }
    }
    if (wam7_controller_init(&controller, &config, delay_line, sizeof delay_line / sizeof *delay_line) != 0) {
        return 2;
    }
    for (b = 0; b < batches; b++) {
        struct timespec start, stop;
        clock_gettime(CLOCK_MONOTONIC, &start);
        checksum += run_steps(&controller, calls, &time);
        clock_gettime(CLOCK_MONOTONIC, &stop);
        printf("%.3f\n", ((double)(stop.tv_sec - start.tv_sec) * 1e9 + (double)(stop.tv_nsec - start.tv_nsec)) / (double)calls);
    }
    if (controller.fault != WAM7_FAULT_NONE || !isfinite(checksum)
        || controller.timing_counts[WAM7_TIMING_ON_TIME] != batches * calls - 1) {
        fprintf(stderr, "fault %d: the inputs tripped the supervisor (or a sample was not on time)\n", controller.fault);
        return 3;
    }
    return 0;
}
