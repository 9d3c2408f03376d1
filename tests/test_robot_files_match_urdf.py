"""gen/robots/{panda,ur5}.toml are the vendor URDFs (example-robot-data 6.0) in DH form.

Checks that the committed robot files cannot drift from their sources: the DH frames are the
URDF link frames up to a constant transform (same chain, same joint angles), and mass, COM and
inertia tensor of every link equal the URDF's, re-expressed in DH frame i. Limits and effort are
the URDF's. The Panda's hand and fingers are not in link 7.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest

from gen.robot import load

URDF_MODELS = {"panda": ref.panda_arm_urdf_model, "ur5": ref.ur5_urdf_model}
# URDF link frame i seen from DH frame i. Panda: Franka's URDF frames are the modified-DH
# frames. UR5 (standard DH, frame i at link i's distal end): fixed turns by multiples of
# pi/2 and the offsets along the link, as read off ur5_robot.urdf.
EXPECTED_URDF_IN_DH = {
    "panda": [np.eye(4)] * 7,
    "ur5": [
        np.array([[-1, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]),
        np.array([[0, 0, -1, 0.425], [-1, 0, 0, 0], [0, 1, 0, 0.13585], [0, 0, 0, 1]]),
        np.array([[0, 0, -1, 0.39225], [-1, 0, 0, 0], [0, 1, 0, 0.01615], [0, 0, 0, 1]]),
        np.array([[1, 0, 0, 0], [0, 1, 0, -0.093], [0, 0, 1, 0], [0, 0, 0, 1]]),
        np.array([[1, 0, 0, 0], [0, 0, -1, 0.09465], [0, 1, 0, 0], [0, 0, 0, 1]]),
        np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, -0.0823], [0, 0, 0, 1]]),
    ],
}
EXACT = 1e-12  # the numbers are decimal copies; only floating-point round-off may differ


@pytest.fixture(scope="module", params=sorted(URDF_MODELS))
def pair(request):
    return load(request.param), URDF_MODELS[request.param]()


def test_dh_frames_are_urdf_frames_up_to_a_constant_transform(pair):
    robot, model = pair
    assert model.nq == robot.ndof
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        for got, expected in zip(ref.urdf_to_dh_transforms(robot, model, q), EXPECTED_URDF_IN_DH[robot.name]):
            np.testing.assert_allclose(got, expected, rtol=0, atol=EXACT)


def test_inertial_data_is_the_urdf_in_dh_frames(pair):
    robot, model = pair
    for link, inertia in zip(robot.links, ref.urdf_inertias_in_dh_frames(robot, model)):
        assert link.mass == pytest.approx(inertia.mass, rel=0, abs=EXACT)
        np.testing.assert_allclose(link.com, inertia.lever, rtol=0, atol=EXACT)
        np.testing.assert_allclose(link.inertia_tensor(), inertia.inertia, rtol=0, atol=EXACT)


def test_limits_and_effort_are_the_urdf_ones(pair):
    robot, model = pair
    np.testing.assert_array_equal([link.limits[0] for link in robot.links], model.lowerPositionLimit)
    np.testing.assert_array_equal([link.limits[1] for link in robot.links], model.upperPositionLimit)
    np.testing.assert_array_equal([link.effort for link in robot.links], model.effortLimit)


def test_robot_file_gravity_is_standard():
    for name in URDF_MODELS:
        assert load(name).gravity == (0.0, 0.0, -9.81)


def test_panda_link_masses_are_the_urdf_arm_links_alone():
    """Read straight from the URDF XML (no parser merging): link i is panda_link{i} only."""
    root = ElementTree.parse(ref.PANDA_URDF).getroot()
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in root.iter("link") if link.find("inertial/mass") is not None
    }
    robot = load("panda")
    assert [link.mass for link in robot.links] == [masses[f"panda_link{i}"] for i in range(1, 8)]
    assert masses["panda_hand"] > 0.0  # what is left out is a real mass ...
    full = pin.buildModelFromUrdf(str(ref.PANDA_URDF))  # ... that the plain parser merges into joint 7
    assert full.inertias[7].mass == pytest.approx(masses["panda_link7"] + masses["panda_hand"])
    stripped = ref.panda_arm_urdf_model()
    assert stripped.nq == 7 and stripped.inertias[7].mass == masses["panda_link7"]


def test_panda_tool_is_the_urdf_hand_tcp():
    """panda.toml's [tool] is frame panda_hand_tcp of the full URDF (hand and fingers included,
    parsed by Pinocchio): at random q its pose is DH frame 7 times the tool transform."""
    robot = load("panda")
    model = pin.buildModelFromUrdf(str(ref.PANDA_URDF))
    data = model.createData()
    tcp = model.getFrameId("panda_hand_tcp")
    rng = np.random.default_rng(8)
    for _ in range(20):
        q = np.concatenate([rng.uniform(model.lowerPositionLimit[:7], model.upperPositionLimit[:7]), [0.02, 0.02]])
        pin.framesForwardKinematics(model, data, q)
        expected = ref.dh_frames(robot, q[:7])[-1] @ ref.tool_in_last_frame(robot)
        np.testing.assert_allclose(data.oMf[tcp].homogeneous, expected, rtol=0, atol=EXACT)
