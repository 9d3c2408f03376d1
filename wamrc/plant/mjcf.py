"""MJCF of a robot file: the MuJoCo model of the arm, built from the DH table and link inertias.

Every link becomes one MuJoCo body whose frame sits on the link's joint axis, so the hinge (or
slide) is always about/along the body's z axis at the body origin:
- standard DH (Spong, thesis eq. 10): joint i turns about z_{i-1}; the body of link i is frame
  i-1 turned by q_i, and link i's own frame i (where its COM and inertia are given) is
  ^{i-1}T_i(0) in body coordinates, because ^{i-1}T_i(q) = Rz(q) ^{i-1}T_i(0) (Tz(q) for a
  prismatic joint);
- modified DH (Craig): frame i is on joint i's axis, ^{i-1}T_i(q) = ^{i-1}T_i(0) Rz(q), so the
  body of link i is frame i at q = 0 and the inertial data is used as given.
The robot file holds the inertia TENSOR about the COM in frame-i axes; MJCF's `fullinertia`
takes the same tensor (off-diagonals are tensor entries, not products of inertia), rotated
here into body axes. Geoms are visual only (no mass, no collision).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from gen.geometry import constant_transform
from gen.robot import Robot

INTEGRATORS = ("RK4", "implicitfast", "Euler", "implicit")
FRICTION_FIELD = "wamrc_friction"  # custom numeric: d0, d1, R per joint (eq. 169), read by the callback
LINK_RADIUS = 0.03
JOINT_RADIUS = 0.045
COLOURS = ("0.55 0.58 0.62 1", "0.85 0.55 0.25 1")


@dataclass(frozen=True)
class PlantOptions:
    """Choices of the MuJoCo plant. Defaults are the thesis' plant (section 5.5.1): 100 us
    step, no joint damping, no armature, no contacts, joint limits on.

    Integrator: MuJoCo's semi-implicit Euler. It is the only choice that runs the thesis'
    600,000 steps of a 60 s rollout in a few seconds here (about 4 us per step on the 2-core
    CI machine; RK4 costs four forward passes, about 16 us). For this model (no damping, no
    actuators) "implicitfast" gives bit-identical results at 10 % more cost. Against RK4 at
    the same 100 us step the sampled joint angles differ by at most about 1.5e-4 rad; the
    tables' int |u| by < 0.03 %, their int |e| by 1-2 % for RC and up to 8 % for CT with D0 and
    no friction (whose error is only the zero-order-hold residue), and every conclusion of
    Tables 2-5 comes out the same. `python -m wamrc tables` reports that check, and the
    commands take --integrator RK4 for the accurate, 4x slower plant."""

    timestep: float = 1e-4
    integrator: str = "Euler"
    joint_limits: bool = True
    rotor_inertia: bool = False
    visual: bool = True

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator: unknown value {self.integrator!r} (expected one of {list(INTEGRATORS)})")
        if not self.timestep > 0.0:
            raise ValueError(f"timestep: must be positive, got {self.timestep}")


@dataclass(frozen=True)
class BodyFrame:
    """Where link i's MuJoCo body sits and where its DH frame i is, as 4x4 transforms."""

    parent_from_body: np.ndarray  # body pose in the parent body at q = 0
    body_from_link: np.ndarray  # DH frame i in body coordinates
    next_joint_path: tuple[np.ndarray, ...]  # polyline (body coords) to the next joint's origin


def body_frames(robot: Robot) -> list[BodyFrame]:
    """The MuJoCo body frame of every link (see the module docstring)."""
    at_zero = [constant_transform(link, robot.convention) for link in robot.links]
    frames = []
    for i, link in enumerate(robot.links):
        if robot.convention == "standard":
            parent_from_body = at_zero[i - 1] if i > 0 else np.eye(4)
            body_from_link = at_zero[i]
            # Rz(theta) Tz(d) then Tx(a): elbow at (0, 0, d), end at frame i's origin
            path = (np.array([0.0, 0.0, link.d]), at_zero[i][:3, 3])
        else:
            parent_from_body = at_zero[i]
            body_from_link = np.eye(4)
            if i + 1 < robot.ndof:
                # Rx(alpha_i) Tx(a_i) then Rz Tz(d_{i+1}): elbow at (a_i, 0, 0)
                nxt = at_zero[i + 1]
                path = (np.array([robot.links[i + 1].a, 0.0, 0.0]), nxt[:3, 3])
            else:
                path = ()
        frames.append(BodyFrame(parent_from_body, body_from_link, path))
    return frames


def _numbers(values) -> str:
    return " ".join(format(float(v), ".17g") for v in values)


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat


def _capsules(points: list[np.ndarray], colour: str) -> list[str]:
    geoms = []
    for start, end in zip(points[:-1], points[1:]):
        if np.linalg.norm(end - start) > 1e-9:
            geoms.append(f'<geom type="capsule" fromto="{_numbers(np.concatenate([start, end]))}" '
                         f'size="{LINK_RADIUS}" rgba="{colour}" class="visual"/>')
    return geoms


def mjcf(robot: Robot, options: PlantOptions = PlantOptions()) -> str:
    """The MJCF document of `robot` (a string), one body per link, see the module docstring."""
    frames = body_frames(robot)
    lines = [
        f"<mujoco model={quoteattr(robot.name)}>",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{_numbers([options.timestep])}" integrator="{options.integrator}" '
        f'gravity="{_numbers(robot.gravity)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <default>",
        '    <default class="visual"><geom contype="0" conaffinity="0" group="1"/></default>',
        "  </default>",
        '  <visual>',
        '    <global offwidth="1920" offheight="1080"/>',
        '    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>',
        '  </visual>',
    ]
    if options.visual:
        lines += [
            "  <asset>",
            '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97" rgb2="0.55 0.62 0.7" '
            'width="32" height="512"/>',
            '    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7" '
            'width="512" height="512"/>',
            '    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>',
            "  </asset>",
        ]
    lines.append("  <worldbody>")
    if options.visual:
        lines += [
            '    <light pos="1 -1 3" dir="-0.3 0.3 -1" directional="true" diffuse="0.6 0.6 0.6"/>',
            '    <geom type="plane" size="2 2 0.01" pos="0 0 -0.05" material="floor" class="visual"/>',
            f'    <geom type="cylinder" size="0.08 0.025" pos="0 0 -0.025" rgba="{COLOURS[0]}" class="visual"/>',
        ]
    indent = "    "
    for i, (link, frame) in enumerate(zip(robot.links, frames)):
        n = i + 1
        position = frame.parent_from_body[:3, 3]
        quat = _quaternion(frame.parent_from_body[:3, :3])
        lines.append(f'{indent}<body name="link{n}" pos="{_numbers(position)}" quat="{_numbers(quat)}">')
        rotation, origin = frame.body_from_link[:3, :3], frame.body_from_link[:3, 3]
        com = rotation @ np.array(link.com) + origin
        tensor = rotation @ np.array(link.inertia_tensor()) @ rotation.T
        full = (tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2])
        lines.append(f'{indent}  <inertial pos="{_numbers(com)}" mass="{_numbers([link.mass])}" '
                     f'fullinertia="{_numbers(full)}"/>')
        joint = [f'name="joint{n}"', f'type="{"hinge" if link.revolute else "slide"}"', 'axis="0 0 1"', 'pos="0 0 0"']
        if options.joint_limits and link.limits is not None:
            joint += ['limited="true"', f'range="{_numbers(link.limits)}"']
        else:
            joint.append('limited="false"')
        if options.rotor_inertia and link.rotor_inertia:
            joint.append(f'armature="{_numbers([link.rotor_inertia])}"')
        lines.append(f"{indent}  <joint {' '.join(joint)}/>")
        if options.visual:
            colour = COLOURS[n % 2]
            lines.append(f'{indent}  <geom type="sphere" size="{JOINT_RADIUS}" rgba="{colour}" class="visual"/>')
            points = [np.zeros(3), *frame.next_joint_path]
            lines += [f"{indent}  {geom}" for geom in _capsules(points, colour)]
        indent += "  "
    for _ in robot.links:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    friction = [value for link in robot.links for value in (0.0, 0.0, link.transmission or 0.0)]
    lines += ["  </worldbody>", "  <custom>",
              f'    <numeric name="{FRICTION_FIELD}" size="{len(friction)}" data="{_numbers(friction)}"/>',
              "  </custom>", "</mujoco>", ""]
    return "\n".join(lines)
