"""Test support: independent reference models in Pinocchio.

Two independent paths to a Pinocchio model, neither of which uses gen's geometry, kinematics or
dynamics:

* :func:`model_from_robot` builds a ``pin.Model`` from a gen Robot: joint placements from the
  DH parameters with plain numpy rotations, ``JointModelRZ`` / ``JointModelPZ``, and each link's
  ``pin.Inertia(mass, com, tensor)`` placed in its joint frame.
* :func:`gen.urdf_models.urdf_model` loads a vendor URDF from example-robot-data directly
  (``pin.buildModelFromXML``), optionally with sub-trees (the Panda's hand and fingers) removed
  from the URDF text first, so that nothing is merged into the last arm link. This part lives in
  gen.urdf_models, which imports nothing from gen, so the benchmark uses the same models.
  (tests/import_reference.py builds the references of any URDF or MJCF chain.)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gen.robot import Link, Robot
from gen.urdf_models import PANDA_URDF, panda_arm_urdf_model, ur5_urdf_model  # noqa: F401 (for the tests)


def rot_x(angle: float) -> np.ndarray:
    """The 3x3 rotation about x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """The 3x3 rotation about y."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """The 3x3 rotation about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homogeneous(rotation: np.ndarray, translation) -> np.ndarray:
    """The 4x4 transform [[R, t], [0, 1]]."""
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation, translation
    return transform


def _tx(x: float) -> np.ndarray:
    return homogeneous(np.eye(3), [x, 0.0, 0.0])


def _tz(z: float) -> np.ndarray:
    return homogeneous(np.eye(3), [0.0, 0.0, z])


def _rx(angle: float) -> np.ndarray:
    return homogeneous(rot_x(angle), np.zeros(3))


def _rz(angle: float) -> np.ndarray:
    return homogeneous(rot_z(angle), np.zeros(3))


def dh_constant_part(link: Link, convention: str) -> np.ndarray:
    """The joint-independent part of a DH row.

    Standard: ^{i-1}T_i = Rz(q) [Rz(theta) Tz(d) Tx(a) Rx(alpha)]  (Rz, Tz commute; prismatic:
    Tz(q) in front). Modified (Craig): ^{i-1}T_i = [Rx(alpha) Tx(a) Rz(theta) Tz(d)] Rz(q)
    (prismatic: Tz(q) at the end). This returns the bracket.
    """
    theta, alpha = float(link.theta), float(link.alpha)
    if convention == "standard":
        return _rz(theta) @ _tz(link.d) @ _tx(link.a) @ _rx(alpha)
    return _rx(alpha) @ _tx(link.a) @ _rz(theta) @ _tz(link.d)


def joint_motion(link: Link, q: float) -> np.ndarray:
    """The joint-dependent factor of a DH row: Rz(q) (revolute) or Tz(q) (prismatic)."""
    return _rz(q) if link.revolute else _tz(q)


def dh_frames(robot: Robot, q) -> list[np.ndarray]:
    """Base-frame poses ^0T_1 ... ^0T_N of the DH link frames, plain numpy."""
    pose, frames = np.eye(4), []
    for link, qi in zip(robot.links, q):
        constant, motion = dh_constant_part(link, robot.convention), joint_motion(link, float(qi))
        pose = pose @ (motion @ constant if robot.convention == "standard" else constant @ motion)
        frames.append(pose)
    return frames


def link_inertia(link: Link) -> pin.Inertia:
    """Link i's spatial inertia expressed in DH frame i. Pinocchio's constructor refuses a
    tensor with a negative principal moment, even one of -1e-107 (a rounded semi-definite
    tensor, which robot files may have), so the tensor is set after construction."""
    inertia = pin.Inertia(link.mass, np.array(link.com), np.zeros((3, 3)))
    inertia.inertia = np.array(link.inertia_tensor())
    return inertia


def model_from_robot(robot: Robot, inertias: list[pin.Inertia] | None = None) -> pin.Model:
    """A Pinocchio model of `robot` built directly from its DH table.

    Pinocchio's joint i frame moves with q_i. Standard DH: joint i sits at DH frame i-1 (its
    axis is z_{i-1}); the placement of joint i in joint i-1's frame is link i-1's constant part,
    and link i's inertia (given in frame i = joint frame * constant part) is moved into the joint
    frame by that constant part. Modified DH: joint i's frame is DH frame i, its placement in
    joint i-1's frame is the constant part, and the inertia is used as it is.
    `inertias` overrides the robot file's inertias (each expressed in DH frame i).
    """
    inertias = inertias if inertias is not None else [link_inertia(link) for link in robot.links]
    model = pin.Model()
    model.name = robot.name
    model.gravity.linear = np.array(robot.gravity, dtype=float)
    parent, previous_constant = 0, np.eye(4)
    for i, (link, inertia) in enumerate(zip(robot.links, inertias), start=1):
        constant = dh_constant_part(link, robot.convention)
        placement = previous_constant if robot.convention == "standard" else constant
        joint = pin.JointModelRZ() if link.revolute else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, pin.SE3(placement), f"joint{i}")
        model.appendBodyToJoint(parent, dh_frame_in_joint_frame(robot, i - 1).act(inertia), pin.SE3.Identity())
        previous_constant = constant
    return model


def dh_frame_in_joint_frame(robot: Robot, index: int) -> pin.SE3:
    """DH frame i (0-based `index`) in the frame of Pinocchio's joint i of `model_from_robot`:
    the link's constant DH part for standard DH, the identity for modified DH."""
    link = robot.links[index]
    return pin.SE3(dh_constant_part(link, robot.convention)) if robot.convention == "standard" else pin.SE3.Identity()


def tool_in_last_frame(robot: Robot) -> np.ndarray:
    """The robot file's [tool] as a 4x4 transform in the last DH frame: Tr(xyz) Rz(yaw) Ry(pitch)
    Rx(roll) (URDF's origin convention), from the angles as floats and numpy rotations."""
    roll, pitch, yaw = (float(angle) for angle in robot.tool.rpy)
    return homogeneous(rot_z(yaw) @ rot_y(pitch) @ rot_x(roll), robot.tool.xyz)


def add_frames(model: pin.Model, robot: Robot) -> tuple[list[int], int]:
    """Operational frames on `model_from_robot(robot)`: one at each DH frame i (on joint i) and
    the tool frame (on the last joint, the last DH frame times `tool_in_last_frame`); returns
    their ids (link frames, tool). Call before createData."""
    links = [model.addFrame(pin.Frame(f"dh{i + 1}", i + 1, 0, dh_frame_in_joint_frame(robot, i), pin.FrameType.OP_FRAME))
             for i in range(robot.ndof)]
    last = dh_frame_in_joint_frame(robot, robot.ndof - 1).homogeneous @ tool_in_last_frame(robot)
    tool = model.addFrame(pin.Frame("tool", robot.ndof, 0, pin.SE3(last), pin.FrameType.OP_FRAME))
    return links, tool
