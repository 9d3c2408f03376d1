"""Robot data as it is published: physically idealised DH models (tests/robots/idealised/) are
accepted, with one warning per physically inconsistent link, and --strict refuses them.

Their generated dynamics equal Pinocchio's (tests/test_against_pinocchio.py runs them with the
other robots) and MuJoCo's plant of their bounded values (tests/test_plant.py). Here: which
warnings, through the library and the command line, and the singular-M check (a joint that
moves no mass or inertia).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from gen.__main__ import main
from gen.emit import DEFAULT_QUANTITIES, file_names
from gen.model import FORWARD_DYNAMICS, build_model
from gen.robot import RobotFileError, load

IDEALISED = Path(__file__).parent / "robots" / "idealised"
# the fields each robot's warnings name, in order (model warnings, the singular M, last)
WARNINGS = {
    "puma560": ["link[1].mass", "link[1].inertia", "link[3].inertia"],
    "puma560_akb": ["link[1].mass", "link[1].inertia"],
    "scara_idealised": ["link[4].mass", "link[4].inertia"],
    "stanford": ["link[5].inertia"],
    "ur5_point_masses": ["link[6].joint"],
}
REASONS = {
    "mass": "zero mass with a non-zero inertia tensor (physically inconsistent)",
    "inertia": "violates the triangle inequality",
    "joint": "moves no mass or inertia: M(q) is singular; inverse dynamics is valid, forward dynamics (M^-1) is not",
}


def test_every_idealised_robot_is_covered():
    assert sorted(path.stem for path in IDEALISED.glob("*.toml")) == sorted(WARNINGS)


@pytest.mark.parametrize("name", sorted(WARNINGS))
def test_idealised_robot_loads_with_its_warnings(name):
    path = IDEALISED / f"{name}.toml"
    model = build_model(load(path))
    assert [warning.field for warning in model.warnings] == WARNINGS[name]
    for warning in model.warnings:
        assert warning.path == str(path) and REASONS[warning.field.split(".")[1]] in warning.reason
    with pytest.raises(RobotFileError) as caught:
        build_model(load(path, strict=False), strict=True)
    assert str(caught.value) == str(model.warnings[0])


@pytest.mark.parametrize("name", sorted(WARNINGS))
def test_idealised_robot_generates_with_warning_lines_and_strict_refuses(name, tmp_path, capsys):
    path = IDEALISED / f"{name}.toml"
    assert main([str(path), "--out", str(tmp_path / "out")]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert [line.split(": ")[2] for line in lines] == WARNINGS[name]
    assert all(line.startswith(f"warning: {path}: ") for line in lines)
    quantities = [quantity for quantity in DEFAULT_QUANTITIES
                  if name != "ur5_point_masses" or quantity not in FORWARD_DYNAMICS]  # its M is singular
    assert sorted(p.name for p in (tmp_path / "out" / name).iterdir()) == sorted(file_names(name, quantities))
    assert main([str(path), "--out", str(tmp_path / "strict"), "--strict"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == lines[0].replace("warning: ", "error: ", 1) + "\n"
    assert not (tmp_path / "strict").exists()


def test_point_mass_on_the_last_axis_makes_m_singular():
    """UR5 with point masses: link 6's mass lies on joint 6's axis, and nothing else moves
    with joint 6, so M's last row and column vanish at every q."""
    model = build_model(load(IDEALISED / "ur5_point_masses.toml"))
    assert str(model.warnings[-1]).endswith(
        "link[6].joint: joint 6 moves no mass or inertia: M(q) is singular; inverse dynamics is valid, "
        "forward dynamics (M^-1) is not (its functions are not generated: forward_dynamics, mass_matrix_inverse, "
        "forward_dynamics_derivatives)")
    assert not set(FORWARD_DYNAMICS) & set(model.functions)
    assert {"inverse_dynamics_derivatives", "tool_jacobian"} <= set(model.functions)


def test_a_joint_of_a_massless_inertialess_link_is_named():
    robot = load(IDEALISED / "scara_idealised.toml")
    links = robot.links[:3] + (dataclasses.replace(robot.links[3], inertia=(0.0,) * 6),)
    for runtime_parameters in (False, True):
        model = build_model(dataclasses.replace(robot, links=links, warnings=()), runtime_parameters)
        (warning,) = model.warnings
        assert warning.field == "link[4].joint" and warning.reason.startswith("joint 4 moves no mass or inertia")


def test_two_joints_that_only_move_together_are_named_together():
    """Two revolute joints about one axis (a = d = alpha = 0 between them), link 1 empty, link 2
    a point mass off the axis: M = m r^2 [[1, 1], [1, 1]], singular in q1 - q2 only."""
    robot = load(IDEALISED / "scara_idealised.toml")
    first = dataclasses.replace(robot.links[0], a=0.0, d=0.0, mass=0.0, com=(0.0, 0.0, 0.0), inertia=(0.0,) * 6)
    second = dataclasses.replace(robot.links[1], a=0.0, d=0.0, mass=2.0, com=(0.3, 0.0, 0.0), inertia=(0.0,) * 6)
    (warning,) = build_model(dataclasses.replace(robot, links=(first, second), warnings=())).warnings
    assert warning.field == "link[1].joint"
    assert warning.reason.startswith("joints 1, 2 together move no mass or inertia (a combination of their motions): "
                                     "M(q) is singular")
