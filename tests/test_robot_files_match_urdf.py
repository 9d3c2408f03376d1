"""gen/robots/{panda,ur5}.toml are what `python -m gen convert` writes from example-robot-data's
URDFs, byte for byte.

Each file's first line names the command that wrote it (the Panda: the arm without hand and
fingers, `--tip panda_link8 --remove panda_hand`; the UR5: standard DH with the URDF's 12-digit
right angles read exactly, `--convention standard --exact-right-angles`); the test runs it on
the vendor file. Their dynamics equal Pinocchio's on the same URDFs:
tests/test_against_pinocchio.py (test_vendor_robot_equals_pinocchio_from_urdf).
"""

from __future__ import annotations

import re
import shlex
import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest
from import_reference import ROBOTS_SHARE

from gen.__main__ import main
from gen.robot import ROBOTS_DIR, load
from gen.urdf_models import PANDA_URDF

EXACT = 1e-12  # the same transform to floating-point round-off
HEADER = re.compile(r"# (\w+): converted by `python -m gen convert (\S+)( [^`]*)?`\.")


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_committed_robot_file_is_what_convert_writes(name, tmp_path, capsys):
    text = (ROBOTS_DIR / f"{name}.toml").read_text()
    match = HEADER.match(text)
    assert match and match.group(1) == name, text.splitlines()[0]
    (source,) = ROBOTS_SHARE.rglob(match.group(2))
    written = tmp_path / f"{name}.toml"
    assert main(["convert", str(source), *shlex.split(match.group(3) or ""), "-o", str(written)]) == 0
    assert written.read_text() == text
    assert capsys.readouterr().out.splitlines()[0] == f"converted {source.name} -> {written}"


def test_panda_link_masses_are_the_urdf_arm_links_alone():
    """Read straight from the URDF XML: link i is panda_link{i} (panda_link8 is massless)."""
    root = ElementTree.parse(PANDA_URDF).getroot()
    masses = {link.get("name"): float(link.find("inertial/mass").get("value"))
              for link in root.iter("link") if link.find("inertial/mass") is not None}
    assert [link.mass for link in load("panda").links] == [masses[f"panda_link{i}"] for i in range(1, 8)]
    assert masses["panda_link8"] == 0.0 and masses["panda_hand"] > 0.0


def test_panda_tool_is_the_urdf_hand_tcp():
    """panda.toml's [tool] (convert's --tool panda_hand_tcp) is frame panda_hand_tcp of the full
    URDF (hand and fingers included, parsed by Pinocchio): at random q its pose is DH frame 7
    times the tool transform."""
    robot = load("panda")
    model = pin.buildModelFromUrdf(str(PANDA_URDF))
    data = model.createData()
    tcp = model.getFrameId("panda_hand_tcp")
    rng = np.random.default_rng(8)
    for _ in range(20):
        q = np.concatenate([rng.uniform(model.lowerPositionLimit[:7], model.upperPositionLimit[:7]), [0.02, 0.02]])
        pin.framesForwardKinematics(model, data, q)
        expected = ref.dh_frames(robot, q[:7])[-1] @ ref.tool_in_last_frame(robot)
        np.testing.assert_allclose(data.oMf[tcp].homogeneous, expected, rtol=0, atol=EXACT)
