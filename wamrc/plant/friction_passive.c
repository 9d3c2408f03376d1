/* Joint friction of the thesis, eq. 169, as MuJoCo's passive-force callback (mjcb_passive):
 *   F_i(q_i, qd_i) = -(d0_i + d1_i |sin(R_i q_i)|) qd_i
 * added to qfrc_passive, so MuJoCo evaluates it at every integrator stage of every plant step
 * (eq. 171: the plant torque is tau_c + F). The coefficients come from the model's custom
 * numeric "wamrc_friction" = [d0, d1, R] per joint (see wamrc/plant/mjcf.py); the callback is
 * process-global, so a model without that field is left untouched. */
#include <math.h>
#include <string.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#define WAMRC_FRICTION_FIELD "wamrc_friction"

static const mjtNum *friction_coefficients(const mjModel *m)
{
    int i;
    for (i = 0; i < m->nnumeric; i++) {
        if (strcmp(m->names + m->name_numericadr[i], WAMRC_FRICTION_FIELD) == 0
            && m->numeric_size[i] == 3 * m->njnt) {
            return m->numeric_data + m->numeric_adr[i];
        }
    }
    return NULL;
}

void wamrc_friction_passive(const mjModel *m, mjData *d)
{
    const mjtNum *coefficients = friction_coefficients(m);
    int j;
    if (coefficients == NULL) {
        return;
    }
    for (j = 0; j < m->njnt; j++) {
        const mjtNum *c = coefficients + 3 * j;
        const mjtNum q = d->qpos[m->jnt_qposadr[j]];
        const int dof = m->jnt_dofadr[j];
        d->qfrc_passive[dof] -= (c[0] + c[1] * fabs(sin(c[2] * q))) * d->qvel[dof];
    }
}
