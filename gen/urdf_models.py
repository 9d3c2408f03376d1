"""Vendor URDFs from example-robot-data as Pinocchio models: the Panda arm (hand and fingers
removed, so that nothing is merged into link 7) and the UR5 (its right angles exact): the
robots of gen/robots/{panda,ur5}.toml, which `python -m gen convert` writes from the same URDFs
with `--tip panda_link8 --remove panda_hand` and `--exact-right-angles`.

Used by the benchmark (gen.bench_models) and by the tests' Pinocchio reference
(tests/pinocchio_reference.py). It imports nothing from gen: a reference built on it stays
independent of the generator (Pinocchio's parser, the file's text edited with ElementTree).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pinocchio as pin

ROBOTS_SHARE = Path(pin.__file__).parents[4] / "share" / "example-robot-data" / "robots"
PANDA_URDF = ROBOTS_SHARE / "panda_description" / "urdf" / "panda.urdf"
UR5_URDF = ROBOTS_SHARE / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA_HAND_LINKS = ("panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger")

# The UR URDFs write the joint-origin angles pi/2 and pi to 12 significant digits
# (1.57079632679 is 4.9e-12 short of pi/2), which alone moves the UR5's torques by ~2e-11
# relative; these are the exact angles the vendor means (the DH table's alpha = pi/2).
ROUNDED_ANGLES = {
    "1.57079632679": repr(math.pi / 2), "-1.57079632679": repr(-math.pi / 2),
    "3.14159265359": repr(math.pi), "-3.14159265359": repr(-math.pi),
}


def urdf_text_without(urdf: Path, removed_links: tuple[str, ...]) -> str:
    """The URDF's XML with the named links and every joint touching them removed, and the
    12-digit angles of joint origins (`rpy`) replaced by full-precision ones (ROUNDED_ANGLES)."""
    root = ElementTree.parse(urdf).getroot()
    for origin in root.iter("origin"):
        if origin.get("rpy"):
            origin.set("rpy", " ".join(ROUNDED_ANGLES.get(v, v) for v in origin.get("rpy").split()))
    for element in list(root):
        if element.tag == "link" and element.get("name") in removed_links:
            root.remove(element)
        elif element.tag == "joint" and (
            element.find("parent").get("link") in removed_links
            or element.find("child").get("link") in removed_links
        ):
            root.remove(element)
    return ElementTree.tostring(root, encoding="unicode")


def urdf_model(urdf: Path, removed_links: tuple[str, ...] = ()) -> pin.Model:
    """Pinocchio's own URDF parser on the vendor file (fixed-joint children are merged into
    their parent body, which is why the Panda hand must be removed before parsing)."""
    return pin.buildModelFromXML(urdf_text_without(urdf, removed_links))


def panda_arm_urdf_model() -> pin.Model:
    """The Panda's 7 arm links and joints, without hand and fingers."""
    return urdf_model(PANDA_URDF, PANDA_HAND_LINKS)


def ur5_urdf_model() -> pin.Model:
    """The UR5 as its URDF describes it."""
    return urdf_model(UR5_URDF)
