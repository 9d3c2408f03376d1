"""URDF (and xacro) -> gen.importer.tree.Tree, through yourdfpy.

yourdfpy parses the URDF; this module checks what it leaves lax (it fills a missing <axis> with
1 0 0 and a missing inertia attribute with 1.0, and keeps NaN), and converts its dataclasses into
the format-neutral tree. The XML is parsed strictly first (lxml, no entity expansion beyond the
document, no network): a file that is not well-formed XML is one error, never yourdfpy's
recovering parser. A .xacro file is expanded by the `xacro` package first. URDF has no gravity:
the root link's frame is taken as z up, g = (0, 0, -9.81) m/s^2, as Pinocchio and ROS do.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np

from gen.importer.tree import MOVING, Inertial, Joint, Mimic, Tree, joint_element, link_element, tree, unit_axis
from gen.robot import RobotFileError

GRAVITY = (0.0, 0.0, -9.81)
INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def read_urdf(path: Path, raw: bytes, sha256: str) -> Tree:
    """The tree of a URDF file's bytes `raw` (or of a .xacro file, expanded first)."""
    if path.suffix.lower() == ".xacro":
        raw = _expand_xacro(path)
    root = parse_xml(path, raw)
    if root.tag != "robot":
        raise RobotFileError(path, "file", f"not a URDF: the root element is <{root.tag}>, not <robot>")
    _check_strictly(path, root)
    import yourdfpy  # imported here: it loads trimesh, which only URDF input needs

    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        robot = yourdfpy.URDF.load(io.BytesIO(raw), build_scene_graph=False, load_meshes=False,
                                   build_collision_scene_graph=False, load_collision_meshes=False).robot
    except Exception as error:  # noqa: BLE001 - any failure of the third-party parser is a bad file
        raise RobotFileError(path, "file", f"not a valid URDF ({type(error).__name__}: {error})") from None
    links = [(link.name, _inertial(path, link)) for link in robot.links]
    joints = [_joint(path, joint) for joint in robot.joints]
    return tree(path, sha256, "URDF", robot.name or "", links, joints, np.array(GRAVITY))


def parse_xml(path: Path, raw: bytes):
    """The root element of well-formed XML (lxml; entities are not expanded, nothing is fetched)."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, remove_comments=True)
    try:
        return etree.fromstring(raw, parser=parser)
    except (etree.XMLSyntaxError, ValueError) as error:
        raise RobotFileError(path, "file", f"not well-formed XML ({error})") from None


def _expand_xacro(path: Path) -> bytes:
    import xacro

    try:
        return xacro.process_file(str(path)).toxml().encode("utf-8")
    except Exception as error:  # noqa: BLE001 - xacro raises many kinds; each is a bad input file
        raise RobotFileError(path, "file", f"xacro could not expand it ({type(error).__name__}: {error})") from None


def _check_strictly(path: Path, root) -> None:
    """What yourdfpy would silently fill in: a moving joint's missing <axis>, an <inertial>
    without <mass> or <inertia> or with an inertia attribute missing; names that are missing."""
    for element in [root, *root.findall("link"), *root.findall("joint")]:
        if not element.get("name"):
            raise RobotFileError(path, f"<{element.tag}>", "has no name")
    for joint in root.findall("joint"):
        where = joint_element(joint.get("name"))
        for role in ("parent", "child"):
            item = joint.find(role)
            if item is None or not item.get("link"):
                raise RobotFileError(path, f"{where}.{role}", f"missing: <{role} link=...> is required")
        if joint.get("type") in MOVING:
            axis = joint.find("axis")
            if axis is None or axis.get("xyz") is None:
                raise RobotFileError(path, where + ".axis", f"missing: a {joint.get('type')} joint needs <axis xyz=...> "
                                                             "(URDF's default 1 0 0 is not assumed)")
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = link_element(link.get("name")) + ".inertial"
        mass = inertial.find("mass")
        if mass is None or mass.get("value") is None:
            raise RobotFileError(path, where + ".mass", "missing: <inertial> needs <mass value=...>")
        inertia = inertial.find("inertia")
        missing = [name for name in INERTIA_ATTRIBUTES if inertia is None or inertia.get(name) is None]
        if missing:
            raise RobotFileError(path, where + ".inertia", f"missing: <inertia> needs {', '.join(missing)}")


def _inertial(path: Path, link) -> Inertial | None:
    inertial = link.inertial
    if inertial is None:
        return None
    origin = np.eye(4) if inertial.origin is None else np.array(inertial.origin, dtype=float)
    return Inertial(float(inertial.mass), origin, np.array(inertial.inertia, dtype=float))


def _number(path: Path, where: str, value) -> float | None:
    if value is None:
        return None
    try:
        return float(value)
    except ValueError:
        raise RobotFileError(path, where, f"not a number: {str(value)[:40]!r}") from None


def _joint(path: Path, joint) -> Joint:
    where = joint_element(joint.name)
    kind = joint.type or ""
    origin = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
    axis = unit_axis(path, where + ".axis", np.array(joint.axis, dtype=float)) if kind in MOVING else None
    limit = joint.limit
    limits = effort = velocity = None
    if limit is not None:
        effort, velocity = limit.effort, limit.velocity
        if kind in ("revolute", "prismatic") and limit.lower is not None and limit.upper is not None:
            limits = (float(limit.lower), float(limit.upper))
    dynamics = joint.dynamics
    damping = _number(path, where + ".dynamics.damping", dynamics.damping) if dynamics else None
    friction = _number(path, where + ".dynamics.friction", dynamics.friction) if dynamics else None
    mimic = None
    if joint.mimic is not None:
        mimic = Mimic(joint.mimic.joint or "", float(joint.mimic.multiplier), float(joint.mimic.offset))
    return Joint(joint.name, kind, joint.parent, joint.child, origin, axis, limits, effort, velocity, damping,
                 friction, None, mimic)

