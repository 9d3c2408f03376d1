"""Every serial arm example-robot-data ships, converted from its URDF and from the MJCF MuJoCo
writes from that URDF, equals Pinocchio (URDF) and MuJoCo (MJCF) to RELATIVE (issue 24's proof).

The conversions take only command-line options (no edit of any file): a tip where the tree
branches, locks for the fingers and grippers the arm carries, a base for TIAGo's arm on its
torso. Our side is gen.model's CasADi Functions (the emitted C is proven equal to them in
tests/test_against_pinocchio.py and tests/test_compiled.py); the references are
tests/import_reference.py's, at 100 seeded random states. The error of a quantity at a state is
relative to its norm (V: to the size of the terms it sums, see `scales`).

Not in the MJCF list: tiago_no_hand.urdf and finger_edu.urdf, which MuJoCo's converter refuses
('inertia must have positive eigenvalues': base_antenna_left_link, finger_lower_link).
"""

from __future__ import annotations

import numpy as np
import pytest
from import_reference import ROBOTS_SHARE, mjcf_from_urdf, mujoco_chain_values, pinocchio_chain, pinocchio_chain_values
from test_against_pinocchio import casadi_values, random_states

from gen.importer import ImportOptions, convert, read_tree
from gen.model import QUANTITIES, build_model
from gen.robot import RobotFileError

RELATIVE = 1e-12
PANDA = "panda_description/urdf/panda.urdf"
BAXTER = "baxter_description/urdf/baxter.urdf"
ARMS = {
    "panda_hand": (PANDA, ImportOptions(tip="panda_hand", locks=(("panda_finger_joint1", 0.0),))),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", ImportOptions()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ImportOptions()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ImportOptions()),
    "ur5_gripper": ("ur_description/urdf/ur5_gripper.urdf", ImportOptions(convention="standard")),
    "kinova": ("kinova_description/robots/kinova.urdf", ImportOptions()),
    "z1": ("z1_description/urdf/z1.urdf", ImportOptions()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ImportOptions()),
    "so100": ("so_arm_description/urdf/so100.urdf", ImportOptions()),
    "so101": ("so_arm_description/urdf/so101.urdf", ImportOptions(convention="standard")),
    "baxter_left": (BAXTER, ImportOptions(tip="left_wrist", locks=(("l_gripper_l_finger_joint", 0.01),))),
    "tiago_arm": ("tiago_description/robots/tiago_no_hand.urdf",
                  ImportOptions(base="torso_lift_link", tip="arm_7_link", locks=(("torso_lift_joint", 0.2),))),
    "talos_left_arm": ("talos_data/robots/talos_left_arm.urdf", ImportOptions()),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ImportOptions()),
    "double_pendulum_continuous": ("double_pendulum_description/urdf/double_pendulum_continuous.urdf",
                                   ImportOptions(convention="standard")),
    "double_pendulum_simple": ("double_pendulum_description/urdf/double_pendulum_simple.urdf", ImportOptions()),
    "twodofs": ("asr_twodof_description/urdf/TwoDofs.urdf", ImportOptions()),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf", ImportOptions()),
}
FOLLOWERS = {"panda_hand": {"panda_finger_joint2": 0.0}, "baxter_left": {"l_gripper_r_finger_joint": -0.01}}
"""The joints that mimic a locked joint, at the value their <mimic> gives (Baxter's: multiplier -1)."""
MJCF_ARMS = {name: arm for name, arm in ARMS.items() if name not in ("tiago_arm", "finger_edu")}
# MuJoCo's converter fuses the Panda's fixed hand into panda_link7 and turns the fingers' <mimic>
# into an equality constraint: both fingers are locked by name, the tip is found.
MJCF_ARMS["panda_hand"] = (PANDA, ImportOptions(locks=(("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0))))
MJCF_ARMS["baxter_left"] = (BAXTER, ImportOptions(tip="left_wrist", locks=(("l_gripper_l_finger_joint", 0.01),
                                                                              ("l_gripper_r_finger_joint", -0.01))))


def scales(reference: dict[str, np.ndarray], states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What each quantity's error is relative to, per state: its norm, or where that is smaller,
    the size of the terms it sums: V against max(||V||, ||M|| ||qd||^2) (V of two perpendicular
    axes through a spherical link is 0 up to round-off on either side), G against max(||G||,
    gravity_terms) (G of an arm whose axes are vertical is 0, or 1e-16 where the reference's
    cos(pi/2) leaves 6e-17 of an axis along gravity), V + G against the larger of the two."""
    norms = {quantity: np.sqrt((reference[quantity] ** 2).sum(axis=tuple(range(1, reference[quantity].ndim))))
             for quantity in QUANTITIES}
    velocity_terms = norms["mass_matrix"] * (states["qd"] ** 2).sum(axis=1)
    norms["coriolis"] = np.maximum(norms["coriolis"], velocity_terms)
    norms["gravity"] = np.maximum(norms["gravity"], reference["gravity_terms"])
    norms["bias"] = np.maximum(norms["bias"], np.maximum(velocity_terms, reference["gravity_terms"]))
    return norms


def assert_agree(ours: dict[str, np.ndarray], reference: dict[str, np.ndarray], states: dict[str, np.ndarray],
                 what: str) -> None:
    """Every quantity within RELATIVE of the reference (relative to `scales`) at every state."""
    scale = scales(reference, states)
    worst = {}
    for quantity in QUANTITIES:
        difference = ours[quantity] - reference[quantity]
        norm = np.sqrt((difference ** 2).sum(axis=tuple(range(1, difference.ndim))))
        # where the quantity has no terms at all (G of a link whose COM is on its axis), exactly 0 on both sides
        relative = np.divide(norm, scale[quantity], out=np.where(norm == 0, 0.0, np.inf), where=scale[quantity] > 0)
        worst[quantity] = float(relative.max())
    assert all(error <= RELATIVE for error in worst.values()), f"{what}: max relative errors {worst} (limit {RELATIVE})"


def chain_names(conversion) -> list[str]:
    return [row.joint.joint.name for row in conversion.dh.rows]


@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_arm_equals_pinocchio(name):
    source, options = ARMS[name]
    conversion = convert(ROBOTS_SHARE / source, options)
    states = random_states(conversion.robot, seed=24)
    ours = casadi_values(build_model(conversion.robot).functions, states)
    locked = {**dict(options.locks), **FOLLOWERS.get(name, {})}
    assert conversion.chain.locked == locked
    model, joints = pinocchio_chain(ROBOTS_SHARE / source, chain_names(conversion), locked)
    assert model.nv == conversion.robot.ndof
    assert_agree(ours, pinocchio_chain_values(model, joints, states), states, f"{name} from {source}")


@pytest.mark.parametrize("name", sorted(MJCF_ARMS))
def test_mjcf_arm_equals_mujoco(name, tmp_path):
    source, options = MJCF_ARMS[name]
    mjcf = mjcf_from_urdf(ROBOTS_SHARE / source, tmp_path)
    conversion = convert(mjcf, options)
    states = random_states(conversion.robot, seed=25)
    ours = casadi_values(build_model(conversion.robot).functions, states)
    assert conversion.chain.locked == dict(options.locks)
    reference = mujoco_chain_values(mjcf, chain_names(conversion), dict(options.locks), states)
    assert_agree(ours, reference, states, f"{name} from the MJCF of {source}")


def test_the_urdf_and_its_mjcf_give_the_same_dh_table(tmp_path):
    """The UR5's URDF (its right angles read exactly) and the MJCF MuJoCo writes from it (whose
    quaternions are exact right angles once normalised) give the same joints, angles and offsets,
    and lengths equal to round-off (rpy matrices on one side, MuJoCo's quaternions on the other)."""
    urdf = ROBOTS_SHARE / ARMS["ur5"][0]
    from_urdf = convert(urdf, ImportOptions(exact_right_angles=True)).robot
    from_mjcf = convert(mjcf_from_urdf(urdf, tmp_path), ImportOptions()).robot
    assert [(link.joint, link.alpha, link.theta) for link in from_urdf.links] == \
        [(link.joint, link.alpha, link.theta) for link in from_mjcf.links]
    lengths = [[(link.a, link.d) for link in robot.links] for robot in (from_urdf, from_mjcf)]
    np.testing.assert_allclose(lengths[0], lengths[1], rtol=1e-15, atol=1e-16)  # different arithmetic, same lengths


@pytest.mark.parametrize("urdf", sorted(path.relative_to(ROBOTS_SHARE).as_posix() for path in ROBOTS_SHARE.rglob("*.urdf")))
def test_every_urdf_example_robot_data_ships_reads_into_a_tree(urdf):
    """The parser (yourdfpy, with the checks around it) reads all of them, humanoids, hands and
    quadrupeds included; ur3.urdf is an empty <robot> (no name, no links)."""
    if urdf.endswith("/ur3.urdf"):
        with pytest.raises(RobotFileError, match="no links|has no name"):
            read_tree(ROBOTS_SHARE / urdf)
        return
    tree = read_tree(ROBOTS_SHARE / urdf)
    assert tree.root in tree.links and len(tree.joints) == len(tree.links) - 1
