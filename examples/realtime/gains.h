/* gains.h -- written by `python examples/realtime/design_gains.py`; do not edit.
 * The RC gains (KP, KD, Krc) and delay L [s] of examples/realtime/realtime.c for each loop rate:
 * the as-built design (wamrc.design, DesignSpec.as_built) for that rate's loop as this example
 * builds it: one sample of latency, backward-difference velocity, wc = 20 pi rad/s, L for a 1 s
 * reference period (eq. 139). */
#ifndef REALTIME_GAINS_H
#define REALTIME_GAINS_H

typedef struct {
    double rate, kp, kd, krc, delay;
} realtime_gains;

static const realtime_gains REALTIME_GAINS[] = {
    {1000.0, -7.080289e+03, -3.181689e+02, 4.137085e+04, 9.841372e-01},
    {500.0, -4.605320e+03, -1.629031e+02, 6.379225e+03, 9.841372e-01},
};

#endif /* REALTIME_GAINS_H */
