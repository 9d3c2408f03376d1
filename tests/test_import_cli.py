"""`python -m gen FILE.urdf|FILE.xml` and `python -m gen convert`: the command line of the import.

- Generating from a source file and from the robot file `convert` writes from it gives the same
  bytes, every file of the folder (the in-memory robot file is what `convert` writes).
- `convert` prints the DH table, which joint became which row and the offsets; the written file
  names its source (file name, SHA-256) and the chain; --explain prints the table when generating.
- The corpus tests/robots/sources/broken/ (one fault per file: unknown joint type, missing and
  zero axis, a link referenced twice, a loop, a missing parent, NaN, not XML, a tree without a
  tip, ...) gets one line `error: FILE: ELEMENT: REASON`, exit 2, nothing written, from both
  commands.
- xacro files are expanded; MJCF drive data (armature, damping, frictionloss) become the drive
  fields, and the drive model equals MuJoCo's mass matrix with armature.
"""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from import_reference import mujoco_chain_values, pinocchio_chain, pinocchio_chain_values
from test_against_pinocchio import casadi_values, random_states
from test_import_example_robots import assert_agree

from gen.__main__ import main
from gen.importer import ImportOptions, convert
from gen.model import build_model
from gen.robot import load

SOURCES = Path(__file__).parent / "robots" / "sources"
BROKEN = SOURCES / "broken"
CORPUS = {
    "unknown_joint_type.urdf": ("joint 'elbow'.type", "unknown joint type 'screw'"),
    "missing_axis.urdf": ("joint 'elbow'.axis", "missing"),
    "zero_axis.urdf": ("joint 'elbow'.axis", "must not be zero"),
    "link_referenced_twice.urdf": ("joint 'wrist'.child", "already the child of joint 'elbow'"),
    "loop.urdf": ("robot", "closed loop"),
    "missing_parent.urdf": ("joint 'elbow'.parent", "link 'lower' is not defined"),
    "nan.urdf": ("joint 'elbow'.origin", "must be finite"),
    "not_xml.urdf": ("file", "not well-formed XML"),
    "tree_without_tip.urdf": ("--tip", "the tree branches"),
    "duplicate_link.urdf": ("link 'base'", "defined twice"),
    "negative_mass.urdf": ("link 'fore'.inertial.mass", "must not be negative"),
    "missing_inertia_attribute.urdf": ("link 'fore'.inertial.inertia", "needs ixx"),
    "not_semi_definite.urdf": ("link 'fore'.inertial.inertia", "not positive semi-definite"),
    "mimic_on_chain.urdf": ("joint 'elbow'", "mimics joint 'shoulder'"),
    "floating_on_chain.urdf": ("joint 'elbow'", "is floating and on the chain"),
    "not_a_robot.urdf": ("file", "not a URDF"),
    "no_moving_joint.urdf": ("link 'base'", "no moving joint"),
    "bad_number.urdf": ("file", "not a valid URDF"),
    "missing_inertial.urdf": ("link 'fore'", "the joint would move no mass"),
    "loop.xml": ("equality 'closure'", "closed loop"),
    "ball_on_chain.xml": ("joint 'elbow'", "is spherical and on the chain"),
    "does_not_compile.xml": ("file", "MuJoCo cannot compile it"),
    "tree_without_tip.xml": ("--tip", "the tree branches"),
}
DOUBLE_PENDULUM = SOURCES / "two_link.urdf"


def test_the_corpus_is_complete():
    assert sorted(path.name for path in BROKEN.iterdir()) == sorted(CORPUS)


def _one_line_error(capsys, path: Path, element: str, reason: str) -> None:
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith(f"error: {path}: {element}: "), captured.err
    assert reason in captured.err


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_a_broken_source_is_one_line_exit_2_and_nothing_written(name, tmp_path, capsys):
    path, (element, reason) = BROKEN / name, CORPUS[name]
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out)]) == 2
    _one_line_error(capsys, path, element, reason)
    assert main(["convert", str(path), "-o", str(tmp_path / "robot.toml")]) == 2
    _one_line_error(capsys, path, element, reason)
    assert list(tmp_path.iterdir()) == []


def test_a_broken_source_in_a_fresh_process_prints_no_traceback(tmp_path):
    result = subprocess.run([sys.executable, "-m", "gen", "convert", str(BROKEN / "loop.urdf"), "-o",
                             str(tmp_path / "x.toml")], capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not (tmp_path / "x.toml").exists()


def test_generating_from_the_source_and_from_its_robot_file_gives_the_same_bytes(tmp_path, capsys):
    assert main([str(DOUBLE_PENDULUM), "--out", str(tmp_path / "from_source")]) == 0
    written = tmp_path / "elsewhere" / "two_link.toml"
    written.parent.mkdir()
    assert main(["convert", str(DOUBLE_PENDULUM), "-o", str(written)]) == 0
    assert main([str(written), "--out", str(tmp_path / "from_file")]) == 0
    from_source, from_file = tmp_path / "from_source" / "two_link", tmp_path / "from_file" / "two_link"
    names = sorted(path.name for path in from_source.iterdir())
    assert names == sorted(path.name for path in from_file.iterdir()) and "two_link_dynamics.c" in names
    for name in names:
        assert (from_source / name).read_bytes() == (from_file / name).read_bytes(), name
    assert main([str(DOUBLE_PENDULUM), "--out", str(tmp_path / "from_file"), "--check"]) == 0


def test_convert_prints_the_table_and_the_file_names_source_and_chain(tmp_path, capsys):
    target = tmp_path / "arm.toml"
    assert main(["convert", str(DOUBLE_PENDULUM), "-o", str(target)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"converted two_link.urdf -> {target}"
    assert out[1].strip().startswith("modified DH (Craig)")
    assert out[2].split() == ["row", "joint", "type", "alpha_{i-1}", "a_{i-1}", "theta_i", "d_i"]
    assert out[3].split()[:3] == ["1", "shoulder", "revolute"] and out[4].split()[:3] == ["2", "elbow", "continuous"]
    text = target.read_text()
    digest = hashlib.sha256(DOUBLE_PENDULUM.read_bytes()).hexdigest()
    assert f"# Source: two_link.urdf (URDF, sha256 {digest})." in text
    assert "# Chain: base -> fore, 2 joints; locked: none." in text
    assert "[[link]]  # row 2: continuous joint elbow moves fore" in text
    robot = load(target)
    assert robot.links[0].limits == (-2.0, 2.0) and robot.links[1].limits is None
    assert (robot.links[0].effort, robot.links[0].velocity, robot.links[0].viscous, robot.links[0].coulomb) == \
        (40.0, 3.0, 0.1, 0.2)
    assert robot.coulomb_width == 0.01


def test_explain_prints_the_table_when_generating(tmp_path, capsys):
    assert main([str(DOUBLE_PENDULUM), "--out", str(tmp_path), "--explain"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("modified DH (Craig)") and out[2].split()[1] == "shoulder"


def test_the_standard_convention_on_request(tmp_path):
    target = tmp_path / "arm.toml"
    assert main(["convert", str(DOUBLE_PENDULUM), "--convention", "standard", "-o", str(target)]) == 0
    assert load(target).convention == "standard"
    assert "--convention standard" in target.read_text().splitlines()[0]


@pytest.mark.parametrize("arguments, element, reason", [
    (["--tip", "hand"], "--tip", "no link named 'hand'"),
    (["--base", "fore", "--tip", "upper"], "link 'upper'", "is not below the base link 'fore'"),
    (["--lock", "wrist=0"], "--lock", "no joint named 'wrist'"),
    (["--remove", "base"], "--remove", "is the base or above it"),
    (["--name", "Arm"], "--name", "is not a name"),
    (["--tip", "fore", "--remove", "fore"], "link 'fore'", "is removed"),
])
def test_bad_import_options_are_one_line_errors(arguments, element, reason, tmp_path, capsys):
    assert main(["convert", str(DOUBLE_PENDULUM), *arguments, "-o", str(tmp_path / "x.toml")]) == 2
    _one_line_error(capsys, DOUBLE_PENDULUM, element, reason)
    assert list(tmp_path.iterdir()) == []


def test_import_options_apply_to_sources_only(tmp_path, capsys):
    assert main(["planar2", "--tip", "link2", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "error: planar2: --tip: applies to URDF and MJCF files only (.urdf, .xacro, .xml)\n"


def test_a_bad_lock_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_status:
        main(["convert", str(DOUBLE_PENDULUM), "--lock", "elbow"])
    assert exit_status.value.code == 2 and "expected JOINT=VALUE" in capsys.readouterr().err


def test_an_unwritable_output_is_one_line_and_leaves_nothing(tmp_path, capsys):
    assert main(["convert", str(DOUBLE_PENDULUM), "-o", str(tmp_path / "missing" / "x.toml")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_xacro_is_expanded_first():
    from_xacro = convert(SOURCES / "two_link.urdf.xacro").text.splitlines()
    from_urdf = convert(DOUBLE_PENDULUM).text.splitlines()
    assert from_xacro[2:] == from_urdf[2:] and from_xacro[1].startswith("# Source: two_link.urdf.xacro (URDF")


def test_mjcf_features_and_drives_equal_mujoco():
    """features.xml: defaults and childclass, degrees, an Euler sequence, inertia from geoms, two
    joints in one body, ref, a slide joint; armature -> rotor_inertia, damping -> viscous,
    frictionloss -> coulomb, actuatorfrcrange -> effort, range -> limits (radians)."""
    conversion = convert(SOURCES / "features.xml")
    robot = conversion.robot
    assert [link.joint for link in robot.links] == ["revolute"] * 3 + ["prismatic", "revolute"]
    assert {(link.rotor_inertia, link.viscous, link.coulomb, link.effort) for link in robot.links} == {(0.02, 0.3, 0.1, 30.0)}
    np.testing.assert_allclose(robot.links[0].limits, np.radians([-120, 120]), rtol=1e-15)
    assert robot.links[3].limits == (-0.05, 0.1) and robot.links[4].limits is None
    states = random_states(robot, seed=7)
    chain = [row.joint.joint.name for row in conversion.dh.rows]
    reference = mujoco_chain_values(SOURCES / "features.xml", chain, {}, states)
    rigid = casadi_values(build_model(robot).functions, states)
    with_drives = casadi_values(build_model(robot, drives=True).functions, states)
    assert_agree({**rigid, "mass_matrix": with_drives["mass_matrix"]}, reference, states, "features.xml")


def test_a_source_larger_than_the_cap_is_refused(tmp_path, monkeypatch, capsys):
    import gen.importer

    monkeypatch.setattr(gen.importer, "MAX_SOURCE_BYTES", 100)
    assert main(["convert", str(DOUBLE_PENDULUM), "-o", str(tmp_path / "x.toml")]) == 2
    assert "larger than 100 bytes" in capsys.readouterr().err


def test_options_round_trip_through_the_written_command():
    options = ImportOptions(tip="fore", locks=(("elbow", 0.5),), convention="standard", name="arm",
                            exact_right_angles=True, coulomb_width=0.02, tool="tcp")
    assert options.arguments() == ["--tip", "fore", "--lock", "elbow=0.5", "--tool", "tcp", "--convention", "standard",
                                   "--name", "arm", "--exact-right-angles", "--coulomb-width", "0.02"]


def test_a_moving_joint_the_chain_carries_must_be_locked(capsys):
    path = BROKEN / "tree_without_tip.urdf"
    assert main(["convert", str(path), "--tip", "fore", "-o", "/nonexistent/x.toml"]) == 2
    _one_line_error(capsys, path, "joint 'wrist'", "lock it with --lock wrist=VALUE or cut it off with --remove hand")


def test_a_base_below_a_locked_joint_turns_gravity():
    """--base upper with the shoulder locked at 0.7 rad: one row (the elbow), gravity in frame 0
    turned by the shoulder's placement, equal to Pinocchio with the shoulder locked there."""
    options = ImportOptions(base="upper", locks=(("shoulder", 0.7),))
    conversion = convert(DOUBLE_PENDULUM, options)
    robot = conversion.robot
    assert robot.ndof == 1 and abs(robot.gravity[2]) != 9.81
    assert not any("lies between the root link" in str(warning) for warning in robot.warnings)  # it is locked
    states = random_states(robot, seed=8)
    model, joints = pinocchio_chain(DOUBLE_PENDULUM, ["elbow"], {"shoulder": 0.7})
    reference = pinocchio_chain_values(model, joints, states)
    assert_agree(casadi_values(build_model(robot).functions, states), reference, states, "two_link from upper")


def test_a_removed_branch_leaves_the_chain_without_its_mass(tmp_path):
    path = BROKEN / "tree_without_tip.urdf"
    with_hand = convert(path, ImportOptions(tip="fore", locks=(("wrist", 0.0),))).robot
    without = convert(path, ImportOptions(tip="fore", removed=("hand",))).robot
    assert with_hand.links[0].mass == pytest.approx(without.links[0].mass + 0.2, rel=1e-15)
    assert [link.mass for link in without.links] == [1.5, 0.8]


def test_rounded_right_angles_stay_as_given_with_a_warning_that_measures_them():
    """The UR5's URDF writes pi/2 as 1.57079632679: the model follows the file (alpha is not
    pi/2), the warning names the rounded origins and the torque change of reading them exactly,
    and that change is what Pinocchio sees between the file and the file with exact angles."""
    from gen.urdf_models import UR5_URDF, ur5_urdf_model

    followed = convert(UR5_URDF)
    (warning,) = followed.robot.warnings
    assert warning.field == "joint 'shoulder_lift_joint'.origin"
    assert "right angles rounded in the file (up to 4.9e-12 off)" in warning.reason
    assert "the model follows the file" in warning.reason
    change = float(warning.reason.split("differ by up to ")[1].split(" ")[0])
    states = random_states(followed.robot, seed=9)
    raw, exact = (pinocchio_chain_values(model, list(range(1, 7)), states)
                  for model in (pinocchio_chain(UR5_URDF, [f"{j}_joint" for j in (
                      "shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")], {})[0],
                                ur5_urdf_model()))
    seen = (np.linalg.norm(raw["inverse_dynamics"] - exact["inverse_dynamics"], axis=1)
            / np.linalg.norm(exact["inverse_dynamics"], axis=1)).max()
    assert 1e-12 < change and seen / 10 < change < seen * 10
    assert float(followed.robot.links[1].theta) == pytest.approx(-4.9e-12, rel=0.01)  # the file's rounding
    exact_reading = convert(UR5_URDF, ImportOptions(exact_right_angles=True))
    assert "read as exact right angles (--exact-right-angles): the model deviates from the file" in \
        str(exact_reading.robot.warnings[0])
    assert {str(link.theta) for link in exact_reading.robot.links} == {"0"}


def test_angles_within_round_off_of_a_multiple_of_pi_over_12_are_written_exactly():
    """gen.importer.robot_file.angle: round-off (1e-14) from k*pi/12 gives the exact string;
    the UR URDFs' 12-digit pi/2 stays a number."""
    from gen.importer.robot_file import angle

    assert angle(math.nextafter(math.pi / 2, 4)) == "pi/2" and angle(-math.pi / 2 - 3e-15) == "-pi/2"
    assert angle(math.pi / 4 * (1 + 1e-15)) == "pi/4" and angle(2 * math.pi / 3) == "2*pi/3"
    assert angle(math.pi) == "pi" and angle(1e-15) == 0.0
    assert angle(1.57079632679) == 1.57079632679 and angle(0.3) == 0.3


def test_equal_robots_from_two_files_keep_their_own_file_names(tmp_path):
    """Robots compare equal whatever file they come from (a converted source and its robot file
    do), but what names the file must not be shared: the base parameters (cached per robot),
    whose warnings name it, are kept apart per file."""
    from gen.base_parameters import base_parameters

    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    for path in (first, second):
        path.write_text((Path(__file__).parents[1] / "gen" / "robots" / "planar2.toml").read_text())
    robots = [load(first), load(second)]
    assert robots[0] == robots[1]
    assert base_parameters(robots[0]) is not base_parameters(robots[1])
    assert base_parameters(robots[0]) is base_parameters(load(first))
