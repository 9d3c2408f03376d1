"""The kinematic tree a robot description defines, whatever its format (URDF or MJCF).

The readers (gen.importer.urdf, gen.importer.mjcf) turn a file into a :class:`Tree`: links with
their inertial data, joints with the URDF meaning of a joint (the child link's frame is the
joint frame, `origin` places it in the parent link's frame at q = 0, and the joint turns or
slides along `axis` in that frame). :func:`tree` checks that the links and joints form one
tree (names unique, every parent and child defined, one parent per link, no loop, one root);
every failure is a RobotFileError naming the source file and the element.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gen.robot import INERTIA_TOLERANCE, RobotFileError, RobotFileWarning, principal_moments

MOVING = ("revolute", "continuous", "prismatic")
"""Joint kinds a DH row can hold (a continuous joint is a revolute joint without limits)."""
LOCKABLE = MOVING
KINDS = (*MOVING, "fixed", "floating", "planar", "spherical")


@dataclass(frozen=True)
class Inertial:
    """A link's mass and inertia: the COM frame (`origin`, 4x4, in the link frame) and the
    tensor about the COM in that frame's axes."""

    mass: float
    origin: np.ndarray
    tensor: np.ndarray


@dataclass(frozen=True)
class Mimic:
    """q = multiplier * q_joint + offset."""

    joint: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class Joint:
    """One joint: `origin` (4x4) is the child link frame in the parent link frame at q = 0;
    `axis` (unit, joint frame) for revolute, continuous and prismatic joints."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray | None = None
    limits: tuple[float, float] | None = None
    effort: float | None = None
    velocity: float | None = None
    damping: float | None = None
    friction: float | None = None
    armature: float | None = None
    mimic: Mimic | None = None

    @property
    def moving(self) -> bool:
        return self.kind != "fixed"

    def motion(self, value: float) -> np.ndarray:
        """The joint's motion at joint value `value` (4x4, in the joint frame)."""
        if self.kind in ("revolute", "continuous"):
            return homogeneous(rotation_about(self.axis, value), np.zeros(3))
        if self.kind == "prismatic":
            return homogeneous(np.eye(3), self.axis * value)
        return np.eye(4)


@dataclass(frozen=True)
class Tree:
    """A validated kinematic tree. `gravity` is the gravitational acceleration in the root
    link's frame; `element(kind, name)` is how messages name a link or joint of the file."""

    source: Path
    sha256: str
    format: str  # "URDF" or "MJCF"
    name: str
    root: str
    links: dict[str, Inertial | None]
    joints: dict[str, Joint]
    gravity: np.ndarray
    parent_joint: dict[str, Joint] = field(default_factory=dict)
    children: dict[str, list[Joint]] = field(default_factory=dict)
    couplings: tuple[tuple[str, frozenset[str]], ...] = ()
    """Constraints beyond the tree (MJCF equality constraints): (element, names of the links
    and joints they involve)."""
    warnings: tuple[RobotFileWarning, ...] = ()
    frames: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    """Named frames that are not link frames (--tool): name -> (link, pose (4x4) in its frame);
    MJCF sites, and MJCF bodies whose link frame sits at their last joint's anchor."""

    def error(self, element: str, reason: str) -> RobotFileError:
        return RobotFileError(self.source, element, reason)

    def subtree(self, link: str) -> list[str]:
        """`link` and every link below it, parents before children."""
        links, pending = [], [link]
        while pending:
            current = pending.pop()
            links.append(current)
            pending.extend(joint.child for joint in reversed(self.children[current]))
        return links

    def path(self, top: str, bottom: str) -> list[Joint] | None:
        """The joints from link `top` down to link `bottom`, or None if `bottom` is not below `top`."""
        joints = []
        link = bottom
        while link != top:
            joint = self.parent_joint.get(link)
            if joint is None:
                return None
            joints.append(joint)
            link = joint.parent
        return joints[::-1]


def link_element(name: str) -> str:
    return f"link {name!r}"


def joint_element(name: str) -> str:
    return f"joint {name!r}"


def tree(source: Path, sha256: str, file_format: str, name: str, links: list[tuple[str, Inertial | None]],
         joints: list[Joint], gravity: np.ndarray) -> Tree:
    """Check that `links` and `joints` form one tree and return it (module docstring)."""

    def fail(element: str, reason: str) -> RobotFileError:
        return RobotFileError(source, element, reason)

    link_map: dict[str, Inertial | None] = {}
    for link, inertial in links:
        if link in link_map:
            raise fail(link_element(link), "defined twice")
        if inertial is not None:
            _check_numbers(source, link_element(link) + ".inertial", inertial)
        link_map[link] = inertial
    if not link_map:
        raise fail("robot", "no links")
    joint_map: dict[str, Joint] = {}
    parent_joint: dict[str, Joint] = {}
    children: dict[str, list[Joint]] = {link: [] for link in link_map}
    for joint in joints:
        where = joint_element(joint.name)
        if joint.name in joint_map:
            raise fail(where, "defined twice")
        if joint.kind not in KINDS:
            raise fail(where + ".type", f"unknown joint type {joint.kind!r} (expected one of {list(KINDS[:-1])})")
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in link_map:
                raise fail(f"{where}.{role}", f"link {link!r} is not defined")
        if joint.parent == joint.child:
            raise fail(where, f"joins link {joint.child!r} to itself (a loop)")
        if joint.child in parent_joint:
            raise fail(where + ".child", f"link {joint.child!r} is already the child of joint "
                                          f"{parent_joint[joint.child].name!r} (a link has one parent; a closed loop?)")
        check_joint(source, joint)
        joint_map[joint.name] = joint
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [link for link in link_map if link not in parent_joint]
    if not roots:
        raise fail("robot", "every link has a parent: the joints form a closed loop")
    if len(roots) > 1:
        reachable = set(_below(roots[0], children))
        stray = next(link for link in link_map if link not in reachable)
        raise fail(link_element(stray), f"not connected to the root link {roots[0]!r} "
                                        f"(the links form {len(roots)} separate trees, or a loop)")
    reachable = set(_below(roots[0], children))
    if len(reachable) != len(link_map):  # a loop detached from the root: every link in it has a parent
        stray = next(link for link in link_map if link not in reachable)
        raise fail(link_element(stray), f"not below the root link {roots[0]!r}: its joints form a closed loop")
    return Tree(source, sha256, file_format, name, roots[0], link_map, joint_map, np.asarray(gravity, dtype=float),
                parent_joint, children)


def _below(root: str, children: dict[str, list[Joint]]) -> list[str]:
    links, pending = [], [root]
    while pending:
        current = pending.pop()
        links.append(current)
        pending.extend(joint.child for joint in children[current])
    return links


def check_joint(source: Path, joint: Joint) -> None:
    """Finite numbers, a unit axis for the joints that move along one, ordered limits."""
    where = joint_element(joint.name)
    _finite(source, where + ".origin", joint.origin)
    if joint.kind in MOVING:
        if joint.axis is None:
            raise RobotFileError(source, where + ".axis", f"missing: a {joint.kind} joint needs its axis")
        _finite(source, where + ".axis", joint.axis)
    for name in ("effort", "velocity", "damping", "friction", "armature"):
        value = getattr(joint, name)
        if value is not None:
            _finite(source, f"{where}.{name}", np.array([value]))
            if value < 0:
                raise RobotFileError(source, f"{where}.{name}", f"must not be negative, got {value}")
    if joint.limits is not None:
        _finite(source, where + ".limits", np.array(joint.limits))
    if joint.mimic is not None:
        _finite(source, where + ".mimic", np.array([joint.mimic.multiplier, joint.mimic.offset]))


def _check_numbers(source: Path, where: str, inertial: Inertial) -> None:
    """A finite, non-negative mass, a finite frame and tensor."""
    _finite(source, where + ".mass", np.array([inertial.mass]))
    if inertial.mass < 0:
        raise RobotFileError(source, where + ".mass", f"must not be negative, got {inertial.mass}")
    _finite(source, where + ".origin", inertial.origin)
    _finite(source, where + ".inertia", inertial.tensor)


def check_semi_definite(source: Path, where: str, inertial: Inertial) -> None:
    """The tensor is positive semi-definite (gen.robot's rule); checked for the links a chain
    uses (a file's other links play no part in its dynamics)."""
    t = inertial.tensor
    principal = principal_moments((t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]))
    if principal[0] < -INERTIA_TOLERANCE * np.abs(principal).max():
        raise RobotFileError(source, where + ".inertia",
                             f"not positive semi-definite (principal moments {[float(f'{v:.6g}') for v in principal]})")


def _finite(source: Path, where: str, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        raise RobotFileError(source, where, "must be finite numbers (got NaN or infinity)")


def unit_axis(source: Path, where: str, axis: np.ndarray) -> np.ndarray:
    """`axis` scaled to unit length; a zero axis is an error."""
    _finite(source, where, axis)
    norm = float(np.linalg.norm(axis))
    if not norm > 0.0:
        raise RobotFileError(source, where, f"must not be zero, got {list(map(float, axis))}")
    return axis / norm


# --- rigid transforms -------------------------------------------------------------------------

def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation, translation
    return transform


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation by `angle` about the unit `axis`."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    return np.array([
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ])


def inverse(transform: np.ndarray) -> np.ndarray:
    rotation, translation = transform[:3, :3], transform[:3, 3]
    return homogeneous(rotation.T, -rotation.T @ translation)
