/* Firmware example: the wam7 controller in a control loop's body (here: one sample).
 * At rest on the reference (q = r = 0.1 (i + 1), qd = r' = r'' = 0) the CT law gives nu = 0, so
 * the printed torque is the gravity compensation G(q). */
#include <stdio.h>

#include "wam7_controller.h"

static double delay_line[WAM7_CONTROLLER_DELAY_LINE_LENGTH(WAM7_CONTROLLER_DEFAULT_DELAY_SAMPLES)];

int main(void)
{
    wam7_controller controller;
    wam7_controller_config config;
    wam7_controller_status status;
    double q[WAM7_NDOF], qd[WAM7_NDOF], r[WAM7_NDOF], rd[WAM7_NDOF], rdd[WAM7_NDOF], tau[WAM7_NDOF];
    int i, code;
    wam7_controller_default_config(&config); /* thesis gains, the robot file's limits, every check on */
    code = wam7_controller_init(&controller, &config, delay_line, sizeof delay_line / sizeof delay_line[0]);
    if (code != WAM7_CONTROLLER_OK) {
        fprintf(stderr, "wam7_controller_init: %s\n", wam7_controller_strerror(code));
        return 1;
    }
    for (i = 0; i < WAM7_NDOF; ++i) {
        q[i] = r[i] = 0.1 * (i + 1);
        qd[i] = rd[i] = rdd[i] = 0.0;
    }
    if (wam7_controller_step(&controller, 0, q, qd, r, rd, rdd, tau, &status) != WAM7_FAULT_NONE) {
        fprintf(stderr, "fault: %s\n", wam7_controller_fault_string(status.fault));
        return 1;
    }
    for (i = 0; i < WAM7_NDOF; ++i) {
        printf("%.17g\n", tau[i]);
    }
    return 0;
}
