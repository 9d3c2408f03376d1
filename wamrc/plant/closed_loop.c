/* The sampled closed loop of the experiments (thesis section 5.5; wamrc.experiments.runner) in
 * one C call: for every controller sample k
 *   sense:    q_m = quantised q + noise, qd_m = true qd or the filtered finite difference of q_m,
 *             + noise (the arithmetic is written out in wamrc/plant/closed_loop.py's docstring);
 *   control:  tau_c[k] = the shipped controller's step (generated/NAME/NAME_controller.c: the
 *             CT / RC law per joint and tau_c = M^(q) nu + V^(q, qd) + G^(q), eq. 27, through the
 *             generated inverse dynamics, its saturation and anti-windup), unless the sample is
 *             missed (then tau_c[k] = tau_c[k-1] and the controller does not advance: its clock
 *             is the count of its calls, so it does not see the gap, as the Python engine's
 *             controllers do not; the firmware's own handling of a skipped sample, which fills
 *             the RC memory, is tested in tests/firmware/controller);
 *   actuate:  apply tau_c[k - delay] (0 before the first command) for plant_steps[k] MuJoCo steps
 *             (zero-order hold; friction, eq. 169, is added by the passive callback inside every
 *             step, eq. 171), by the plant's own stepping (plant_step.c, as Plant.step).
 * The controller is reached through the function pointer `controller_step` on the caller's
 * controller state (wamrc.control.firmware loads it), MuJoCo through `plant_step` with `step`
 * (mj_step of the libmujoco the Python bindings loaded) and `timer` (its mjcb_time), so this
 * file needs only the MuJoCo headers. A
 * single-precision controller (`single` set) gets its inputs rounded to float and its torque
 * widened back. With no imperfection the loop is the thesis' loop, and it is the Python
 * engine's loop operation for operation in every case (tests/test_case2.py, tests/test_runner.py). */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#define WAMRC_MAX_DOF 32

/* NAME_controller_step with the controller, real and status types erased */
typedef int (*wamrc_controller_step)(void *controller, int64_t time, const void *q, const void *qd, const void *r,
                                     const void *rd, const void *rdd, void *tau, void *status);
typedef void (*wamrc_mj_step)(const mjModel *m, mjData *d);
typedef void (*wamrc_plant_step)(mjModel *m, mjData *d, int nstep, wamrc_mj_step step, mjfTime *timer);

typedef struct {
    int ndof, nticks;
    const int *plant_steps;       /* nticks: MuJoCo steps after sample k */
    const double *r, *rd, *rdd;   /* reference, nticks x ndof */
    wamrc_controller_step controller_step;
    void *controller;             /* the initialised NAME_controller ... */
    int64_t controller_period;    /* ... its period [ns] (NAME_controller_period) */
    int64_t controller_calls;     /* steps so far: the controller's clock is controller_calls x period */
    void *status;                 /* a NAME_controller_status ... */
    const void *status_nu;        /* ... and its nu member */
    int single;                   /* 1: the controller's reals are float */
    wamrc_plant_step plant_step;  /* plant_step.c's wamrc_plant_step ... */
    wamrc_mj_step step;           /* ... and its mj_step and mjcb_time */
    mjfTime *timer;
    /* sensing and actuation */
    const double *resolution;     /* ndof: encoder step [rad]; 0: no quantisation */
    const double *position_noise; /* nticks x ndof, added to q_m */
    const double *velocity_noise; /* nticks x ndof, added to qd_m */
    int estimate_velocity;        /* 1: qd_m from the filtered finite difference of q_m */
    double velocity_filter;       /* a of v += a (dq / Ts - v) */
    double sample_time;           /* Ts of the finite difference */
    const unsigned char *missed;  /* nticks: 1 where the controller does not run */
    int actuator_delay;           /* samples between a command and its application */
    /* outputs, nticks x ndof (fault: nticks) */
    double *q, *qd, *q_measured, *qd_measured, *nu, *tau, *tau_applied;
    int *fault;
} wamrc_loop;

/* q_m, qd_m of sample k; v: the velocity estimator's state (v[k-1] in, v[k] out) */
static void sense(const wamrc_loop *loop, const mjData *d, int k, double *v)
{
    double *q_m = loop->q_measured, *qd_m = loop->qd_measured;
    const int n = loop->ndof;
    const size_t at = (size_t)k * (size_t)n;
    int j;
    for (j = 0; j < n; j++) {
        double position = d->qpos[j];
        if (loop->resolution[j] > 0.0) {
            position = loop->resolution[j] * floor(position / loop->resolution[j] + 0.5);
        }
        q_m[at + j] = position + loop->position_noise[at + j];
    }
    for (j = 0; j < n; j++) {
        double velocity = d->qvel[j];
        if (loop->estimate_velocity) {
            if (k > 0) {
                const double difference = (q_m[at + j] - q_m[at - (size_t)n + j]) / loop->sample_time;
                v[j] = v[j] + loop->velocity_filter * (difference - v[j]);
            } else {
                v[j] = velocity;
            }
            velocity = v[j];
        }
        qd_m[at + j] = velocity + loop->velocity_noise[at + j];
    }
}

static int control(wamrc_loop *loop, int k)
{
    const int n = loop->ndof;
    const size_t at = (size_t)k * (size_t)n;
    const int64_t time = loop->controller_calls++ * loop->controller_period;
    int j, fault;
    if (!loop->single) {
        fault = loop->controller_step(loop->controller, time, loop->q_measured + at, loop->qd_measured + at,
                                      loop->r + at, loop->rd + at, loop->rdd + at, loop->tau + at, loop->status);
        memcpy(loop->nu + at, loop->status_nu, (size_t)n * sizeof(double));
        return fault;
    } else {
        float in[5][WAMRC_MAX_DOF], out[WAMRC_MAX_DOF];
        const float *nu = (const float *)loop->status_nu;
        for (j = 0; j < n; j++) {
            in[0][j] = (float)loop->q_measured[at + j];
            in[1][j] = (float)loop->qd_measured[at + j];
            in[2][j] = (float)loop->r[at + j];
            in[3][j] = (float)loop->rd[at + j];
            in[4][j] = (float)loop->rdd[at + j];
        }
        fault = loop->controller_step(loop->controller, time, in[0], in[1], in[2], in[3], in[4], out, loop->status);
        for (j = 0; j < n; j++) {
            loop->tau[at + j] = (double)out[j];
            loop->nu[at + j] = (double)nu[j];
        }
        return fault;
    }
}

/* Returns 0, -1 if ndof is out of range, or k + 1 if MuJoCo flagged bad accelerations (and
 * reset the state) after sample k. */
int wamrc_closed_loop(mjModel *m, mjData *d, wamrc_loop *loop)
{
    const int n = loop->ndof;
    const size_t row = (size_t)n * sizeof(double);
    double v[WAMRC_MAX_DOF];
    int k, j;
    if (n < 1 || n > WAMRC_MAX_DOF) {
        return -1;
    }
    for (k = 0; k < loop->nticks; k++) {
        const size_t at = (size_t)k * (size_t)n;
        const double *applied;
        memcpy(loop->q + at, d->qpos, row);
        memcpy(loop->qd + at, d->qvel, row);
        sense(loop, d, k, v);
        if (!loop->missed[k]) {
            loop->fault[k] = control(loop, k);
        } else if (k > 0) {
            memcpy(loop->tau + at, loop->tau + at - n, row);
            memcpy(loop->nu + at, loop->nu + at - n, row);
            loop->fault[k] = loop->fault[k - 1];
        } else {
            memset(loop->tau, 0, row);
            memset(loop->nu, 0, row);
            loop->fault[k] = 0;
        }
        applied = k >= loop->actuator_delay ? loop->tau + at - (size_t)loop->actuator_delay * (size_t)n : NULL;
        for (j = 0; j < n; j++) {
            loop->tau_applied[at + j] = applied != NULL ? applied[j] : 0.0;
            d->qfrc_applied[j] = loop->tau_applied[at + j];
        }
        loop->plant_step(m, d, loop->plant_steps[k], loop->step, loop->timer);
        if (d->warning[mjWARN_BADQACC].number > 0) {
            return k + 1;
        }
    }
    return 0;
}
