"""Frame kinematics on CasADi SX: the pose of every link frame and of the tool frame, the tool's
geometric Jacobian in the base frame and in the tool frame, and Jdot qd.

Poses are the products ^0T_i = ^0T_1 ... ^{i-1}T_i of the DH link transforms of gen.geometry
(thesis eq. 9, in the robot file's convention), and the tool's ^0T_t = ^0T_N T_tool with the
robot file's fixed [tool] transform (gen.robot.Tool). SX folds the exact zeros and ones of the
DH rotations, so a product costs only its non-trivial entries.

The geometric Jacobian (Siciliano, Sciavicco, Villani & Oriolo, "Robotics: Modelling, Planning
and Control", 2009, eq. 3.30) maps qd to the tool's velocity, linear (of the tool origin) over
angular, both in base-frame axes: column j is (z_a x (p_t - p_a), z_a) for a revolute joint and
(z_a, 0) for a prismatic one, z_a and p_a the axis and origin of the frame joint j moves along
(gen.kinematics.axis_frame: frame j-1 in standard DH, frame j in modified DH). In the tool frame
both halves are rotated by R_t^T (Pinocchio's LOCAL; the base-frame form is its
LOCAL_WORLD_ALIGNED). Jdot qd = d/dt (J qd) at qdd = 0, the tool's classical acceleration
(d^2 p_t/dt^2, d omega/dt) when the joints do not accelerate, so that the tool's acceleration
is J qdd + Jdot qd: the directional derivative of J(q) qd along qd, by forward-mode
algorithmic differentiation of the SX graph (ca.jtimes).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from gen.geometry import link_transforms
from gen.kinematics import axis_frame
from gen.robot import Robot
from gen.symbolic import CASADI


def tool_transform(robot: Robot) -> ca.SX:
    """The constant 4x4 T_tool of the robot file's [tool] (the identity without one)."""
    rotation = robot.tool.rotation()
    return ca.SX(ca.DM([[*rotation[r], robot.tool.xyz[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]))


def link_poses(robot: Robot, q: Any) -> list[ca.SX]:
    """[^0T_1, ..., ^0T_N] at q (4x4 each)."""
    poses, pose = [], None
    for transform in link_transforms(robot, q, CASADI):
        pose = transform if pose is None else _product(pose, transform)
        poses.append(pose)
    return poses


def tool_pose(robot: Robot, q: Any, poses: list[ca.SX] | None = None) -> ca.SX:
    """^0T_t = ^0T_N T_tool (`poses`: link_poses(robot, q), if already built)."""
    poses = link_poses(robot, q) if poses is None else poses
    return _product(poses[-1], tool_transform(robot))


def tool_jacobian(robot: Robot, q: Any) -> tuple[ca.SX, ca.SX]:
    """(^0T_t, J): the tool pose and its 6 x N geometric Jacobian in base-frame axes, rows
    (v_x, v_y, v_z, w_x, w_y, w_z) of the tool origin's velocity and the tool's angular velocity."""
    poses = link_poses(robot, q)
    tool = tool_pose(robot, q, poses)
    origin = tool[:3, 3]
    base = ca.SX.eye(4)
    columns = []
    for j, link in enumerate(robot.links, start=1):
        frame = axis_frame(robot.convention, j)
        axis_pose = base if frame == 0 else poses[frame - 1]
        z, p = axis_pose[:3, 2], axis_pose[:3, 3]
        columns.append(ca.vertcat(ca.cross(z, origin - p), z) if link.revolute else ca.vertcat(z, ca.SX.zeros(3)))
    return tool, ca.horzcat(*columns)


def in_tool_frame(tool: ca.SX, jacobian: ca.SX) -> ca.SX:
    """The Jacobian's linear and angular halves in tool-frame axes: R_t^T times each."""
    rotation = tool[:3, :3].T
    return ca.vertcat(rotation @ jacobian[:3, :], rotation @ jacobian[3:, :])


def jacobian_derivative_times_velocity(jacobian: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """Jdot qd = (dJ/dq . qd) qd, the directional derivative of J(q) qd along qd (forward mode)."""
    return ca.jtimes(jacobian @ qd, q, qd)


def _product(a: ca.SX, b: ca.SX) -> ca.SX:
    """The product of two homogeneous transforms, the constant last row kept exact."""
    rotation = a[:3, :3] @ b[:3, :3]
    translation = a[:3, :3] @ b[:3, 3] + a[:3, 3]
    return ca.vertcat(ca.horzcat(rotation, translation), ca.SX(ca.DM([[0.0, 0.0, 0.0, 1.0]])))
