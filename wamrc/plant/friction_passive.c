/* Joint friction of the thesis, eq. 169, as MuJoCo's passive-force callback (mjcb_passive):
 *   F_i(q_i, qd_i) = -(d0_i + d1_i |sin(R_i q_i)|) qd_i
 * added to qfrc_passive, so MuJoCo evaluates it at every integrator stage of every plant step
 * (eq. 171: the plant torque is tau_c + F). The coefficients d0, d1 and the transmission ratio R
 * of each joint are the joint's user data (jnt_user = [d0, d1, R], see wamrc/plant/mjcf.py); a
 * model without those three user fields is left untouched. */
#include <math.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

void wamrc_friction_passive(const mjModel *m, mjData *d)
{
    int j;
    if (m->nuser_jnt < 3) {
        return;
    }
    for (j = 0; j < m->njnt; j++) {
        const mjtNum *user = m->jnt_user + (size_t)j * (size_t)m->nuser_jnt;
        const mjtNum q = d->qpos[m->jnt_qposadr[j]];
        const int dof = m->jnt_dofadr[j];
        d->qfrc_passive[dof] -= (user[0] + user[1] * fabs(sin(user[2] * q))) * d->qvel[dof];
    }
}
