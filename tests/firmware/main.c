/* Firmware example: one call of the generated WAM inverse dynamics.
 * Prints tau(q, qd, qdd) at q_i = 0.1 (i + 1), qd_i = 0.2 - 0.05 i, qdd_i = 0.3 - 0.1 i. */
#include <stdio.h>

#include "wam7_dynamics.h"

int main(void)
{
    double q[WAM7_NDOF], qd[WAM7_NDOF], qdd[WAM7_NDOF], tau[WAM7_NDOF];
    int i;
    for (i = 0; i < WAM7_NDOF; ++i) {
        q[i] = 0.1 * (i + 1);
        qd[i] = 0.2 - 0.05 * i;
        qdd[i] = 0.3 - 0.1 * i;
    }
    wam7_inverse_dynamics(q, qd, qdd, tau);
    for (i = 0; i < WAM7_NDOF; ++i) {
        printf("%.17g\n", tau[i]);
    }
    return 0;
}
