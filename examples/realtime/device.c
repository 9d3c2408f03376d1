/* The simulated device of device.h: the generated WAM model as the arm, stepped in whole periods
 * of its own clock, with a one-period torque latency, brakes that lock the joints and the drives'
 * heartbeat watchdog. */
#include "device.h"

#include <string.h>

#define N WAM7_NDOF
#define SUBSTEPS 10

int device_open(device *d, const double *q0, const double *qd0, int64_t period, int watchdog_periods, int64_t now)
{
    memset(d, 0, sizeof *d);
    memcpy(d->plant.q, q0, sizeof d->plant.q);
    memcpy(d->plant.qd, qd0, sizeof d->plant.qd);
    d->period = period;
    d->watchdog_periods = watchdog_periods;
    d->time = d->last_command = now;
    d->brake = 1; /* engaged until the first command takes effect */
    return 0;
}

/* The physics of the device's periods that end by `until`, under the applied torque and brake. */
static int simulate(device *d, int64_t until)
{
    int i;
    while (d->time + d->period <= until) {
        if (d->time - d->last_command > (int64_t)d->watchdog_periods * d->period) {
            d->watchdog_trips++; /* the drives' watchdog: no command for too long */
            d->brake = 1;
            memset(d->applied, 0, sizeof d->applied);
        }
        if (d->brake) { /* the brakes lock the joints */
            d->braked_periods++;
            for (i = 0; i < N; i++) {
                d->plant.qd[i] = 0.0;
            }
        } else if (model_plant_step(&d->plant, d->applied, d->load, (double)d->period * 1e-9 / SUBSTEPS, SUBSTEPS) != 0) {
            return -1;
        }
        d->time += d->period;
    }
    return 0;
}

int device_read(device *d, int64_t now, double *q, int64_t *timestamp)
{
    const int failed = simulate(d, now); /* the periods the loop was away for, under the held torque */
    memcpy(q, d->plant.q, sizeof d->plant.q);
    *timestamp = now;
    return failed;
}

void device_write(device *d, int64_t now, const double *tau, int brake)
{
    memcpy(d->command, tau, sizeof d->command);
    d->command_brake = brake;
    d->last_command = now;
}

int device_advance(device *d)
{
    if (simulate(d, d->time + d->period) != 0) {
        return -1;
    }
    memcpy(d->applied, d->command, sizeof d->applied); /* this period's command acts during the next */
    d->brake = d->command_brake;
    return 0;
}
