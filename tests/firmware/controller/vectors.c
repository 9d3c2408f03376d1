/* Test vectors for cross-CPU comparison (tests/test_controller_c.py): the generated dynamics at
 * pseudo-random states and a 3 s closed loop of the controller (RC on joint 2, the defaults but
 * for velocity_max and tracking_max, unlimited) on the simulated arm, every number printed
 * exactly (C99 %a). The states come from an integer generator, so they are the same bits on every
 * CPU. */
#include <math.h>
#include <stdio.h>

#include "model_plant.h"
#include "wam7_controller.h"

#define N WAM7_NDOF
#define PI 3.14159265358979323846

static unsigned long long state = 88172645463325252ULL;

/* xorshift64 -> uniform in [-1, 1) with 53 random bits */
static double uniform(void)
{
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return (double)(state >> 11) / 4503599627370496.0 - 1.0;
}

static void print(const char *tag, const double *x, int count)
{
    int i;
    printf("%s", tag);
    for (i = 0; i < count; i++) {
        printf(" %a", x[i]);
    }
    printf("\n");
}

int main(void)
{
    static double delay_line[WAM7_CONTROLLER_DELAY_LINE_LENGTH(WAM7_CONTROLLER_DEFAULT_DELAY_SAMPLES)];
    double q[N], qd[N], qdd[N], tau[N], m[N * N], g[N], r[N], rd[N], rdd[N];
    wam7_controller controller;
    wam7_controller_config config;
    wam7_controller_status status;
    model_plant plant;
    int k, i;
    for (k = 0; k < 200; k++) {
        for (i = 0; i < N; i++) {
            q[i] = PI * uniform();
            qd[i] = PI * uniform();
            qdd[i] = PI * uniform();
        }
        wam7_inverse_dynamics(q, qd, qdd, tau);
        wam7_mass_matrix(q, m);
        wam7_gravity(q, g);
        print("tau", tau, N);
        print("M", m, N * N);
        print("G", g, N);
    }
    wam7_controller_default_config(&config);
    config.mode[1] = WAM7_RC;
    for (i = 0; i < N; i++) { /* the reference below runs at up to 1.26 rad/s and starts 0.2 rad away */
        config.velocity_max[i] = config.tracking_max[i] = WAM7_UNLIMITED;
    }
    if (wam7_controller_init(&controller, &config, delay_line, sizeof delay_line / sizeof *delay_line) != 0) {
        return 1;
    }
    for (i = 0; i < N; i++) {
        plant.q[i] = 0.3;
        plant.qd[i] = 0.0;
    }
    for (k = 0; k < 3000; k++) {
        const double t = 1e-3 * (double)k;
        for (i = 0; i < N; i++) {
            r[i] = 0.3 + 0.2 * sin(2.0 * PI * t + (double)i);
            rd[i] = 0.4 * PI * cos(2.0 * PI * t + (double)i);
            rdd[i] = -0.8 * PI * PI * sin(2.0 * PI * t + (double)i);
        }
        wam7_controller_step(&controller, (int64_t)k * wam7_controller_period(&controller), plant.q, plant.qd, r, rd, rdd,
                             tau, &status);
        print("step", tau, N);
        model_plant_step(&plant, tau, NULL, 1e-4, 10);
    }
    return 0;
}
