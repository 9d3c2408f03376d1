/* The I/O boundary of the real-time example: what a WAM's bus (libbarrett's CAN pucks) gives a
 * control loop, here simulated by device.c. Replace this file's implementation by the real bus.
 *
 * Every period the loop calls, in this order:
 *     device_read   the joint positions q (encoders) and the time they were sampled [ns]
 *     device_write  the joint torques and the brake request
 * and the device applies a torque written in one period during the next one (one sample of
 * latency: the loop as built that the example's gains are designed for). The drives have their
 * own watchdog: a device that receives no command for `watchdog_periods` periods drops the
 * torque and engages the brake until the next command. */
#ifndef DEVICE_H
#define DEVICE_H

#include <stdint.h>

#include "model_plant.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    model_plant plant;                /* the simulated arm (the generated model, no joint stops) */
    double command[WAM7_NDOF];        /* written this period, applied during the next */
    double applied[WAM7_NDOF];        /* applied this period */
    double load[WAM7_NDOF];           /* an external torque on the joints [N m] */
    int brake, command_brake;         /* engaged this period / requested by this period's command */
    int64_t period, time;             /* [ns]; time: the start of the device's current period */
    int64_t last_command;             /* [ns] */
    int watchdog_periods;
    long watchdog_trips;              /* periods the drives' watchdog dropped the torque */
    long braked_periods;              /* periods with the brake engaged */
} device;

/* A device at q0 (velocity qd0), its brake engaged until the first command acts, its periods
 * starting at `now` [ns]; returns 0. */
int device_open(device *d, const double *q0, const double *qd0, int64_t period, int watchdog_periods, int64_t now);

/* The encoder positions and their sample time (now), after the physics of any whole period the loop
 * was away for (under the torque last applied, or the watchdog's brake). Returns 0, -1 if the
 * model failed. */
int device_read(device *d, int64_t now, double *q, int64_t *timestamp);

/* The torque and brake request of this period (applied during the next period). */
void device_write(device *d, int64_t now, const double *tau, int brake);

/* The simulated hardware's current period (10 substeps of model_plant under the applied torque, or
 * the joints locked by the brake), after which this period's command is the applied one. A real
 * bus does this by itself: drop the call. Returns 0, -1 if the model failed. */
int device_advance(device *d);

#ifdef __cplusplus
}
#endif

#endif /* DEVICE_H */
