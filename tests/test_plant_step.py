"""The plant's stepping (wamrc/plant/plant_step.c: constraint stage skipped while no joint limit
is active, profiler timer suspended) is MuJoCo's own mj_step, bit for bit: on plants driven in
and out of their joint limits, for every integrator and with the drives' dry friction (which
keeps the stage on), and in the closed loop of the experiments against the Python engine
stepped by plain mujoco.mj_step."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gen.robot import load
from wamrc.experiments.runner import resolve, samples_at_limits, simulate
from wamrc.experiments.schema import parse_experiment
from wamrc.plant.simulator import Plant, PlantOptions

SAMPLES = 1500
SUBSTEPS = 10


def plain_step(plant: Plant, tau: np.ndarray, nstep: int) -> None:
    """Plant.step as MuJoCo alone does it."""
    plant.data.qfrc_applied[:] = tau
    mujoco.mj_step(plant.model, plant.data, nstep=nstep)


def torques(robot, seed: int) -> np.ndarray:
    """Random torques of up to the effort limits, each held for 50 samples: the arm swings into
    its limits and out of them."""
    effort = np.array([link.effort for link in robot.links])
    held = np.random.default_rng(seed).uniform(-1.0, 1.0, (SAMPLES // 50, robot.ndof)) * effort
    return np.repeat(held, 50, axis=0)


@pytest.mark.parametrize("name", ["wam7", "panda"])
@pytest.mark.parametrize("options", [PlantOptions(visual=False), PlantOptions(visual=False, integrator="implicitfast"),
                                     PlantOptions(visual=False, integrator="RK4"),
                                     PlantOptions(visual=False, rotor_inertia=True, joint_friction=True)],
                         ids=["Euler", "implicitfast", "RK4", "drives"])
def test_plant_step_is_mj_step_bit_for_bit_in_and_out_of_the_limits(name, options):
    robot = load(name)
    ours, theirs = Plant(robot, options), Plant(robot, options)
    flags = ours.model.opt.disableflags
    active = 0
    for tau in torques(robot, seed=3):
        ours.step(tau, SUBSTEPS)
        plain_step(theirs, tau, SUBSTEPS)
        assert ours.model.opt.disableflags == flags
        for field in ("qpos", "qvel", "qacc", "qfrc_constraint"):
            np.testing.assert_array_equal(getattr(ours.data, field), getattr(theirs.data, field), err_msg=field)
        active += theirs.data.nl > 0
    # both paths of plant_step.c ran: steps with a limit active and steps without
    assert 0 < active < SAMPLES


def test_plant_step_suspends_the_profiler_timer_and_restores_it():
    plant = Plant(load("wam7"), PlantOptions(visual=False))
    timer = plant.data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    plant.step(np.zeros(7), 100)
    assert timer.number == 100 and timer.duration == 0.0
    mujoco.mj_step(plant.model, plant.data)  # the bindings' timer is back
    assert timer.number == 101 and timer.duration > 0.0


def test_closed_loop_through_a_joint_limit_equals_plain_mujoco(monkeypatch):
    """Trajectory A under CT with the D3 model error, joint 6 started 0.01 rad below its upper
    limit at 8 rad/s towards it: it enters the limit and is pulled out. The C loop (plant_step.c)
    equals the Python engine stepped by plain mj_step."""
    document = {"duration": 0.6, "reference": {"trajectory": "A"}, "controller": {"law": "ct"},
                "imperfections": {"description": "D3"}}
    resolved = resolve(parse_experiment(document))
    q0, qd0 = resolved.reference.position[0].copy(), resolved.reference.velocity[0].copy()
    q0[5], qd0[5] = resolved.robot.links[5].limits[1] - 0.01, 8.0
    in_c = simulate(resolved, initial=(q0, qd0))
    monkeypatch.setattr(Plant, "step", plain_step)
    in_python = simulate(resolved, engine="python", initial=(q0, qd0))
    assert samples_at_limits(resolved.robot, in_c.q) > 40
    for name in ("q", "qd", "nu", "tau"):
        np.testing.assert_array_equal(getattr(in_c, name), getattr(in_python, name), err_msg=name)
