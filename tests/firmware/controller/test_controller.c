/* C tests of the generated controller (generated/wam7/wam7_controller.{h,c}, or the float build:
 * under_test.h) against the simulated WAM of examples/realtime/model_plant.c. Built and run by
 * tests/test_controller_c.py with gcc and clang under the strict flags, under
 * -fsanitize=address,undefined, for AArch64 under qemu, and against the float build.
 * Prints one line per failed check, the measured numbers, and a closing "N passed, M failed". */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_plant.h"
#include "under_test.h"

#define N K(NDOF)
#define TS 1e-3
#define PERIOD 1000000LL /* Ts in ns */
#define PLANT_SUBSTEPS 10
#define PI 3.14159265358979323846
#define THESIS_AMPLITUDE 0.3 /* the thesis' trajectory A: 1.885 rad/s, beyond the WAM's 1.0472 on joint 2 */
#define SAFE_AMPLITUDE 0.15  /* 0.942 rad/s: within every default limit */

static int passed, failed;

static void check(int condition, const char *what, int line)
{
    if (condition) {
        passed++;
    } else {
        failed++;
        printf("FAILED line %d: %s\n", line, what);
    }
}
#define CHECK(condition) check((condition), #condition, __LINE__)

static real delay_line[K(CONTROLLER_DELAY_LINE_LENGTH)(K(CONTROLLER_DEFAULT_DELAY_SAMPLES))];
static real other_delay_line[K(CONTROLLER_DELAY_LINE_LENGTH)(K(CONTROLLER_DEFAULT_DELAY_SAMPLES))];
static const real pose[7] = {0.0f, 0.75f, 0.0f, 1.5f, 0.0f, 0.9f, 0.0f};

/* Joint 2 oscillates `amplitude` rad about 0.75 rad, period 1 s; the other joints hold the pose. */
static void reference(double t, double amplitude, real *r, real *rd, real *rdd)
{
    const double w = 2.0 * PI;
    int i;
    for (i = 0; i < N; i++) {
        r[i] = pose[i];
        rd[i] = rdd[i] = 0.0f;
    }
    r[1] = (real)(0.75 + amplitude * sin(w * t));
    rd[1] = (real)(amplitude * w * cos(w * t));
    rdd[1] = (real)(-amplitude * w * w * sin(w * t));
}

/* The defaults (every check on) with RC on joint 2. */
static config_t safe_config(void)
{
    config_t config;
    CTL(default_config)(&config);
    config.mode[1] = K(RC);
    return config;
}

/* The thesis' loop: every supervisor limit and the saturation explicitly unlimited. */
static config_t thesis_config(void)
{
    config_t config = safe_config();
    int i;
    for (i = 0; i < N; i++) {
        config.effort[i] = config.velocity_max[i] = config.tracking_max[i] = K(UNLIMITED);
        config.position_min[i] = -K(UNLIMITED);
        config.position_max[i] = K(UNLIMITED);
        config.reference_margin[i] = 0.0f;
    }
    return config;
}

static int start(controller_t *controller, const config_t *config, real *line)
{
    return CTL(init)(controller, config, line, sizeof delay_line / sizeof *delay_line);
}

static void at_rest(real *q, real *qd, real *r, real *rd, real *rdd)
{
    int i;
    for (i = 0; i < N; i++) {
        q[i] = r[i] = pose[i];
        qd[i] = rd[i] = rdd[i] = 0.0f;
    }
}

static void test_init_validates_every_argument(void)
{
    controller_t controller;
    config_t good, bad;
    int i, code;
    CTL(default_config)(&good);
    CHECK(start(&controller, &good, delay_line) == K(CONTROLLER_OK));
    CHECK(CTL(period)(&controller) == PERIOD);
    CHECK(CTL(init)(NULL, &good, delay_line, 1) == K(CONTROLLER_ENULL));
    CHECK(CTL(init)(&controller, NULL, delay_line, 1) == K(CONTROLLER_ENULL));
    CHECK(CTL(init)(&controller, &good, NULL, 1) == K(CONTROLLER_ENULL));
    CHECK(CTL(init)(&controller, &good, delay_line, 984 * N - 1) == K(CONTROLLER_EDELAY_LINE));
    CHECK(CTL(delay_samples)(1e-3f, 0.984f) == 984);
    CHECK(CTL(delay_samples)(1e-3f, 0.0004f) == 0);
    CHECK(CTL(delay_samples)(0.0f, 1.0f) == 0);
    CHECK(CTL(delay_samples)(1e-3f, NAN) == 0);
    CHECK(CTL(delay_samples)(1e-30f, 1e30f) == 0);
#define EXPECT(statement, expected)                                                                    \
    do {                                                                                               \
        bad = good;                                                                                    \
        statement;                                                                                     \
        code = start(&controller, &bad, delay_line);                                                   \
        check(code == (expected), #statement, __LINE__);                                               \
        check(strcmp(CTL(strerror)(code), "unknown code") != 0, #statement " message", __LINE__);      \
    } while (0)
    EXPECT(bad.sample_time = 0.0f, K(CONTROLLER_ESAMPLE_TIME));
    EXPECT(bad.sample_time = NAN, K(CONTROLLER_ESAMPLE_TIME));
    EXPECT(bad.sample_time = INFINITY, K(CONTROLLER_ESAMPLE_TIME));
    EXPECT(bad.sample_time = 1e-10f, K(CONTROLLER_ESAMPLE_TIME)); /* below 1 ns */
    EXPECT(bad.sample_time = 2e6f, K(CONTROLLER_ESAMPLE_TIME));
    EXPECT(bad.ct_kp[3] = 0.0f, K(CONTROLLER_ECT_GAIN));
    EXPECT(bad.ct_kd[6] = -1.0f, K(CONTROLLER_ECT_GAIN));
    EXPECT(bad.ct_kd[0] = NAN, K(CONTROLLER_ECT_GAIN));
    EXPECT(bad.rc_krc[2] = INFINITY, K(CONTROLLER_ERC_GAIN));
    EXPECT(bad.rc_kp[2] = NAN, K(CONTROLLER_ERC_GAIN));
    EXPECT(bad.rc_cutoff = 0.0f, K(CONTROLLER_ECUTOFF));
    EXPECT(bad.rc_delay = 0.0004f, K(CONTROLLER_EDELAY));
    EXPECT(bad.rc_delay = 2.0f, K(CONTROLLER_EDELAY_LINE)); /* D = 2000: the buffer is too short */
    EXPECT(bad.mode[4] = 2, K(CONTROLLER_EMODE));
    EXPECT(bad.anti_windup = -1, K(CONTROLLER_EANTI_WINDUP));
    /* an unconfigured (NaN) limit is refused; K(UNLIMITED) is the explicit "no limit" */
    EXPECT(bad.effort[1] = 0.0f, K(CONTROLLER_EEFFORT));
    EXPECT(bad.effort[1] = NAN, K(CONTROLLER_EEFFORT));
    EXPECT(bad.effort[1] = K(UNLIMITED), K(CONTROLLER_OK));
    EXPECT(bad.position_min[0] = bad.position_max[0], K(CONTROLLER_EPOSITION));
    EXPECT(bad.position_max[5] = NAN, K(CONTROLLER_EPOSITION));
    EXPECT(bad.position_min[5] = NAN, K(CONTROLLER_EPOSITION));
    EXPECT((bad.position_min[5] = -K(UNLIMITED), bad.position_max[5] = K(UNLIMITED)), K(CONTROLLER_OK));
    EXPECT(bad.velocity_max[2] = -1.0f, K(CONTROLLER_EVELOCITY));
    EXPECT(bad.velocity_max[2] = NAN, K(CONTROLLER_EVELOCITY));
    EXPECT(bad.velocity_max[2] = K(UNLIMITED), K(CONTROLLER_OK));
    EXPECT(bad.tracking_max[2] = 0.0f, K(CONTROLLER_ETRACKING));
    EXPECT(bad.tracking_max[2] = NAN, K(CONTROLLER_ETRACKING));
    EXPECT(bad.tracking_max[2] = K(UNLIMITED), K(CONTROLLER_OK));
    EXPECT(bad.reference_margin[1] = NAN, K(CONTROLLER_EREFERENCE_MARGIN));
    EXPECT(bad.reference_margin[1] = -0.01f, K(CONTROLLER_EREFERENCE_MARGIN));
    EXPECT(bad.reference_margin[1] = 2.0f, K(CONTROLLER_EREFERENCE_MARGIN)); /* half of joint 2's range */
    EXPECT(bad.reference_margin[1] = INFINITY, K(CONTROLLER_EREFERENCE_MARGIN));
    EXPECT(bad.reference_margin[1] = 0.0f, K(CONTROLLER_OK));
    EXPECT(bad.reaction[K(FAULT_NONFINITE_SENSOR)] = K(REACTION_HOLD), K(CONTROLLER_EREACTION));
    EXPECT(bad.reaction[K(FAULT_NONE)] = K(REACTION_HOLD), K(CONTROLLER_EREACTION));
    EXPECT(bad.reaction[K(FAULT_POSITION)] = K(REACTION_NONE), K(CONTROLLER_EREACTION));
    EXPECT(bad.reaction[K(FAULT_TIMING)] = 7, K(CONTROLLER_EREACTION));
    EXPECT(bad.reaction[K(FAULT_TRACKING)] = K(REACTION_DAMP), K(CONTROLLER_OK));
    EXPECT(bad.reaction[K(FAULT_TRACKING)] = K(REACTION_BRAKE), K(CONTROLLER_OK));
    EXPECT(bad.hold_kp[3] = 0.0f, K(CONTROLLER_EHOLD_GAIN));
    EXPECT(bad.hold_kd[3] = NAN, K(CONTROLLER_EHOLD_GAIN));
    EXPECT(bad.safe_damping = -1.0f, K(CONTROLLER_ESAFE_DAMPING));
    EXPECT(bad.safe_damping = INFINITY, K(CONTROLLER_ESAFE_DAMPING));
    EXPECT(bad.transfer_time = 0.5e-3f, K(CONTROLLER_ETRANSFER_TIME));
    EXPECT(bad.transfer_time = NAN, K(CONTROLLER_ETRANSFER_TIME));
    EXPECT(bad.jitter_max = 0.5f, K(CONTROLLER_ETIMING));
    EXPECT(bad.jitter_max = -0.1f, K(CONTROLLER_ETIMING));
    EXPECT(bad.jitter_max = NAN, K(CONTROLLER_ETIMING));
    EXPECT(bad.skip_max = -1, K(CONTROLLER_ETIMING));
    EXPECT(bad.repeat_max = -1, K(CONTROLLER_ETIMING));
    bad = thesis_config();
    CHECK(start(&controller, &bad, delay_line) == K(CONTROLLER_OK)); /* every limit explicitly off */
    bad.sample_time = 2e-3f;
    CHECK(start(&controller, &bad, delay_line) == K(CONTROLLER_OK) && CTL(period)(&controller) == 2 * PERIOD);
    CHECK(strcmp(CTL(strerror)(-5), "unknown code") == 0);
    CHECK(strcmp(CTL(fault_string)(99), "unknown fault") == 0);
    CHECK(strcmp(CTL(timing_string)(99), "unknown timing") == 0);
    for (i = 0; i < K(FAULT_COUNT); i++) {
        CHECK(strcmp(CTL(fault_string)(i), "unknown fault") != 0);
    }
    for (i = 0; i < K(TIMING_COUNT); i++) {
        CHECK(strcmp(CTL(timing_string)(i), "unknown timing") != 0);
    }
    CHECK(start(&controller, &good, delay_line) == K(CONTROLLER_OK));
    CHECK(CTL(set_mode)(&controller, N, K(RC)) == K(CONTROLLER_EJOINT));
    CHECK(CTL(set_mode)(&controller, -1, K(RC)) == K(CONTROLLER_EJOINT));
    CHECK(CTL(set_mode)(&controller, 0, 7) == K(CONTROLLER_EMODE));
    CHECK(CTL(set_mode)(NULL, 0, K(RC)) == K(CONTROLLER_ENULL));
    CHECK(CTL(watchdog)(NULL, 0, 1) == -1 && CTL(brake)(NULL) == 0 && CTL(period)(NULL) == 0);
}

static void test_step_refuses_null_pointers(void)
{
    controller_t controller;
    config_t config = safe_config();
    real x[N], qd[N], r[N], rd[N], rdd[N], tau[N];
    at_rest(x, qd, r, rd, rdd);
    start(&controller, &config, delay_line);
    CHECK(CTL(step)(NULL, 0, x, qd, r, rd, rdd, tau, NULL) == -1);
    CHECK(CTL(step)(&controller, 0, x, NULL, r, rd, rdd, tau, NULL) == -1);
    CHECK(CTL(step)(&controller, 0, x, qd, r, rd, rdd, NULL, NULL) == -1);
    CHECK(CTL(step)(&controller, 0, x, qd, r, rd, rdd, tau, NULL) == K(FAULT_NONE));
}

static void test_saturation_scales_into_effort_in_both_directions(void)
{
    int sign;
    for (sign = -1; sign <= 1; sign += 2) {
        controller_t controller;
        config_t config = thesis_config();
        status_t status;
        real q[N], qd[N], r[N], rd[N], rdd[N], zero[N], tau[N], free_tau[N], bias[N], scale = 1.0f;
        int i;
        for (i = 0; i < N; i++) {
            q[i] = r[i] = (real)(0.2 * (double)i - 0.3);
            qd[i] = rd[i] = 0.1f;
            rdd[i] = zero[i] = 0.0f;
        }
        r[0] = q[0] + (real)sign * 0.5f; /* a large error on joint 1 */
        start(&controller, &config, delay_line);
        CTL(step)(&controller, 0, q, qd, r, rd, rdd, free_tau, &status);
        CHECK(status.torque_scale == 1.0f && (double)sign * (double)free_tau[0] > 0.0);
        DYN(inverse_dynamics)(q, qd, zero, bias);
        for (i = 0; i < N; i++) {
            CHECK(status.saturated[i] == 0);
            config.effort[i] = i == 0 ? 0.5f * (real)fabs((double)free_tau[i]) : 2.0f * (real)fabs((double)free_tau[i]) + 1.0f;
            if (fabs((double)(free_tau[i] - bias[i])) > 0.0) {
                const real room = ((real)copysign((double)config.effort[i], (double)(free_tau[i] - bias[i])) - bias[i])
                                  / (free_tau[i] - bias[i]);
                scale = room < scale ? room : scale;
            }
        }
        start(&controller, &config, delay_line);
        CTL(step)(&controller, 0, q, qd, r, rd, rdd, tau, &status);
        CHECK(status.saturated[0] == sign && (double)sign * (double)tau[0] > 0.0);
        CHECK(fabs(fabs((double)tau[0]) - (double)config.effort[0]) <= 8.0 * REAL_EPSILON * (double)config.effort[0]);
        CHECK(status.torque_scale == scale && scale > 0.0f && scale < 1.0f);
        for (i = 0; i < N; i++) {
            const real expected = bias[i] + scale * (free_tau[i] - bias[i]);
            CHECK(fabs((double)tau[i]) <= (double)config.effort[i]);
            CHECK(i == 0 || status.saturated[i] == 0);
            CHECK(fabs((double)(tau[i] - expected)) <= 64.0 * REAL_EPSILON * (fabs((double)free_tau[i]) + 1.0));
        }
        CHECK(status.fault == K(FAULT_NONE) && status.state == K(STATE_RUN));
    }
}

/* The reaction's torque at (q, qd), from the definitions of the header. */
static void expected_reaction(const config_t *config, int reaction, const real *hold, const real *q, const real *qd,
                              real *tau)
{
    real zero[N] = {0.0f}, nu[N];
    int i;
    for (i = 0; i < N; i++) {
        nu[i] = reaction == K(REACTION_HOLD) ? config->hold_kp[i] * (hold[i] - q[i]) - config->hold_kd[i] * qd[i]
                                           : -config->safe_damping * qd[i];
        tau[i] = 0.0f;
    }
    if (reaction == K(REACTION_HOLD)) {
        DYN(inverse_dynamics)(q, qd, nu, tau);
    } else if (reaction == K(REACTION_DAMP)) {
        DYN(inverse_dynamics)(q, zero, nu, tau);
    }
}

enum { SENSOR, REFERENCE_INPUT, TIME_INPUT };

typedef struct {
    const char *name;
    int input;     /* what the case changes: a sensor, the reference, or the clock */
    int joint;     /* the joint it changes (-1: the clock) */
    int what;      /* 0: q or r, 1: qd or r', 2: r'' */
    double value;  /* the offending value, or for TIME_INPUT the periods after the last sample */
    int fault, reaction;
    int setting;   /* 0: defaults; 1: reaction[fault] = DAMP; 2: = BRAKE; 3: velocity_max[joint] unlimited */
    double follow; /* for a position case: r[joint] (within the range less its margin, near q, so that
                    * only the position bound is beyond), NaN: r unchanged */
} fault_case;

/* One fault class in one direction: a good sample, then the case's sample: the fault, joint,
 * value and reaction latch (state FAULT) and tau is the reaction's; then a good sample: state SAFE,
 * still the reaction (around the held position); then reset: the law runs again. */
static void run_fault_case(const fault_case *f)
{
    controller_t controller;
    config_t config = safe_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau[N], expected[N], hold[N];
    int64_t time = 0;
    int i, repeats = 0, fault;
    if (f->setting == 1 || f->setting == 2) {
        config.reaction[f->fault] = f->setting == 1 ? K(REACTION_DAMP) : K(REACTION_BRAKE);
    } else if (f->setting == 3) {
        config.velocity_max[f->joint] = K(UNLIMITED);
    }
    CHECK(start(&controller, &config, delay_line) == K(CONTROLLER_OK));
    at_rest(q, qd, r, rd, rdd);
    CHECK(CTL(step)(&controller, time, q, qd, r, rd, rdd, tau, &status) == K(FAULT_NONE));
    if (f->input == SENSOR) {
        (f->what == 0 ? q : qd)[f->joint] = (real)f->value;
        if (!isnan(f->follow)) {
            r[f->joint] = (real)f->follow;
        }
    } else if (f->input == REFERENCE_INPUT) {
        (f->what == 0 ? r : f->what == 1 ? rd : rdd)[f->joint] = (real)f->value;
    }
    if (f->input == TIME_INPUT && f->value == 0.0) { /* repeated samples, one more than repeat_max */
        for (repeats = 0; repeats < config.repeat_max; repeats++) {
            CHECK(CTL(step)(&controller, time, q, qd, r, rd, rdd, tau, &status) == K(FAULT_NONE));
            CHECK(status.timing == K(TIMING_REPEATED) && status.elapsed == 0);
        }
    } else {
        time += f->input == TIME_INPUT ? (int64_t)(f->value * (double)PERIOD) : PERIOD;
    }
    fault = CTL(step)(&controller, time, q, qd, r, rd, rdd, tau, &status);
    check(fault == f->fault && status.fault == f->fault, f->name, __LINE__);
    check(status.state == K(STATE_FAULT) && status.reaction == f->reaction, f->name, __LINE__);
    check(status.fault_joint == (f->input == TIME_INPUT || f->fault == K(FAULT_NONFINITE_TORQUE) ? -1 : f->joint),
          f->name, __LINE__);
    check(status.brake == (f->reaction == K(REACTION_BRAKE)) && CTL(brake)(&controller) == status.brake, f->name,
          __LINE__);
    if (f->input == TIME_INPUT) {
        check(status.fault_value == (real)(f->value < 0.0 ? -1.0 : f->value == 0.0 ? config.repeat_max + 1 : f->value - 1.0),
              f->name, __LINE__);
    } else if (f->fault == K(FAULT_TRACKING)) {
        check(status.fault_value == r[f->joint] - q[f->joint], f->name, __LINE__);
    } else if (f->fault != K(FAULT_NONFINITE_TORQUE)) {
        check(memcmp(&status.fault_value, &(real){(real)f->value}, sizeof(real)) == 0 || status.fault_value == (real)f->value,
              f->name, __LINE__);
    }
    memcpy(hold, q, sizeof hold);
    expected_reaction(&config, f->reaction, hold, q, qd, expected);
    check(memcmp(tau, expected, sizeof tau) == 0, f->name, __LINE__);
    for (i = 0; i < N; i++) {
        check(status.saturated[i] == 0 && fabs((double)tau[i]) <= (double)config.effort[i], f->name, __LINE__);
    }
    /* latched: the next sample (joint 2 moving, the reference back at rest) gets the same
     * reaction, around the held position */
    at_rest(r, rd, rd, rd, rdd);
    qd[1] = qd[1] + 0.1f;
    time += PERIOD;
    CHECK(CTL(step)(&controller, time, q, qd, r, rd, rdd, tau, &status) == f->fault);
    check(status.state == K(STATE_SAFE) && status.reaction == f->reaction, f->name, __LINE__);
    expected_reaction(&config, f->reaction, hold, q, qd, expected);
    check(memcmp(tau, expected, sizeof tau) == 0, f->name, __LINE__);
    CTL(reset)(&controller);
    time += PERIOD;
    at_rest(q, qd, r, rd, rdd);
    CHECK(CTL(step)(&controller, time, q, qd, r, rd, rdd, tau, &status) == K(FAULT_NONE));
    check(status.state == K(STATE_RUN) && status.fault_joint == -1 && status.reaction == K(REACTION_NONE)
          && status.brake == 0 && memcmp(tau, expected, sizeof tau) != 0, f->name, __LINE__);
}

static void test_every_fault_class_in_both_directions(void)
{
    config_t d;
    CTL(default_config)(&d);
    {
        const fault_case cases[] = {
            {"position above position_max", SENSOR, 3, 0, d.position_max[3] + 0.01, K(FAULT_POSITION), K(REACTION_HOLD), 0,
             d.position_max[3] - d.reference_margin[3] - 0.001},
            {"position below position_min", SENSOR, 3, 0, d.position_min[3] - 0.01, K(FAULT_POSITION), K(REACTION_HOLD), 0,
             d.position_min[3] + d.reference_margin[3] + 0.001},
            {"position, DAMP", SENSOR, 3, 0, d.position_max[3] + 0.01, K(FAULT_POSITION), K(REACTION_DAMP), 1,
             d.position_max[3] - d.reference_margin[3] - 0.001},
            {"velocity above +velocity_max", SENSOR, 4, 1, d.velocity_max[4] + 0.1, K(FAULT_VELOCITY), K(REACTION_HOLD), 0, NAN},
            {"velocity below -velocity_max", SENSOR, 4, 1, -d.velocity_max[4] - 0.1, K(FAULT_VELOCITY), K(REACTION_HOLD), 0, NAN},
            {"velocity, BRAKE", SENSOR, 4, 1, d.velocity_max[4] + 0.1, K(FAULT_VELOCITY), K(REACTION_BRAKE), 2, NAN},
            {"tracking error above +tracking_max", REFERENCE_INPUT, 5, 0, pose[5] + d.tracking_max[5] + 0.01,
             K(FAULT_TRACKING), K(REACTION_HOLD), 0, NAN},
            {"tracking error below -tracking_max", REFERENCE_INPUT, 5, 0, pose[5] - d.tracking_max[5] - 0.01,
             K(FAULT_TRACKING), K(REACTION_HOLD), 0, NAN},
            {"tracking, DAMP", REFERENCE_INPUT, 5, 0, pose[5] - d.tracking_max[5] - 0.01, K(FAULT_TRACKING),
             K(REACTION_DAMP), 1, NAN},
            {"reference above the range less the margin", REFERENCE_INPUT, 1, 0,
             d.position_max[1] - d.reference_margin[1] + 0.01, K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference below the range less the margin", REFERENCE_INPUT, 1, 0,
             d.position_min[1] + d.reference_margin[1] - 0.01, K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference velocity above +velocity_max", REFERENCE_INPUT, 6, 1, d.velocity_max[6] + 0.1,
             K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference velocity below -velocity_max", REFERENCE_INPUT, 6, 1, -d.velocity_max[6] - 0.1,
             K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference not finite", REFERENCE_INPUT, 2, 0, NAN, K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference velocity not finite", REFERENCE_INPUT, 2, 1, INFINITY, K(FAULT_REFERENCE), K(REACTION_HOLD), 0, NAN},
            {"reference acceleration not finite", REFERENCE_INPUT, 0, 2, -INFINITY, K(FAULT_REFERENCE),
             K(REACTION_HOLD), 0, NAN},
            {"reference, BRAKE", REFERENCE_INPUT, 1, 0, d.position_max[1], K(FAULT_REFERENCE), K(REACTION_BRAKE), 2, NAN},
            {"q not finite: always BRAKE", SENSOR, 2, 0, NAN, K(FAULT_NONFINITE_SENSOR), K(REACTION_BRAKE), 0, NAN},
            {"qd +infinite: always BRAKE", SENSOR, 0, 1, INFINITY, K(FAULT_NONFINITE_SENSOR), K(REACTION_BRAKE), 0, NAN},
            {"qd -infinite: always BRAKE", SENSOR, 6, 1, -INFINITY, K(FAULT_NONFINITE_SENSOR), K(REACTION_BRAKE), 0, NAN},
            /* qd^2 overflows inside V: the law's torque is not finite, and so is HOLD's: BRAKE */
            {"non-finite torque", SENSOR, 0, 1, HUGE_SPEED, K(FAULT_NONFINITE_TORQUE), K(REACTION_BRAKE), 3, NAN},
            {"clock backwards", TIME_INPUT, -1, 0, -1.0, K(FAULT_TIMING), K(REACTION_HOLD), 0, NAN},
            {"gap beyond skip_max", TIME_INPUT, -1, 0, (double)d.skip_max + 2.0, K(FAULT_TIMING), K(REACTION_HOLD), 0, NAN},
            {"repeats beyond repeat_max", TIME_INPUT, -1, 0, 0.0, K(FAULT_TIMING), K(REACTION_HOLD), 0, NAN},
            {"timing, DAMP", TIME_INPUT, -1, 0, -1.0, K(FAULT_TIMING), K(REACTION_DAMP), 1, NAN},
        };
        size_t k;
        for (k = 0; k < sizeof cases / sizeof *cases; k++) {
            run_fault_case(&cases[k]);
        }
    }
}

static void test_state_machine_escalates_to_the_brake(void)
{
    /* HOLD after a tracking fault; a non-finite q turns it into BRAKE, which stays when q is
     * finite again, until reset */
    controller_t controller;
    config_t config = safe_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau[N];
    int i;
    start(&controller, &config, delay_line);
    at_rest(q, qd, r, rd, rdd);
    r[2] = q[2] + 1.0f;
    CHECK(CTL(step)(&controller, 0, q, qd, r, rd, rdd, tau, &status) == K(FAULT_TRACKING));
    CHECK(status.reaction == K(REACTION_HOLD) && status.brake == 0);
    q[4] = NAN;
    CHECK(CTL(step)(&controller, PERIOD, q, qd, r, rd, rdd, tau, &status) == K(FAULT_TRACKING));
    CHECK(status.reaction == K(REACTION_BRAKE) && status.brake == 1 && status.state == K(STATE_SAFE));
    q[4] = 0.0f;
    CHECK(CTL(step)(&controller, 2 * PERIOD, q, qd, r, rd, rdd, tau, &status) == K(FAULT_TRACKING));
    CHECK(status.reaction == K(REACTION_BRAKE) && CTL(brake)(&controller) == 1);
    for (i = 0; i < N; i++) {
        CHECK(tau[i] == 0.0f && status.nu[i] == 0.0f);
    }
    /* a later fault of another class does not replace the latched one */
    qd[1] = 100.0f;
    CHECK(CTL(step)(&controller, 3 * PERIOD, q, qd, r, rd, rdd, tau, &status) == K(FAULT_TRACKING));
    CHECK(status.fault_joint == 2);
    CTL(reset)(&controller);
    CHECK(CTL(brake)(&controller) == 0);
    at_rest(q, qd, r, rd, rdd);
    CHECK(CTL(step)(&controller, 4 * PERIOD, q, qd, r, rd, rdd, tau, &status) == K(FAULT_NONE));
    CHECK(status.state == K(STATE_RUN) && status.timing == K(TIMING_FIRST)); /* reset restarts the clock */
}

/* Step `controller` on the sample k of a fixed pseudo-random walk near the reference. */
static void walk_inputs(long k, real *q, real *qd, real *r, real *rd, real *rdd)
{
    int i;
    reference((double)k * TS, SAFE_AMPLITUDE, r, rd, rdd);
    for (i = 0; i < N; i++) {
        q[i] = r[i] + (real)(1e-3 * sin(0.37 * (double)k + (double)i));
        qd[i] = rd[i] + (real)(1e-2 * cos(0.23 * (double)k + 2.0 * (double)i));
    }
}

static int same(const real *a, const real *b)
{
    return memcmp(a, b, (size_t)N * sizeof *a) == 0;
}

static void test_timing_codes_and_counts(void)
{
    controller_t controller;
    config_t config = safe_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau[N];
    int64_t time = 5 * PERIOD; /* any origin */
    start(&controller, &config, delay_line);
    walk_inputs(0, q, qd, r, rd, rdd);
#define STEP_AT(t, code, advanced)                                                                     \
    do {                                                                                               \
        CHECK(CTL(step)(&controller, (t), q, qd, r, rd, rdd, tau, &status) == K(FAULT_NONE));          \
        check(status.timing == (code) && status.elapsed == (advanced), #code, __LINE__);               \
    } while (0)
    STEP_AT(time, K(TIMING_FIRST), 1);
    STEP_AT(time += PERIOD, K(TIMING_ON_TIME), 1);
    STEP_AT(time += PERIOD + PERIOD / 4, K(TIMING_ON_TIME), 1);     /* at the tolerance: on time */
    STEP_AT(time += PERIOD + PERIOD / 4 + 1, K(TIMING_LATE), 1);    /* beyond it: late */
    STEP_AT(time += PERIOD - PERIOD / 4, K(TIMING_ON_TIME), 1);
    STEP_AT(time += PERIOD - PERIOD / 4 - 1, K(TIMING_EARLY), 1);   /* early, still the next sample */
    STEP_AT(time + PERIOD / 3, K(TIMING_EARLY), 0);                 /* within half a period: no advance */
    STEP_AT(time, K(TIMING_REPEATED), 0);
    STEP_AT(time += PERIOD, K(TIMING_ON_TIME), 1);                  /* the clock counts from the advancing one */
    STEP_AT(time += 3 * PERIOD, K(TIMING_SKIPPED), 3);
    STEP_AT(time += (config.skip_max + 1) * PERIOD, K(TIMING_SKIPPED), config.skip_max + 1);
    CHECK(status.timing_counts[K(TIMING_FIRST)] == 1 && status.timing_counts[K(TIMING_ON_TIME)] == 4);
    CHECK(status.timing_counts[K(TIMING_LATE)] == 1 && status.timing_counts[K(TIMING_EARLY)] == 2);
    CHECK(status.timing_counts[K(TIMING_REPEATED)] == 1 && status.timing_counts[K(TIMING_SKIPPED)] == 2);
    CHECK(status.timing_counts[K(TIMING_BACKWARDS)] == 0);
    /* the watchdog: the loop has not run for more than k periods */
    CHECK(CTL(watchdog)(&controller, time + 5 * PERIOD, 5) == 0);
    CHECK(CTL(watchdog)(&controller, time + 5 * PERIOD + 1, 5) == 1);
    CHECK(CTL(watchdog)(&controller, time - PERIOD, 5) == 0);
    CHECK(CTL(watchdog)(&controller, time + 1, 0) == 1);
    CTL(reset)(&controller);
    CHECK(CTL(watchdog)(&controller, time + 100 * PERIOD, 5) == 0); /* not armed until the next step */
}

static void test_a_repeated_sample_gives_the_same_torque_and_does_not_advance(void)
{
    /* A gets every sample once; B gets sample 500 three times (repeat_max = 2 allows it): the
     * repeats return sample 500's torque, and every later torque is A's, bit for bit */
    controller_t a, b;
    config_t config = safe_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau_a[N], tau_b[N];
    long k;
    int equal = 1;
    start(&a, &config, delay_line);
    start(&b, &config, other_delay_line);
    for (k = 0; k < 3000; k++) {
        walk_inputs(k, q, qd, r, rd, rdd);
        CTL(step)(&a, k * PERIOD, q, qd, r, rd, rdd, tau_a, NULL);
        CTL(step)(&b, k * PERIOD, q, qd, r, rd, rdd, tau_b, &status);
        equal &= same(tau_a, tau_b) && status.fault == K(FAULT_NONE);
        if (k == 500) {
            real again[N];
            walk_inputs(k, q, qd, r, rd, rdd);
            CTL(step)(&b, k * PERIOD, q, qd, r, rd, rdd, again, &status);
            equal &= same(again, tau_a) && status.timing == K(TIMING_REPEATED);
            CTL(step)(&b, k * PERIOD, q, qd, r, rd, rdd, again, &status);
            equal &= same(again, tau_a) && status.timing == K(TIMING_REPEATED) && status.fault == K(FAULT_NONE);
        }
    }
    CHECK(equal);
    CHECK(a.delay_index == b.delay_index);
}

static void test_a_skipped_sample_is_filled_in_the_rc_memory(void)
{
    /* RC on joint 2 near its reference. B misses sample 2000 (the next timestamp is two periods on):
     * it fills sample 2000 as a sample of zero error, so from sample 2001 on it is, bit for bit, C,
     * which got sample 2000 with r = q; and its memory stays aligned with the period (A, which got
     * every sample, has the same ring position). D, which is told nothing (the old controller: its
     * sample 2001 gets sample 2000's timestamp), is one sample behind. */
    static real line_c[sizeof delay_line / sizeof *delay_line], line_d[sizeof delay_line / sizeof *delay_line];
    controller_t a, b, c, d;
    config_t config = safe_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau_a[N], tau_b[N], tau_c[N], tau_d[N];
    long k;
    int equal = 1, filled = 0;
    start(&a, &config, delay_line);
    start(&b, &config, other_delay_line);
    start(&c, &config, line_c);
    start(&d, &config, line_d);
    for (k = 0; k < 3000; k++) {
        walk_inputs(k, q, qd, r, rd, rdd);
        CTL(step)(&a, k * PERIOD, q, qd, r, rd, rdd, tau_a, NULL);
        CTL(step)(&d, (k > 2000 ? k - 1 : k) * PERIOD, q, qd, r, rd, rdd, tau_d, NULL);
        if (k != 2000) {
            CTL(step)(&b, k * PERIOD, q, qd, r, rd, rdd, tau_b, &status);
            filled |= k == 2001 && status.timing == K(TIMING_SKIPPED) && status.elapsed == 2;
            CTL(step)(&c, k * PERIOD, q, qd, r, rd, rdd, tau_c, NULL);
            equal &= k < 2000 || same(tau_b, tau_c);
        } else {
            CTL(step)(&c, k * PERIOD, q, qd, q, rd, rdd, tau_c, NULL); /* e = 0 */
        }
    }
    CHECK(filled && equal);
    CHECK(b.delay_index == a.delay_index && d.delay_index != a.delay_index);
}

/* Closed loop on the simulated arm (the double model of model_plant.c, 10 substeps a sample). */
typedef struct {
    config_t config;
    double amplitude, seconds;
    double load, load_from;      /* N m on joint 2, from load_from [s] on */
    double fault_at;             /* the reference of joint 2 jumps out of range then (< 0: never) */
    double obstacle_from, obstacle_to; /* a stiff spring holds joint 2 where it was (from < 0: none) */
    long switch_at;              /* sample of set_mode(joint 2, new_mode), -1: none */
    int new_mode;
    long record_from;            /* the samples from here are recorded in the result */
} scenario;

#define OBSTACLE_STIFFNESS 5000.0 /* N m / rad */
#define OBSTACLE_DAMPING 100.0    /* N m s / rad */
#define MAX_RECORD 40000

typedef struct {
    int fault;                   /* the first fault, or -1 if the plant failed */
    long fault_sample;
    double held;                 /* joint 2's position at the fault */
    double worst_error;          /* max |e_2| over the last second */
    double drift;                /* max |q_2 - held| after the fault */
    double final_speed;          /* |qd_2| at the end */
    double largest_step;         /* max |tau_2[k] - tau_2[k-1]| from record_from on */
    long saturated, rate_limited, transfer_samples;
    double tau2[MAX_RECORD];     /* tau_2 from record_from */
    double e2[MAX_RECORD];       /* e_2 = r_2 - q_2 from record_from */
} outcome;

static void run(const scenario *s, outcome *o)
{
    controller_t controller;
    status_t status;
    model_plant plant;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau[N];
    double applied[N], external[N] = {0.0}, previous = 0.0, held_by_obstacle = 0.0;
    const long samples = (long)(s->seconds / TS + 0.5);
    long k;
    int i, j;
    memset(o, 0, sizeof *o);
    o->fault = K(FAULT_NONE);
    o->fault_sample = -1;
    CHECK(start(&controller, &s->config, delay_line) == K(CONTROLLER_OK));
    reference(0.0, s->amplitude, r, rd, rdd);
    for (i = 0; i < N; i++) {
        plant.q[i] = (double)r[i];
        plant.qd[i] = (double)rd[i];
    }
    for (k = 0; k < samples; k++) {
        const double t = (double)k * TS;
        const int blocked = s->obstacle_from >= 0.0 && t >= s->obstacle_from && t < s->obstacle_to;
        reference(t, s->amplitude, r, rd, rdd);
        if (s->fault_at >= 0.0 && t >= s->fault_at) {
            r[1] = 3.0f;
        }
        for (i = 0; i < N; i++) {
            q[i] = (real)plant.q[i];
            qd[i] = (real)plant.qd[i];
        }
        if (k == s->switch_at) {
            CTL(set_mode)(&controller, 1, s->new_mode);
        }
        if (CTL(step)(&controller, k * PERIOD, q, qd, r, rd, rdd, tau, &status) != K(FAULT_NONE) && o->fault_sample < 0) {
            o->fault = status.fault;
            o->fault_sample = k;
            o->held = plant.q[1];
        }
        if (o->fault_sample >= 0) {
            o->drift = fmax(o->drift, fabs(plant.q[1] - o->held));
        }
        if (k >= s->record_from) {
            const double step = fabs((double)tau[1] - previous);
            if (k > s->record_from) {
                o->largest_step = fmax(o->largest_step, step);
            }
            if (k - s->record_from < MAX_RECORD) {
                o->tau2[k - s->record_from] = (double)tau[1];
                o->e2[k - s->record_from] = (double)(r[1] - q[1]);
            }
            o->saturated += status.saturated[1] != 0;
            o->rate_limited += status.rate_limited[1];
            o->transfer_samples += controller.transfer[1] > 0;
        }
        previous = (double)tau[1];
        if (blocked && t < s->obstacle_from + 0.5 * TS) {
            held_by_obstacle = plant.q[1];
        }
        for (i = 0; i < N; i++) {
            applied[i] = (double)tau[i];
        }
        for (j = 0; j < PLANT_SUBSTEPS; j++) {
            external[1] = t >= s->load_from ? s->load : 0.0;
            if (blocked) {
                external[1] -= OBSTACLE_STIFFNESS * (plant.q[1] - held_by_obstacle) + OBSTACLE_DAMPING * plant.qd[1];
            }
            if (model_plant_step(&plant, applied, external, TS / PLANT_SUBSTEPS, 1) != 0) {
                o->fault = -1;
                return;
            }
        }
        if (k >= samples - 1000) {
            o->worst_error = fmax(o->worst_error, fabs((double)r[1] - plant.q[1]));
        }
    }
    o->final_speed = fabs(plant.qd[1]);
}

static outcome result, other_result;

static void test_hold_keeps_the_arm_under_a_10_N_m_load(void)
{
    /* every default on; RC on joint 2 tracking 0.15 rad at 1 Hz; at t = 2 s (joint 2 at full speed,
     * 0.94 rad/s) its reference jumps out of range: a REFERENCE fault, and a +-10 N m load acts on
     * joint 2 from then on. HOLD keeps joint 2 within 0.05 rad of where it was for 35 s; DAMP (the
     * former safe law) lets the load drive it away. */
    int sign;
    for (sign = -1; sign <= 1; sign += 2) {
        scenario s;
        memset(&s, 0, sizeof s);
        s.config = safe_config();
        s.amplitude = SAFE_AMPLITUDE;
        s.seconds = 37.0;
        s.load = 10.0 * sign;
        s.load_from = 2.0;
        s.fault_at = 2.0;
        s.obstacle_from = -1.0;
        s.switch_at = -1;
        s.record_from = 0;
        run(&s, &result);
        printf("HOLD, %+.0f N m on joint 2: fault %d at sample %ld, max |q_2 - q_2 at the fault| over 35 s "
               "%.4f rad, |qd_2| at the end %.2e rad/s\n", s.load, result.fault, result.fault_sample, result.drift, result.final_speed);
        CHECK(result.fault == K(FAULT_REFERENCE) && result.fault_sample == 2000);
        CHECK(result.drift <= 0.05 && result.final_speed < 1e-3);
        s.config.reaction[K(FAULT_REFERENCE)] = K(REACTION_DAMP);
        s.seconds = 12.0;
        run(&s, &other_result);
        printf("DAMP, %+.0f N m on joint 2: max |q_2 - q_2 at the fault| over 10 s %.2f rad, |qd_2| at the end "
               "%.2f rad/s\n", s.load, other_result.drift, other_result.final_speed);
        CHECK(other_result.fault == K(FAULT_REFERENCE) && other_result.drift > 1.0);
    }
}

static void test_anti_windup_recovers_from_one_second_of_saturation(void)
{
    /* The thesis' loop (supervisor off) with the robot file's efforts and RC on joint 2. After 5 s of
     * learning, an obstacle holds joint 2 for 1 s: the error grows to the reference's 0.3 rad
     * amplitude and the torque saturates. Over the last second (14-15 s: 8 s after the obstacle),
     * e_2 is compared with the same run without obstacle. */
    static double undisturbed[1000], with_rule[1000], without_rule[1000];
    scenario s;
    config_t defaults;
    double worst, after_with = 0.0, after_without = 0.0;
    long saturated_undisturbed, saturated_with, k;
    CTL(default_config)(&defaults);
    memset(&s, 0, sizeof s);
    s.config = thesis_config();
    memcpy(s.config.effort, defaults.effort, sizeof s.config.effort);
    s.amplitude = THESIS_AMPLITUDE;
    s.seconds = 15.0;
    s.fault_at = -1.0;
    s.obstacle_from = -1.0;
    s.switch_at = -1;
    s.record_from = 0;
    run(&s, &result);
    worst = result.worst_error;
    saturated_undisturbed = result.saturated;
    for (k = 0; k < 1000; k++) {
        undisturbed[k] = result.e2[14000 + k];
    }
    s.obstacle_from = 5.0;
    s.obstacle_to = 6.0;
    run(&s, &result);
    saturated_with = result.saturated;
    for (k = 0; k < 1000; k++) {
        with_rule[k] = result.e2[14000 + k];
    }
    s.config.anti_windup = 0;
    run(&s, &other_result);
    for (k = 0; k < 1000; k++) {
        without_rule[k] = other_result.e2[14000 + k];
        after_with = fmax(after_with, fabs(with_rule[k] - undisturbed[k]));
        after_without = fmax(after_without, fabs(without_rule[k] - undisturbed[k]));
    }
    printf("anti-windup: 8 s after 1 s of saturation, max |e_2 - e_2 undisturbed| = %.3e rad with the rule, "
           "%.3e rad without (undisturbed max |e_2| %.3e rad); saturated samples %ld, %ld, %ld\n", after_with,
           after_without, worst, saturated_undisturbed, saturated_with, other_result.saturated);
    CHECK(result.fault == K(FAULT_NONE) && other_result.fault == K(FAULT_NONE));
    CHECK(saturated_undisturbed == 0 && saturated_with >= 500 && other_result.saturated >= 500);
    CHECK(after_with <= 0.5 * worst);    /* back to the undisturbed loop */
    CHECK(after_without >= 2.5 * worst); /* still off by more than the whole tracking error */
    CHECK(after_without >= 10.0 * after_with);
}

static void test_torque_rate_is_bounded_after_a_switch_with_a_large_error(void)
{
    /* The robot file's efforts, supervisor limits off (the errors below are beyond tracking_max).
     * CT -> RC: a constant 10 N m load on joint 2 that CT does not reject leaves a large error
     * (~0.27 rad) when joint 2 switches to RC at 3.2 s, whose gains ask for ~20x joint 2's effort;
     * the run goes on to 12 s. RC -> CT: an obstacle holds joint 2 from 2 s to 4 s; it switches to CT
     * at 2.5 s; the run ends at the release. From the switch on no sample changes tau_2 by more than
     * rate_2 = effort_2 Ts / transfer_time, the transfer ends, and the new law's error over the last
     * second is the abrupt switch's; the abrupt switch (transfer_time = 0) steps by far more. */
    int m;
    for (m = 0; m < 2; m++) {
        scenario s;
        config_t defaults;
        controller_t probe;
        double rate, abrupt;
        int i;
        CTL(default_config)(&defaults);
        memset(&s, 0, sizeof s);
        s.config = thesis_config();
        memcpy(s.config.effort, defaults.effort, sizeof s.config.effort);
        s.amplitude = THESIS_AMPLITUDE;
        s.fault_at = -1.0;
        s.obstacle_from = -1.0;
        if (m == 0) {
            s.config.mode[1] = K(CT);
            s.new_mode = K(RC);
            s.load = 10.0;
            s.switch_at = 3200;
            s.seconds = 12.0;
        } else {
            s.config.mode[1] = K(RC);
            s.new_mode = K(CT);
            s.obstacle_from = 2.0;
            s.obstacle_to = 4.0;
            s.switch_at = 2500;
            s.seconds = 3.99;
        }
        s.record_from = s.switch_at - 1;
        start(&probe, &s.config, delay_line);
        rate = (double)probe.rate[1];
        for (i = 0; i < N; i++) {
            CHECK(probe.rate[i] == s.config.effort[i] * s.config.sample_time / s.config.transfer_time);
        }
        run(&s, &result);
        s.config.transfer_time = 0.0f;
        run(&s, &other_result);
        abrupt = other_result.largest_step;
        printf("switch of joint 2 to %s with a large error: largest |tau_2[k] - tau_2[k-1]| from the switch on %.4f N m "
               "(bound rate_2 = %.4f N m), transfer %ld samples (%ld rate-limited), %ld saturated, max |e_2| over the "
               "last second %.3e rad; abrupt: %.1f N m, %ld saturated, %.3e rad\n", m == 0 ? "RC" : "CT",
               result.largest_step, rate, result.transfer_samples, result.rate_limited, result.saturated,
               result.worst_error, abrupt, other_result.saturated, other_result.worst_error);
        CHECK(result.fault == K(FAULT_NONE) && other_result.fault == K(FAULT_NONE));
        CHECK(result.largest_step <= rate * (1.0 + 8.0 * REAL_EPSILON));
        CHECK(result.rate_limited == 0); /* the offset's decay alone keeps the bound here */
        CHECK(result.transfer_samples > 10 && result.transfer_samples < (long)(s.seconds * 1000.0) - s.switch_at - 1000);
        CHECK(result.worst_error <= 2.0 * other_result.worst_error);
        CHECK(abrupt > 10.0 * rate);
    }
}

static void test_the_rate_bound_holds_a_law_that_jumps_during_the_transfer(void)
{
    /* Open loop, the arm at rest, joint 2 switched to RC at sample 10; from then on r_2 runs away by
     * 0.01 rad per sample, so the RC law's own torque changes by ~100 N m per sample: the bound
     * holds tau_2 to rate_2 per sample (status.rate_limited), and the joint learns nothing. */
    controller_t controller;
    config_t config = thesis_config();
    status_t status;
    real q[N], qd[N], r[N], rd[N], rdd[N], tau[N], previous = 0.0f;
    config_t defaults;
    long k, limited = 0;
    int bounded = 1;
    CTL(default_config)(&defaults);
    memcpy(config.effort, defaults.effort, sizeof config.effort);
    config.mode[1] = K(CT);
    start(&controller, &config, delay_line);
    at_rest(q, qd, r, rd, rdd);
    for (k = 0; k < 60; k++) {
        if (k == 10) {
            CTL(set_mode)(&controller, 1, K(RC));
        }
        r[1] = pose[1] + (k >= 10 ? (real)(0.01 * (double)(k - 9)) : 0.0f);
        CTL(step)(&controller, k * PERIOD, q, qd, r, rd, rdd, tau, &status);
        if (k >= 10) {
            bounded &= fabs((double)(tau[1] - previous)) <= (double)controller.rate[1] * (1.0 + 8.0 * REAL_EPSILON);
            limited += status.rate_limited[1];
        }
        previous = tau[1];
    }
    CHECK(bounded && limited >= 40 && controller.transfer[1] == 1);
    CHECK(controller.x_rc[1] == 0.0f); /* nothing learnt: the memory stayed at rest */
}

int main(void)
{
    test_init_validates_every_argument();
    test_step_refuses_null_pointers();
    test_saturation_scales_into_effort_in_both_directions();
    test_every_fault_class_in_both_directions();
    test_state_machine_escalates_to_the_brake();
    test_timing_codes_and_counts();
    test_a_repeated_sample_gives_the_same_torque_and_does_not_advance();
    test_a_skipped_sample_is_filled_in_the_rc_memory();
    test_hold_keeps_the_arm_under_a_10_N_m_load();
    test_anti_windup_recovers_from_one_second_of_saturation();
    test_torque_rate_is_bounded_after_a_switch_with_a_large_error();
    test_the_rate_bound_holds_a_law_that_jumps_during_the_transfer();
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
