"""The base-frame forms of M, C and Y (gen.base_frame: per-joint factors, then dot products in a
C loop, gen.emit.loops) equal Pinocchio, as the straight-line forms do (tests/test_model_terms.py).

A large chain gets them by default (gen.base_frame.LOOP_FROM); here every chain does (LOOP_FROM
lowered to 1 for this module), so that robots of the cross-checks — revolute and prismatic
joints, both conventions, idealised published models, the drive models with rotor inertias and
friction, run-time parameters — go through the loops: M = crba, C = computeCoriolisMatrix, Y =
computeJointTorqueRegressor (mapped to our frames) with its drive columns, to RELATIVE. One
random 16-DOF chain (every a and d non-zero, half the twists arbitrary) at the default
thresholds checks the sizes the loops are for.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_against_pinocchio import ROBOTS, Implementations, random_states
from test_model_terms import (assert_relative, coriolis_matrices, drive_values, mass_matrices, pinocchio_each,
                              pinocchio_frames, pinocchio_model, random_inertias, regressors, with_drives)

from gen import base_frame
from gen.bench_models import random_robot_file
from gen.emit import emit
from gen.robot import PARAMETERS_PER_LINK, Robot, load

RELATIVE = 1e-12
CHAINS = ("panda", "ur5", "prismatic_standard", "prismatic_modified", "stanford", "scara_idealised")
"""Modified and standard DH, offsets, prismatic joints, an idealised model with point masses."""
DRIVES = ("wam7", "prismatic_standard", "prismatic_modified")
LOOPED = {quantity: 1 for quantity in base_frame.LOOP_FROM}


@pytest.fixture(scope="module")
def looped(tmp_path_factory):
    """Our implementations with every M, C and Y in its base-frame form."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(base_frame, "LOOP_FROM", LOOPED)
        yield Implementations(tmp_path_factory.mktemp("base_frame"))


@pytest.fixture(scope="module", params=CHAINS)
def robot(request) -> Robot:
    return load(ROBOTS[request.param])


def test_every_looped_term_is_emitted_as_a_loop(looped):
    folder = emit(looped.model(load("wam7"), False), looped.directory / "inspected")
    for quantity in base_frame.LOOP_FROM:
        source = (folder / f"wam7{'_dynamics' if quantity == 'mass_matrix' else '_' + quantity}.c").read_text()
        assert f"/* wam7_{quantity} in the base frame: dot products of the factors" in source, quantity


def assert_terms_equal_pinocchio(ours: Implementations, robot: Robot, seed: int) -> None:
    """Our compiled M, C and Y of `robot` = crba, computeCoriolisMatrix and
    computeJointTorqueRegressor (mapped to our frames) at random states, to RELATIVE."""
    states = random_states(robot, seed=seed)
    model = pinocchio_model(robot)
    for quantity, algorithm, frames in (("mass_matrix", mass_matrices, None), ("coriolis_matrix", coriolis_matrices, None),
                                        ("regressor", regressors, pinocchio_frames(robot))):
        reference = pinocchio_each(model, states, algorithm)
        assert_relative(ours.evaluate("c", robot, quantity, states), reference if frames is None else reference @ frames,
                        f"{robot.name} base-frame {quantity}", RELATIVE)


def test_mass_matrix_coriolis_matrix_and_regressor_equal_pinocchio(robot, looped):
    assert_terms_equal_pinocchio(looped, robot, seed=31)


@pytest.mark.parametrize("name", DRIVES)
def test_drive_models_and_run_time_parameters_equal_pinocchio(name, looped):
    """With the drives: M with the rotor inertias on its diagonal = crba with armature, C, and
    Y's rigid-body and drive columns (Y pi = rnea + armature qdd + friction through the straight
    form's Y, which test_model_terms checks column by column); with run-time parameters random
    physical inertias and drive parameters."""
    robot = load(ROBOTS[name])
    states = random_states(robot, seed=32)
    inertias, drives = random_inertias(robot, seed=33), drive_values(robot, seed=34)
    p = with_drives(robot, np.concatenate([inertia.toDynamicParameters() for inertia in inertias]), drives)
    model = pinocchio_model(robot, inertias, drives["rotor_inertia"])
    for quantity, algorithm in (("mass_matrix", mass_matrices), ("coriolis_matrix", coriolis_matrices)):
        assert_relative(looped.evaluate("c", robot, quantity, states, p, drives=True), pinocchio_each(model, states, algorithm),
                        f"{name} base-frame {quantity}(p) with drives", RELATIVE)
    y = looped.evaluate("c", robot, "regressor", states, drives=True)
    straight = looped.evaluate("casadi", robot, "regressor", states, drives=True)
    rigid = PARAMETERS_PER_LINK * robot.ndof
    assert_relative(y[:, :, :rigid], pinocchio_each(pinocchio_model(robot), states, regressors) @ pinocchio_frames(robot),
                    f"{name} base-frame Y rigid columns", RELATIVE)
    np.testing.assert_array_equal(y[:, :, rigid:], straight[:, :, rigid:])  # qdd_j, qd_j, tanh(qd_j / w)


def test_a_random_16_dof_chain_at_the_default_thresholds_equals_pinocchio(tmp_path):
    """At the default LOOP_FROM (C and Y in their base-frame forms at 16 DOF), the compiled C."""
    path = tmp_path / "random16.toml"
    path.write_text(random_robot_file(16))
    robot = load(str(path))
    ours = Implementations(tmp_path / "generated")
    assert {quantity for quantity in base_frame.LOOP_FROM if base_frame.looped(quantity, 16)} <= set(
        ours.model(robot, False).factors)
    assert_terms_equal_pinocchio(ours, robot, seed=35)
