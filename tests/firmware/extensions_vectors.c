/* Test vectors of the forward dynamics, the derivatives and the kinematics of a generated folder
 * (tests/test_extensions_firmware.py): every function at STATES pseudo-random states, every
 * output printed exactly (C99 %a; %a of the float build's values promoted to double). The states
 * come from an integer generator, so they are the same bits on every CPU, and are rounded to
 * float, so that a float and a double build compute at the same states.
 * Build: cc -DPREFIX=wam7 -DHEADER='"wam7_dynamics.h"' -DREAL=double ... (REAL=float for a
 * NAME_float folder). */
#include <stdio.h>

#include HEADER

#define PASTE_(a, b) a##_##b
#define PASTE(a, b) PASTE_(a, b)
#define CALL(function) PASTE(PREFIX, function)
#define NDOF_(prefix) prefix##_NDOF
#define NDOF_OF(prefix) NDOF_(prefix)
#define N NDOF_OF(UPPER)
#define STATES 100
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

static void print(const char *tag, const REAL *x, int count)
{
    int i;
    printf("%s", tag);
    for (i = 0; i < count; i++) {
        printf(" %a", (double)x[i]);
    }
    printf("\n");
}

int main(void)
{
    REAL q[N], qd[N], qdd[N], tau[N], value[N], dq[N * N], dqd[N * N], minv[N * N], poses[N * 16], pose[16],
        jacobian[6 * N], drift[6];
    int k, i;
    for (k = 0; k < STATES; k++) {
        for (i = 0; i < N; i++) {
            q[i] = (REAL)(float)(PI * uniform());
            qd[i] = (REAL)(float)(2.0 * uniform());
            qdd[i] = (REAL)(float)(5.0 * uniform());
            tau[i] = (REAL)(float)(10.0 * uniform());
        }
        CALL(forward_dynamics)(q, qd, tau, value);
        print("forward_dynamics", value, N);
        CALL(mass_matrix_inverse)(q, minv);
        print("mass_matrix_inverse", minv, N * N);
        CALL(inverse_dynamics_derivatives)(q, qd, qdd, value, dq, dqd);
        print("inverse_dynamics_derivatives.tau", value, N);
        print("inverse_dynamics_derivatives.dtau_dq", dq, N * N);
        print("inverse_dynamics_derivatives.dtau_dqd", dqd, N * N);
        CALL(forward_dynamics_derivatives)(q, qd, tau, value, dq, dqd, minv);
        print("forward_dynamics_derivatives.qdd", value, N);
        print("forward_dynamics_derivatives.dqdd_dq", dq, N * N);
        print("forward_dynamics_derivatives.dqdd_dqd", dqd, N * N);
        print("forward_dynamics_derivatives.Minv", minv, N * N);
        CALL(link_poses)(q, poses);
        print("link_poses", poses, N * 16);
        CALL(tool_pose)(q, pose);
        print("tool_pose", pose, 16);
        CALL(tool_jacobian)(q, pose, jacobian);
        print("tool_jacobian.T", pose, 16);
        print("tool_jacobian.J", jacobian, 6 * N);
        CALL(tool_jacobian_local)(q, pose, jacobian);
        print("tool_jacobian_local.T", pose, 16);
        print("tool_jacobian_local.J", jacobian, 6 * N);
        CALL(tool_jacobian_dot_qd)(q, qd, drift);
        print("tool_jacobian_dot_qd", drift, 6);
    }
    return 0;
}
