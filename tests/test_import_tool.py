"""--tool LINK of `python -m gen convert` and of generating from a URDF / MJCF: the robot file's
[tool] is the named frame in the last DH frame, exactly.

- URDF: a tool two fixed joints below the tip with general rotations, one of them through a link
  --remove cuts off, and one below a joint --lock fixes: at random q the pose of DH frame n times
  [tool] (DH frame 0 placed by the conversion) is Pinocchio's placement of that link on the full
  URDF, in both DH conventions (gen/robots/panda.toml's hand TCP: test_robot_files_match_urdf.py);
- MJCF: a site, the tip body itself (whose link frame sits at its joint's anchor), a welded body
  and a site on it, against MuJoCo's site and body poses;
- what cannot be a tool frame is one line naming --tool and why (no such link, above or beside
  the tip, behind a moving joint), exit 2 and nothing written; the option applies to sources only;
- roll, pitch and yaw recompose the rotation, at the pitch of +-pi/2 too.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest

from gen.__main__ import main
from gen.importer import ImportOptions, convert
from gen.importer.robot_file import roll_pitch_yaw
from gen.robot import load

SOURCES = Path(__file__).parent / "robots" / "sources"
EXACT = 1e-12
TOOLED = """
  <link name="flange"/>
  <joint name="mount" type="fixed">
    <parent link="fore"/><child link="flange"/>
    <origin xyz="0.2 0.01 -0.03" rpy="0.1 -0.4 0.7"/>
  </joint>
  <link name="gripper">
    <inertial><mass value="0.3"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <joint name="grip_mount" type="fixed">
    <parent link="flange"/><child link="gripper"/>
    <origin xyz="0 0 0.05" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="tcp"/>
  <joint name="tcp_joint" type="fixed">
    <parent link="gripper"/><child link="tcp"/>
    <origin xyz="0.01 0 0.1" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="finger">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="finger_joint" type="prismatic">
    <parent link="gripper"/><child link="finger"/>
    <origin xyz="0 0.02 0.08"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/>
  </joint>
  <link name="spinner">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="flange"/><child link="spinner"/>
    <origin xyz="0 0.05 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="nozzle"/>
  <joint name="nozzle_joint" type="fixed">
    <parent link="spinner"/><child link="nozzle"/>
    <origin xyz="0.03 0 0.02" rpy="0.5 0 0"/>
  </joint>
</robot>
"""
MJCF = """<mujoco model="tooled">
  <compiler angle="degree"/>
  <worldbody>
    <body name="upper" pos="0 0 0.3" euler="20 0 0">
      <joint name="shoulder" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" axis="0 0 1" pos="0.05 0.01 0"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02"/>
        <site name="tcp" pos="0.2 0.01 0.03" euler="10 20 30"/>
        <body name="hand" pos="0.25 0 0" quat="0.9238795 0 0.3826834 0">
          <geom type="sphere" size="0.03"/>
          <site name="hand_site" pos="0.02 0 0.04" euler="0 90 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def tooled(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("tooled") / "tooled.urdf"
    path.write_text((SOURCES / "two_link.urdf").read_text().replace("</robot>\n", TOOLED))
    return path


def tool_pose(conversion, q) -> np.ndarray:
    """DH frame n times [tool], in the source's base frame (DH frame 0 where the conversion put it)."""
    robot = conversion.robot
    return conversion.dh.base_frame @ ref.dh_frames(robot, q)[-1] @ ref.tool_in_last_frame(robot)


@pytest.mark.parametrize("convention", ["modified", "standard"])
@pytest.mark.parametrize("tool, options, locked", [
    ("tcp", {"removed": ("gripper", "spinner")}, {}),
    ("flange", {"removed": ("gripper", "spinner")}, {}),
    ("fore", {"removed": ("flange",)}, {}),
    ("nozzle", {"removed": ("gripper",), "locks": (("spin", 0.3),)}, {"spin": 0.3}),
    ("nozzle", {"removed": ("gripper", "spinner"), "locks": (("spin", -0.6),)}, {"spin": -0.6}),
])
def test_the_tool_is_the_urdf_frame_pinocchio_places(tooled, convention, tool, options, locked):
    conversion = convert(tooled, ImportOptions(tip="fore", tool=tool, convention=convention, **options))
    model = pin.buildModelFromUrdf(str(tooled))
    data = model.createData()
    frame = model.getFrameId(tool)
    rng = np.random.default_rng(3)
    for _ in range(20):
        chain_q = rng.uniform(-2.0, 2.0, 2)
        q = pin.neutral(model)
        for name, value in (("shoulder", chain_q[0]), ("elbow", chain_q[1]), *locked.items()):
            joint = model.joints[model.getJointId(name)]
            q[joint.idx_q:joint.idx_q + joint.nq] = [math.cos(value), math.sin(value)] if joint.nq == 2 else value
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(tool_pose(conversion, chain_q), data.oMf[frame].homogeneous, rtol=0, atol=EXACT)
    text = conversion.text
    assert f"--tool {tool}" in text.splitlines()[0] and f"# Tool: {tool}, fixed to fore through " in text
    assert f"[tool]  # {tool}" in text


def test_the_panda_tool_from_the_urdf_is_the_committed_files():
    from gen.urdf_models import PANDA_URDF

    conversion = convert(PANDA_URDF, ImportOptions(tip="panda_link8", removed=("panda_hand",), tool="panda_hand_tcp"))
    assert conversion.robot.tool == load("panda").tool
    assert conversion.robot.tool.xyz == (0.0, 0.0, 0.2104)  # 0.107 + 0.1034, tidied
    assert [str(angle) for angle in conversion.robot.tool.rpy] == ["0", "0", "-pi/4"]  # the double nearest -pi/4


@pytest.mark.parametrize("tool", ["tcp", "fore", "hand", "hand_site"])
def test_an_mjcf_tool_is_the_site_or_body_mujoco_places(tool, tmp_path):
    import mujoco

    path = tmp_path / "tooled.xml"
    path.write_text(MJCF)
    conversion = convert(path, ImportOptions(tool=tool))
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tool)
    rng = np.random.default_rng(4)
    for _ in range(10):
        data.qpos[:] = rng.uniform(-2.0, 2.0, 2)
        mujoco.mj_kinematics(model, data)
        if site >= 0:
            position, rotation = data.site_xpos[site], data.site_xmat[site]
        else:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tool)
            position, rotation = data.xpos[body], data.xmat[body]
        expected = ref.homogeneous(np.reshape(rotation, (3, 3)), position)
        np.testing.assert_allclose(tool_pose(conversion, data.qpos), expected, rtol=0, atol=1e-9)  # MuJoCo's quats


@pytest.mark.parametrize("arguments, reason", [
    (["--tool", "wrist", "--remove", "flange"], "--tool: no link named 'wrist' in the file"),
    (["--tool", "upper", "--remove", "flange"], "--tool: 'upper' is not below the tip 'fore': the tool frame must hang off the chain's last "
                          "link through fixed joints"),
    (["--tool", "nozzle", "--remove", "gripper", "--remove", "spinner"], "--tool: 'nozzle' is reached from the tip 'fore' through revolute "
                                                  "joint 'spin': the tool frame must be fixed"),
    (["--tool", "finger", "--remove", "gripper", "--remove", "spinner"], "through prismatic joint 'finger_joint'"),
])
def test_what_cannot_be_a_tool_frame_is_one_line(arguments, reason, tooled, tmp_path, capsys):
    for command in (["convert", str(tooled), "--tip", "fore", *arguments, "-o", str(tmp_path / "x.toml")],
                    [str(tooled), "--tip", "fore", *arguments, "--out", str(tmp_path)]):
        assert main(command) == 2
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and error.startswith(f"error: {tooled}: ") and reason in error, error
        assert list(tmp_path.iterdir()) == []


def test_an_unknown_mjcf_tool_names_bodies_and_sites(tmp_path, capsys):
    path = tmp_path / "tooled.xml"
    path.write_text(MJCF)
    assert main(["convert", str(path), "--tool", "tool", "-o", str(tmp_path / "x.toml")]) == 2
    assert "--tool: no body or site named 'tool' in the file" in capsys.readouterr().err


def test_tool_applies_to_sources_only(tmp_path, capsys):
    assert main(["planar2", "--tool", "link2", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "error: planar2: --tool: applies to URDF and MJCF files only (.urdf, .xacro, .xml)\n"


def test_generating_from_the_source_with_a_tool_equals_the_converted_file(tooled, tmp_path, capsys):
    options = ["--tip", "fore", "--remove", "gripper", "--remove", "spinner", "--tool", "tcp"]
    written = tmp_path / "elsewhere" / "two_link.toml"
    written.parent.mkdir()
    assert main(["convert", str(tooled), *options, "-o", str(written)]) == 0
    assert main([str(tooled), *options, "--out", str(tmp_path / "from_source")]) == 0
    assert main([str(written), "--out", str(tmp_path / "from_file")]) == 0
    capsys.readouterr()
    source, converted = tmp_path / "from_source" / "two_link", tmp_path / "from_file" / "two_link"
    names = sorted(p.name for p in source.iterdir())
    assert names == sorted(p.name for p in converted.iterdir()) and "two_link_kinematics.c" in names
    for name in names:
        assert (source / name).read_bytes() == (converted / name).read_bytes(), name
    assert main([str(tooled), *options, "--out", str(tmp_path / "from_file"), "--check"]) == 0


@pytest.mark.parametrize("rpy", [(0.1, -0.4, 0.7), (0.0, math.pi / 2, 0.3), (0.2, -math.pi / 2, -2.0),
                                 (math.pi, 0.0, -math.pi / 4)])
def test_roll_pitch_yaw_recompose_the_rotation(rpy):
    roll, pitch, yaw = rpy
    rotation = ref.rot_z(yaw) @ ref.rot_y(pitch) @ ref.rot_x(roll)
    r, p, y = roll_pitch_yaw(ref.homogeneous(rotation, np.zeros(3)))
    np.testing.assert_allclose(ref.rot_z(y) @ ref.rot_y(p) @ ref.rot_x(r), rotation, rtol=0, atol=1e-15)
