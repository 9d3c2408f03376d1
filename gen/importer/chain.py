"""Tree -> Chain: the serial chain from a base link to a tip link, with everything the chain's
joints move merged into its links.

- The chain is the path from `base` (default: the root link) to `tip` (default: the child of the
  deepest moving joint, if all moving joints below the base lie on one path; otherwise the tree
  branches and a tip must be named). Its moving joints become DH rows; they must be revolute,
  continuous or prismatic and must not mimic another joint.
- `locks` fix joints at a value (a joint that mimics a locked joint follows it:
  q = multiplier * value + offset); `removed` links are cut off with everything below them.
- Link i of the chain is the child of moving joint i plus every link rigidly attached to it
  (fixed and locked joints, side branches, and past the tip): their masses, COMs and tensors
  are merged exactly (parallel-axis theorem). A moving joint there is refused unless locked.
  Links without inertial data are massless, but the last joint must move one that has some
  (an explicit zero mass is an idealisation the robot file warns about; a missing one is an
  omission).
- What hangs off the links before the first moving joint belongs to the fixed base and plays no
  part in the dynamics (the other arm of a dual-arm robot, a mobile base's wheels).
- `tool` names the tool frame: a link (or, in MJCF, a body or a site) reached from the tip only
  through fixed joints (or joints fixed by --lock), possibly through links --remove cuts off
  (the Panda's hand TCP hangs below the removed hand); its pose becomes the robot file's [tool].
- Everything is expressed in the base link's frame with every chain joint at 0 and every locked
  joint at its value; gravity too (the placement of the base below the root, with the joints on
  the way at their locked value or 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gen.importer.tree import MOVING, Joint, Tree, check_semi_definite, joint_element, link_element
from gen.robot import RobotFileWarning


@dataclass(frozen=True)
class Body:
    """Mass properties in the base frame: mass, COM, tensor about the COM (base axes); the
    links merged into it."""

    mass: float
    com: np.ndarray
    tensor: np.ndarray
    links: tuple[str, ...]


@dataclass(frozen=True)
class ChainJoint:
    """A moving joint of the chain: its frame (4x4; the origin is on the axis) and unit axis
    in the base frame at the zero configuration, and the link it moves."""

    joint: Joint
    frame: np.ndarray
    axis: np.ndarray
    body: Body

    @property
    def revolute(self) -> bool:
        return self.joint.kind != "prismatic"


@dataclass(frozen=True)
class ChainTool:
    """The tool frame: its name, the fixed joints from the tip to it, and its pose (4x4) in the
    base frame at the zero configuration."""

    name: str
    joints: tuple[str, ...]
    frame: np.ndarray


@dataclass(frozen=True)
class Chain:
    tree: Tree
    base: str
    tip: str
    gravity: np.ndarray
    joints: tuple[ChainJoint, ...]
    locked: dict[str, float]
    removed: tuple[str, ...]
    warnings: tuple[RobotFileWarning, ...]
    tool: ChainTool | None = None


def select_chain(tree: Tree, base: str | None = None, tip: str | None = None, locks: dict[str, float] | None = None,
                 removed: tuple[str, ...] = (), tool: str | None = None) -> Chain:
    """The chain from `base` to `tip` (module docstring); RobotFileError naming the element."""
    warnings: list[RobotFileWarning] = list(tree.warnings)
    base = tree.root if base is None else base
    _known_link(tree, base, "--base")
    cut = _cut(tree, base, removed)
    locked = _locked(tree, dict(locks or {}), warnings)

    def moving(joint: Joint) -> bool:
        return joint.moving and joint.name not in locked and joint.child not in cut

    if tip is None:
        tip = _deepest_tip(tree, base, cut, moving)
    _known_link(tree, tip, "--tip")
    if tip in cut:
        raise tree.error(link_element(tip), "is removed (--remove) and cannot be the tip")
    path = tree.path(base, tip)
    if path is None:
        raise tree.error(link_element(tip), f"is not below the base link {base!r} (--tip must be below --base)")
    chain_joints = [joint for joint in path if moving(joint)]
    if not chain_joints:
        raise tree.error(link_element(tip), f"no moving joint between {base!r} and {tip!r}")
    for joint in chain_joints:
        _check_chain_joint(tree, joint)
    poses = _poses(tree, base, cut, locked)
    bodies = _bodies(tree, chain_joints, cut, poses, moving, locked)
    if not bodies[-1].links:
        last = chain_joints[-1]
        raise tree.error(link_element(last.child), f"has no <inertial>, nor has anything joint {last.name!r} moves: "
                                                   "the joint would move no mass (give the link its inertial, or "
                                                   "end the chain before the joint)")
    _check_couplings(tree, chain_joints, bodies)
    gravity = _base_rotation(tree, base, locked, warnings).T @ tree.gravity
    joints = tuple(ChainJoint(joint, poses[joint.child], poses[joint.child][:3, :3] @ joint.axis, body)
                   for joint, body in zip(chain_joints, bodies))
    chain_tool = _tool(tree, tip, tool, poses[tip], locked) if tool is not None else None
    return Chain(tree, base, tip, gravity, joints, locked, tuple(removed), tuple(warnings), chain_tool)


def _tool(tree: Tree, tip: str, name: str, tip_pose: np.ndarray, locked: dict[str, float]) -> ChainTool:
    """The tool frame `name` (module docstring): a link, or a frame the source names on a link
    (Tree.frames: an MJCF site, or a body whose link frame sits at its joint's anchor)."""
    link, offset = tree.frames.get(name, (name, np.eye(4)))
    if link not in tree.links:
        kind = "link" if tree.format == "URDF" else "body or site"
        raise tree.error("--tool", f"no {kind} named {name!r} in the file")
    path = tree.path(tip, link)
    if path is None:
        raise tree.error("--tool", f"{name!r} is not below the tip {tip!r}: the tool frame must hang off the chain's "
                                   "last link through fixed joints")
    pose = tip_pose
    for joint in path:
        if joint.moving and joint.name not in locked:
            raise tree.error("--tool", f"{name!r} is reached from the tip {tip!r} through {joint.kind} joint "
                                       f"{joint.name!r}: the tool frame must be fixed to the chain's last link (lock "
                                       f"the joint with --lock {joint.name}=VALUE, or make {joint.child!r} the tip)")
        pose = pose @ joint.origin @ joint.motion(locked.get(joint.name, 0.0))
    return ChainTool(name, tuple(joint.name for joint in path), pose @ offset)


def _known_link(tree: Tree, link: str, option: str) -> None:
    if link not in tree.links:
        raise tree.error(option, f"no link named {link!r} in the file")


def _cut(tree: Tree, base: str, removed: tuple[str, ...]) -> set[str]:
    cut: set[str] = set()
    for link in removed:
        _known_link(tree, link, "--remove")
        if link == base or link in _ancestors(tree, base):
            raise tree.error("--remove", f"link {link!r} is the base or above it")
        cut.update(tree.subtree(link))
    return cut


def _ancestors(tree: Tree, link: str) -> list[str]:
    joints = tree.path(tree.root, link) or []
    return [joint.parent for joint in joints]


def _locked(tree: Tree, locks: dict[str, float], warnings: list[RobotFileWarning]) -> dict[str, float]:
    """The locked joints and values; joints that mimic a locked joint follow it."""
    for name, value in locks.items():
        joint = tree.joints.get(name)
        if joint is None:
            raise tree.error("--lock", f"no joint named {name!r} in the file")
        if joint.kind not in MOVING:
            reason = "is fixed already" if joint.kind == "fixed" else f"is {joint.kind}: it has no single value to lock at"
            raise tree.error("--lock", f"joint {name!r} {reason}")
        if not math.isfinite(value):
            raise tree.error("--lock", f"joint {name!r}: the value must be finite, got {value}")
        if joint.limits and not joint.limits[0] <= value <= joint.limits[1]:
            warnings.append(RobotFileWarning(str(tree.source), joint_element(name),
                                             f"locked at {value:g}, outside its limits {list(joint.limits)}"))
    followed = True
    while followed:
        followed = False
        for joint in tree.joints.values():
            if joint.mimic and joint.name not in locks and joint.mimic.joint in locks and joint.kind in MOVING:
                locks[joint.name] = joint.mimic.multiplier * locks[joint.mimic.joint] + joint.mimic.offset
                followed = True
    return locks


def _deepest_tip(tree: Tree, base: str, cut: set[str], moving) -> str:
    """The child of the deepest moving joint below `base`, if every moving joint there lies on
    the path to it; otherwise the tree branches and --tip is needed."""
    below = [tree.parent_joint[link] for link in tree.subtree(base)[1:] if link not in cut]
    candidates = [joint for joint in below if moving(joint)]
    if not candidates:
        raise tree.error(link_element(base), "no moving joint below the base link")
    depth = {joint.name: len(tree.path(base, joint.child)) for joint in candidates}
    deepest = max(candidates, key=lambda joint: depth[joint.name])
    on_path = {joint.name for joint in tree.path(base, deepest.child)}
    stray = next((joint for joint in candidates if joint.name not in on_path), None)
    if stray is not None:
        raise tree.error(
            "--tip", f"the tree branches: moving joints {deepest.name!r} and {stray.name!r} are on different branches; "
                     "name the chain's last link with --tip LINK (and lock or remove the joints off it)")
    return deepest.child


def _check_chain_joint(tree: Tree, joint: Joint) -> None:
    where = joint_element(joint.name)
    if joint.kind not in MOVING:
        raise tree.error(where, f"is {joint.kind} and on the chain: a DH row is a revolute, continuous or prismatic "
                                "joint (lock it, or choose --base below it)")
    if joint.mimic is not None:
        raise tree.error(where, f"mimics joint {joint.mimic.joint!r} and is on the chain: coupled joints are not a "
                                "serial chain (lock it with --lock, or end the chain before it)")


def _poses(tree: Tree, base: str, cut: set[str], locked: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's frame below `base` in the base frame (chain joints at 0, locked ones at their value)."""
    poses = {base: np.eye(4)}
    for link in tree.subtree(base)[1:]:
        if link in cut:
            continue
        joint = tree.parent_joint[link]
        poses[link] = poses[joint.parent] @ joint.origin @ joint.motion(locked.get(joint.name, 0.0))
    return poses


def _bodies(tree: Tree, chain_joints: list[Joint], cut: set[str], poses: dict[str, np.ndarray], moving,
            locked: dict[str, float]) -> list[Body]:
    """Link i: the links below chain joint i's child but not below chain joint i+1's, merged."""
    names = {joint.name for joint in chain_joints}
    bodies = []
    for i, joint in enumerate(chain_joints):
        stop = chain_joints[i + 1].child if i + 1 < len(chain_joints) else None
        links, pending = [], [joint.child]
        while pending:
            link = pending.pop()
            links.append(link)
            for child in reversed(tree.children[link]):
                if child.child in cut or child.child == stop or child.name in names:
                    continue
                if moving(child):
                    raise tree.error(joint_element(child.name),
                                     f"is {child.kind} and moves link {child.child!r}, which is not on the chain but is "
                                     f"carried by chain joint {joint.name!r}: lock it with --lock {child.name}=VALUE "
                                     f"or cut it off with --remove {child.child}")
                if child.mimic is not None and child.mimic.joint in names and child.name in locked:
                    raise tree.error(joint_element(child.name),
                                     f"mimics chain joint {child.mimic.joint!r}: it moves with it and cannot be locked")
                pending.append(child.child)
        bodies.append(merged(tree, links, poses))
    return bodies


def merged(tree: Tree, links: list[str], poses: dict[str, np.ndarray]) -> Body:
    """The links' combined mass, COM and tensor about that COM, in the base frame."""
    parts = []
    for link in links:
        inertial = tree.links[link]
        if inertial is None:
            continue
        check_semi_definite(tree.source, link_element(link) + ".inertial", inertial)
        frame = poses[link] @ inertial.origin
        rotation = frame[:3, :3]
        parts.append((inertial.mass, frame[:3, 3], rotation @ inertial.tensor @ rotation.T))
    mass = sum(m for m, _, _ in parts)
    com = sum((m * c for m, c, _ in parts), np.zeros(3)) / mass if mass > 0 else np.zeros(3)
    if len(parts) == 1:
        com = parts[0][1]
    tensor = np.zeros((3, 3))
    for m, c, t in parts:
        offset = c - com
        tensor = tensor + t + m * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return Body(mass, com, (tensor + tensor.T) / 2, tuple(link for link in links if tree.links[link] is not None))


def _check_couplings(tree: Tree, chain_joints: list[Joint], bodies: list[Body]) -> None:
    involved = {joint.name for joint in chain_joints} | {joint.child for joint in chain_joints}
    involved |= {link for body in bodies for link in body.links}
    for element, names in tree.couplings:
        if names & involved:
            raise tree.error(element, f"constrains {sorted(names & involved)[0]!r} of the chain: a closed loop or "
                                      "coupled joints are not a serial chain")


def _base_rotation(tree: Tree, base: str, locked: dict[str, float], warnings: list[RobotFileWarning]) -> np.ndarray:
    """The base link's orientation in the root frame (joints on the way at their locked value or 0)."""
    pose = np.eye(4)
    for joint in tree.path(tree.root, base):
        if joint.moving and joint.name not in locked:
            warnings.append(RobotFileWarning(
                str(tree.source), joint_element(joint.name),
                f"lies between the root link {tree.root!r} and the base link {base!r}: gravity is taken with it at 0 "
                f"(--lock {joint.name}=VALUE for another value)"))
        pose = pose @ joint.origin @ joint.motion(locked.get(joint.name, 0.0))
    return pose[:3, :3]
