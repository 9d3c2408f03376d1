/* A real-time control loop to start a PREEMPT_RT or libbarrett-style integration from: the wam7
 * controller (generated/wam7) at a fixed rate behind an I/O boundary (device.h) whose simulated
 * device (device.c) stands in for the arm's bus.
 *
 *     realtime [-n] [-f FAULT_AT] [-s STALL_AT] [-S PERIODS] [-c CPU] [-p PRIORITY] [SECONDS [RATE_HZ ...]]
 *         (default: 10 s at 1000 Hz and at 500 Hz; the rates gains.h has gains for)
 *
 * Set-up, in code (each step says so on stderr when the system refuses it, and the loop then runs
 * without it): a prefault of STACK_PREFAULT bytes of stack, mlockall(MCL_CURRENT | MCL_FUTURE) so
 * that no page of the process faults in the loop, SCHED_FIFO at PRIORITY (default 80) and the
 * affinity to CPU (default the last one). On PREEMPT_RT isolate that CPU (isolcpus=, nohz_full=).
 *
 * Every tick, on clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) deadlines:
 *   1. watchdog: wam7_controller_watchdog says whether the loop has been away for more than
 *      WATCHDOG_PERIODS periods (a stall; counted, and the controller's clock check decides);
 *   2. read: the device's encoder positions and their timestamp; qd = the backward difference;
 *   3. step: wam7_controller_step(timestamp, ...), every default check on;
 *   4. write: the torque the step returned -- under a fault the reaction's (HOLD, DAMP or zero with
 *      the brake request), never nothing -- and status.brake to the device;
 *   5. the simulated device runs the period (remove with a real bus);
 *   6. overrun policy, skip and count: if the work ran past the next deadline, the missed
 *      deadlines are skipped (counted as overruns), never run back to back; the controller sees
 *      the gap in the timestamps and fills the RC memory.
 * The gains are gains.h's for the loop's own rate (the as-built design for one sample of latency and
 * a differenced velocity, examples/realtime/design_gains.py). LATENCY is deadline to torque written.
 * -f: at FAULT_AT s joint 2's reference jumps out of range (a REFERENCE fault: HOLD), and the
 * loop goes on holding; -s: at STALL_AT s the loop stalls for PERIODS periods (-S, default 3: the
 * controller fills them; beyond skip_max + 1 a TIMING fault, beyond WATCHDOG_PERIODS both watchdogs
 * bark and the drives brake until the next command); -n: the loop
 * runs on a simulated clock, as fast as it can and the same every time (for tests).
 * Prints per rate: ticks, latency p50 / p99 / max [us], overruns, timing codes, watchdog, the fault
 * and its reaction, max |e_2| over the last second (or the hold's excursion). */
#define _GNU_SOURCE /* sched_setaffinity, CPU_SET */
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include "device.h"
#include "gains.h"
#include "wam7_controller.h"

#define N WAM7_NDOF
#define MAX_TICKS 600000L
#define PI 3.14159265358979323846
#define STACK_PREFAULT (256 * 1024)
#define WATCHDOG_PERIODS 5 /* the loop's watchdog and the drives' */
#define AMPLITUDE 0.15 /* rad: joint 2's reference peaks at 0.94 rad/s, within its 1.0472 rad/s */

static double delay_line[WAM7_CONTROLLER_DELAY_LINE_LENGTH(2 * WAM7_CONTROLLER_DEFAULT_DELAY_SAMPLES)];
static double latencies[MAX_TICKS];
static int simulated;          /* -n: a simulated clock (no waiting, the work takes no time): deterministic */
static int64_t simulated_time; /* its time [ns] */
static int stall_periods = 3;  /* -S */

static int64_t now_ns(void)
{
    struct timespec t;
    if (simulated) {
        return simulated_time;
    }
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + (int64_t)t.tv_nsec;
}

static void sleep_until(int64_t deadline)
{
    struct timespec t;
    if (simulated) {
        simulated_time = deadline > simulated_time ? deadline : simulated_time;
        return;
    }
    t.tv_sec = (time_t)(deadline / 1000000000LL);
    t.tv_nsec = (long)(deadline % 1000000000LL);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL) == EINTR) {
    }
}

/* Touch STACK_PREFAULT bytes of stack so that the loop's stack is resident (with mlockall). */
static void prefault_stack(void)
{
    volatile unsigned char stack[STACK_PREFAULT];
    size_t i;
    for (i = 0; i < sizeof stack; i += 4096) {
        stack[i] = 0;
    }
}

/* Stack prefault, mlockall, SCHED_FIFO, affinity: each refusal reported, none required. */
static void set_up_realtime(int priority, unsigned cpu)
{
    struct sched_param parameters;
    cpu_set_t set;
    prefault_stack(); /* first: under a tight RLIMIT_MEMLOCK, MCL_FUTURE would make stack growth fail */
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        fprintf(stderr, "realtime: mlockall(MCL_CURRENT | MCL_FUTURE) refused (%s): pages may fault in the "
                        "loop; raise RLIMIT_MEMLOCK (ulimit -l unlimited) or run with CAP_IPC_LOCK\n", strerror(errno));
    }
    memset(&parameters, 0, sizeof parameters);
    parameters.sched_priority = priority;
    if (sched_setscheduler(0, SCHED_FIFO, &parameters) != 0) {
        fprintf(stderr, "realtime: SCHED_FIFO priority %d refused (%s): running at normal priority; raise "
                        "RLIMIT_RTPRIO (ulimit -r %d) or run with CAP_SYS_NICE\n", priority, strerror(errno), priority);
    }
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) {
        fprintf(stderr, "realtime: affinity to CPU %u refused (%s): running on any CPU\n", cpu, strerror(errno));
    }
}

static int ascending(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Joint 2 (RC) follows 0.75 - AMPLITUDE cos(2 pi t), from rest; the others hold a pose (CT). */
static void reference(double t, double *r, double *rd, double *rdd)
{
    static const double pose[N] = {0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0};
    int i;
    for (i = 0; i < N; i++) {
        r[i] = pose[i];
        rd[i] = rdd[i] = 0.0;
    }
    r[1] -= AMPLITUDE * cos(2.0 * PI * t);
    rd[1] = AMPLITUDE * 2.0 * PI * sin(2.0 * PI * t);
    rdd[1] = AMPLITUDE * 4.0 * PI * PI * cos(2.0 * PI * t);
}

static const char *joint_name(int joint)
{
    static const char *names[N] = {"1", "2", "3", "4", "5", "6", "7"};
    return joint >= 0 && joint < N ? names[joint] : "-";
}

static const realtime_gains *gains_for(double rate)
{
    size_t k;
    for (k = 0; k < sizeof REALTIME_GAINS / sizeof *REALTIME_GAINS; k++) {
        if (REALTIME_GAINS[k].rate == rate) {
            return &REALTIME_GAINS[k];
        }
    }
    return NULL;
}

static int run(double seconds, double rate, double fault_at, double stall_at)
{
    wam7_controller controller;
    wam7_controller_config config;
    wam7_controller_status status;
    device arm;
    double q[N], previous_q[N], qd[N], r[N], rd[N], rdd[N], tau[N], worst = 0.0, excursion = 0.0, held = 0.0;
    const realtime_gains *gains = gains_for(rate);
    const long ticks = (long)(seconds * rate + 0.5);
    long k, overruns = 0, skipped = 0, stalls = 0, fault_tick = -1;
    int64_t period, start, origin, deadline, timestamp, last_timestamp = 0;
    int i, code, fault = WAM7_FAULT_NONE, stalled = 0;
    if (gains == NULL) {
        fprintf(stderr, "realtime: no gains designed for %g Hz: python examples/realtime/design_gains.py --rates ... "
                        "%g\n", rate, rate);
        return 2;
    }
    if (ticks < 1 || ticks > MAX_TICKS) {
        fprintf(stderr, "realtime: %g s at %g Hz: 1 .. %ld ticks\n", seconds, rate, MAX_TICKS);
        return 2;
    }
    wam7_controller_default_config(&config); /* every default check on */
    config.sample_time = 1.0 / rate;
    config.rc_delay = gains->delay;
    config.mode[1] = WAM7_RC;
    for (i = 0; i < N; i++) {
        config.rc_kp[i] = gains->kp;
        config.rc_kd[i] = gains->kd;
        config.rc_krc[i] = gains->krc;
    }
    code = wam7_controller_init(&controller, &config, delay_line, sizeof delay_line / sizeof *delay_line);
    if (code != WAM7_CONTROLLER_OK) {
        fprintf(stderr, "realtime: wam7_controller_init: %s\n", wam7_controller_strerror(code));
        return 2;
    }
    period = wam7_controller_period(&controller);
    reference(0.0, r, rd, rdd);
    start = now_ns();
    origin = deadline = start + period;
    device_open(&arm, r, rd, period, WATCHDOG_PERIODS, origin); /* at rest: r'(0) = 0 */
    memcpy(previous_q, r, sizeof previous_q);
    for (k = 0; k < ticks; k++) {
        int64_t now;
        double t;
        sleep_until(deadline);
        if (stall_at >= 0.0 && !stalled && (double)(deadline - start) * 1e-9 >= stall_at) {
            stalled = 1; /* an injected stall: the loop is away for stall_periods periods */
            sleep_until(deadline + stall_periods * period);
        }
        now = now_ns();
        /* 1. the loop's watchdog */
        stalls += wam7_controller_watchdog(&controller, now, WATCHDOG_PERIODS) == 1;
        /* 2. read */
        if (device_read(&arm, now, q, &timestamp) != 0) {
            fprintf(stderr, "realtime: the simulated arm failed at tick %ld\n", k);
            return 1;
        }
        t = (double)((timestamp - origin + period / 2) / period) * config.sample_time; /* the sample's period */
        for (i = 0; i < N; i++) {
            const int64_t gap = k > 0 ? (timestamp - last_timestamp + period / 2) / period : 1;
            qd[i] = (q[i] - previous_q[i]) / ((double)(gap > 0 ? gap : 1) * config.sample_time);
        }
        memcpy(previous_q, q, sizeof previous_q);
        last_timestamp = timestamp;
        reference(t, r, rd, rdd);
        if (fault_at >= 0.0 && t >= fault_at) {
            r[1] = 3.0; /* the injected fault: beyond joint 2's range */
        }
        /* 3. step; 4. write the torque it returned, whatever the fault */
        code = wam7_controller_step(&controller, timestamp, q, qd, r, rd, rdd, tau, &status);
        device_write(&arm, now_ns(), tau, status.brake);
        latencies[k] = (double)(now_ns() - deadline) * 1e-3;
        if (code != WAM7_FAULT_NONE && fault_tick < 0) {
            fault = code;
            fault_tick = k;
            held = q[1];
        }
        if (fault_tick >= 0) {
            excursion = fmax(excursion, fabs(q[1] - held));
        } else if (k >= ticks - (long)rate) {
            worst = fmax(worst, fabs(r[1] - q[1]));
        }
        /* 5. the simulated hardware's period */
        if (device_advance(&arm) != 0) {
            fprintf(stderr, "realtime: the simulated arm failed at tick %ld\n", k);
            return 1;
        }
        /* 6. skip and count */
        deadline += period;
        now = now_ns();
        if (now > deadline) {
            const int64_t missed = (now - deadline) / period + 1;
            overruns++;
            skipped += (long)missed;
            deadline += missed * period;
        }
    }
    qsort(latencies, (size_t)ticks, sizeof *latencies, ascending);
    printf("%6.0f Hz: %ld ticks, gains (KP, KD, Krc) = (%g, %g, %g), ", rate, ticks, gains->kp, gains->kd, gains->krc);
    if (simulated) {
        printf("simulated clock; ");
    } else {
        printf("latency p50 %.1f us, p99 %.1f us, max %.1f us; ", latencies[ticks / 2],
               latencies[(long)(0.99 * (double)(ticks - 1))], latencies[ticks - 1]);
    }
    printf("%ld overruns, %ld periods skipped; timing:", overruns, skipped);
    for (i = 0; i < WAM7_TIMING_COUNT; i++) {
        printf(" %lld", (long long)status.timing_counts[i]);
    }
    printf(" (on time, first, late, early, repeated, skipped, backwards); watchdog %ld; drives' watchdog %ld; ", stalls,
           arm.watchdog_trips);
    if (fault_tick < 0) {
        printf("no fault; max |e_2| over the last second %.2e rad\n", worst);
    } else {
        printf("fault at tick %ld: %s (joint %s) -> %s, its torque sent for %ld ticks, brake %s; max |q_2 - q_2 at "
               "the fault| %.4f rad\n", fault_tick, wam7_controller_fault_string(fault), joint_name(status.fault_joint),
               status.reaction == WAM7_REACTION_HOLD ? "HOLD" : status.reaction == WAM7_REACTION_DAMP ? "DAMP" : "BRAKE",
               ticks - fault_tick, status.brake ? "requested" : "not requested", excursion);
    }
    return 0;
}

int main(int argc, char **argv)
{
    double seconds = 10.0, fault_at = -1.0, stall_at = -1.0;
    int option, status = 0, a, priority = 80, cpu = (int)sysconf(_SC_NPROCESSORS_ONLN) - 1;
    while ((option = getopt(argc, argv, "nf:s:S:c:p:")) != -1) {
        switch (option) {
        case 'n': simulated = 1; break;
        case 'f': fault_at = atof(optarg); break;
        case 's': stall_at = atof(optarg); break;
        case 'S': stall_periods = atoi(optarg); break;
        case 'c': cpu = atoi(optarg); break;
        case 'p': priority = atoi(optarg); break;
        default:
            fprintf(stderr, "usage: realtime [-n] [-f FAULT_AT] [-s STALL_AT] [-S PERIODS] [-c CPU] [-p PRIORITY] [SECONDS [RATE_HZ ...]]\n");
            return 2;
        }
    }
    if (!simulated) {
        set_up_realtime(priority, cpu > 0 ? (unsigned)cpu : 0u);
    }
    if (optind < argc) {
        seconds = atof(argv[optind++]);
    }
    if (optind == argc) {
        status |= run(seconds, 1000.0, fault_at, stall_at);
        status |= run(seconds, 500.0, fault_at, stall_at);
    }
    for (a = optind; a < argc; a++) {
        status |= run(seconds, atof(argv[a]), fault_at, stall_at);
    }
    return status;
}
