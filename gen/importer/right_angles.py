"""Right angles that a source file rounds, and what the rounding does to the torques.

Vendor files often write pi/2 to 12 digits (the UR URDFs' 1.57079632679, 4.9e-12 short), or
MJCF quaternions to 6. The conversion follows the file: the model is what the file says, and
its DH table then has angles like 1.5707963267899 where the vendor meant an exact right angle
(costing the generated code its exact zeros). A joint or inertial rotation whose matrix is
within RIGHT_ANGLE_ROUNDING of a signed permutation, but farther from it than round-off, is a
rounded right angle: `rounded_rotations` lists them, the conversion warns, and measures with
`torque_change` how far reading them exactly (`exact_right_angles`, the option
--exact-right-angles) moves the torques. The double nearest pi/2 (1.5707963267948966, whose
cos is 6.1e-17) is round-off, not rounding: the DH table has the exact angle either way.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gen import recursive
from gen.importer.tree import Inertial, Tree, joint_element, link_element
from gen.robot import Robot
from gen.symbolic import Backend

ROUNDOFF = 1e-14
"""Relative size below which a difference is floating-point round-off (the conversion's
arithmetic and the double nearest a decimal); such values are written exactly."""
RIGHT_ANGLE_ROUNDING = 1e-4  # entries of a rotation at most this far from 0 and +-1: a rounded right angle
SIGNIFICANT = 1e-12  # torque changes above this (relative) are reported joint by joint
STATES = 20

FLOATS = Backend(name="float", matrix=np.array, zeros=np.zeros, sin=math.sin, cos=math.cos, constant=float,
                 symbols=lambda prefix, n: None, trace=np.trace)
"""gen.recursive's algorithms evaluated on Python floats."""


def _nearest_right_angle(rotation: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The signed permutation with det +1 nearest `rotation` and the largest entry difference,
    if that is a rounding (between ROUNDOFF and RIGHT_ANGLE_ROUNDING)."""
    exact = np.round(rotation)
    deviation = float(np.abs(rotation - exact).max())
    if not ROUNDOFF < deviation <= RIGHT_ANGLE_ROUNDING:
        return None
    if not (np.abs(exact).sum(axis=0) == 1).all() or round(float(np.linalg.det(exact))) != 1:
        return None
    return exact + 0.0, deviation


def rounded_rotations(tree: Tree) -> list[tuple[str, float]]:
    """(element, largest entry difference) of every rounded right angle of `tree`."""
    found = []
    for joint in tree.joints.values():
        hit = _nearest_right_angle(joint.origin[:3, :3])
        if hit is not None:
            found.append((joint_element(joint.name) + ".origin", hit[1]))
    for link, inertial in tree.links.items():
        hit = _nearest_right_angle(inertial.origin[:3, :3]) if inertial is not None else None
        if hit is not None:
            found.append((link_element(link) + ".inertial.origin", hit[1]))
    return found


def exact_right_angles(tree: Tree) -> Tree:
    """`tree` with every rounded right angle replaced by the exact one."""
    def exact(transform: np.ndarray) -> np.ndarray:
        hit = _nearest_right_angle(transform[:3, :3])
        if hit is None:
            return transform
        result = transform.copy()
        result[:3, :3] = hit[0]
        return result

    joints = {name: replace(joint, origin=exact(joint.origin)) for name, joint in tree.joints.items()}
    links = {name: None if inertial is None else Inertial(inertial.mass, exact(inertial.origin), inertial.tensor)
             for name, inertial in tree.links.items()}
    parent_joint = {child: joints[joint.name] for child, joint in tree.parent_joint.items()}
    children = {link: [joints[joint.name] for joint in items] for link, items in tree.children.items()}
    return replace(tree, joints=joints, links=links, parent_joint=parent_joint, children=children)


def torques(robot: Robot, q, qd, qdd) -> np.ndarray:
    """tau(q, qd, qdd) of `robot` (gen.recursive's Newton-Euler on floats)."""
    joints, _ = recursive.chain(robot)
    bodies = recursive.link_inertias(robot, robot.standard_parameters())
    states = recursive.joint_states(robot, joints, [float(v) for v in q], FLOATS)
    return np.array(recursive.inverse_dynamics(states, bodies, [float(v) for v in qd], [float(v) for v in qdd],
                                               tuple(robot.gravity)), dtype=float)


def torque_change(robot: Robot, other: Robot) -> tuple[float, list[int]]:
    """The largest relative torque difference ||tau - tau_other|| / ||tau|| of the two robots
    (same joints) over STATES seeded random states, and the joints (1-based) whose torque moves
    by more than SIGNIFICANT of ||tau|| at some state."""
    rng = np.random.default_rng(0)
    low = np.array([link.limits[0] if link.limits else -math.pi for link in robot.links])
    high = np.array([link.limits[1] if link.limits else math.pi for link in robot.links])
    largest, joints = 0.0, set()
    for _ in range(STATES):
        q, qd, qdd = rng.uniform(low, high), rng.uniform(-2, 2, robot.ndof), rng.uniform(-5, 5, robot.ndof)
        tau, tau_other = torques(robot, q, qd, qdd), torques(other, q, qd, qdd)
        scale = max(float(np.linalg.norm(tau)), 1e-300)
        difference = np.abs(tau - tau_other) / scale
        largest = max(largest, float(difference.max()))
        joints.update(int(j) + 1 for j in np.flatnonzero(difference > SIGNIFICANT))
    return largest, sorted(joints)
