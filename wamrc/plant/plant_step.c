/* The plant's MuJoCo steps (wamrc.plant.simulator.Plant.step and the closed loop of
 * closed_loop.c): `nstep` calls of mj_step, reached through the pointer `step` (the mj_step of
 * the libmujoco the Python bindings loaded), made cheaper in two ways that change no bit of the
 * simulation:
 *
 * - The constraint stage is skipped (mjDSBL_CONSTRAINT for that one step) while it cannot make
 *   a constraint: the model's only possible constraints are joint limits (no equality, friction
 *   loss, tendon, flex or contact) and no limit is active at the step's start state, by the test
 *   of MuJoCo's mj_instantiateLimit (a limited hinge or slide is active when
 *   side * (range - q) < margin). MuJoCo then has no constraint either (nefc = 0), and its
 *   nefc = 0 path (qacc = qacc_smooth, qfrc_constraint = 0) is the one it takes with the stage
 *   disabled. This holds for the integrators that evaluate the dynamics once, at the start state;
 *   RK4 also evaluates them at intermediate states and always keeps the stage.
 * - MuJoCo's profiler timer (mjcb_time, which the Python bindings install with every MjData)
 *   is suspended: MuJoCo calls it 34 times in a step of the WAM, which `perf` puts at 14 % of a
 *   rollout here (clock_gettime), and it only fills d->timer, which the plant does not report.
 *
 * The model's disable flags and the timer are restored before returning. tests/test_plant.py
 * checks both engines against plain mj_step, bit for bit, on rollouts that reach the limits. */
#include <stddef.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

typedef void (*wamrc_mj_step)(const mjModel *m, mjData *d);

/* 1 if joint limits are the only constraints the model can make */
static int only_joint_limits(const mjModel *m)
{
    int i;
    if (m->opt.integrator == mjINT_RK4 || m->neq > 0 || m->ntendon > 0 || m->nflex > 0
        || !(m->opt.disableflags & mjDSBL_CONTACT)) {
        return 0;
    }
    for (i = 0; i < m->nv; i++) {
        if (m->dof_frictionloss[i] != 0.0) {
            return 0;
        }
    }
    for (i = 0; i < m->njnt; i++) {
        if (m->jnt_limited[i] && m->jnt_type[i] != mjJNT_HINGE && m->jnt_type[i] != mjJNT_SLIDE) {
            return 0;
        }
    }
    return 1;
}

/* 1 if some joint limit is active at d->qpos (mj_instantiateLimit's test) */
static int limit_active(const mjModel *m, const mjData *d)
{
    int i;
    if (m->opt.disableflags & mjDSBL_LIMIT) {
        return 0;
    }
    for (i = 0; i < m->njnt; i++) {
        if (m->jnt_limited[i]) {
            const mjtNum value = d->qpos[m->jnt_qposadr[i]], margin = m->jnt_margin[i];
            if (value - m->jnt_range[2 * i] < margin || m->jnt_range[2 * i + 1] - value < margin) {
                return 1;
            }
        }
    }
    return 0;
}

void wamrc_plant_step(mjModel *m, mjData *d, int nstep, wamrc_mj_step step, mjfTime *timer)
{
    const int flags = m->opt.disableflags;
    const mjfTime saved_timer = *timer;
    const int skippable = !(flags & mjDSBL_CONSTRAINT) && only_joint_limits(m);
    int s;
    *timer = NULL;
    for (s = 0; s < nstep; s++) {
        if (skippable) {
            m->opt.disableflags = limit_active(m, d) ? flags : flags | mjDSBL_CONSTRAINT;
        }
        step(m, d);
    }
    m->opt.disableflags = flags;
    *timer = saved_timer;
}
