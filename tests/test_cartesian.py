"""Cartesian periodic references (wamrc.experiments.cartesian, [reference.cartesian] of an
experiment file): the joint reference from the damped least-squares inverse kinematics puts
the tool on its path, which an independent forward kinematics (Pinocchio's, built from the DH
table by tests/pinocchio_reference.py) confirms; it is exactly periodic; bad fields and
unreachable paths are one-line errors naming the field; a run tracks the path and reports the
tool's distance from it."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest

from gen.robot import load
from wamrc.control.linearization import load_dynamics
from wamrc.experiments.cartesian import CartesianPath, joint_reference, tool_tracking
from wamrc.experiments.runner import resolve, simulate
from wamrc.experiments.schema import ExperimentError, load_experiment, parse_experiment, spec_to_toml

POSTURE = [0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0]
CENTER = [0.669, 0.0, 0.258]


@pytest.fixture(scope="module")
def wam():
    robot = load("wam7")
    return robot, load_dynamics(robot)


def document(**cartesian) -> dict:
    fields = {"shape": "circle", "center": CENTER, "radius": 0.1, "normal": [1.0, 0.0, 0.0], "period": 1.0,
              "posture": POSTURE, **cartesian}
    return {"name": "cartesian", "robot": "wam7", "duration": 2.0,
            "reference": {"cartesian": {key: value for key, value in fields.items() if value is not None}},
            "controller": {"law": "ct"}}


@pytest.mark.parametrize("shape", ["circle", "figure-eight"])
def test_the_joint_reference_puts_the_tool_on_the_path(shape, wam):
    """At 2001 times of a period, the tool of Pinocchio's model at r(t) is within 1e-9 m of
    p(t) (the spline between the IK samples included), r'(t) moves it along the path's
    velocity (finite differences of p), and r(t + T) = r(t)."""
    robot, dynamics = wam
    path = CartesianPath(shape, tuple(CENTER), 0.1, 1.0, (1.0, 0.0, 0.0))
    reference = joint_reference(path, dynamics, np.array(POSTURE))
    model = ref.model_from_robot(robot)
    _, tool = ref.add_frames(model, robot)
    data = model.createData()
    t = np.linspace(0.0, 1.0, 2001)
    worst = 0.0
    for time, q, qd in zip(t, reference(t), reference(t, 1)):
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        worst = max(worst, float(np.linalg.norm(data.oMf[tool].translation - path(time))))
        velocity = pin.getFrameVelocity(model, data, tool, pin.LOCAL_WORLD_ALIGNED).linear
        expected = (path(time + 1e-6) - path(time - 1e-6)) / 2e-6
        assert np.linalg.norm(velocity - expected) <= 1e-6 * np.linalg.norm(expected)
    assert worst <= 1e-9
    np.testing.assert_allclose(reference(t + 1.0), reference(t), rtol=0, atol=1e-12)
    u, v = path.axes()
    assert abs(u @ v) < 1e-15 and abs(u @ np.array(path.normal)) < 1e-15


def test_the_paths_are_a_circle_and_a_lemniscate_in_their_plane():
    path = CartesianPath("circle", (0.1, 0.2, 0.3), 0.05, 2.0, (0.0, 1.0, 1.0))
    t = np.linspace(0.0, 2.0, 101)
    offset = path(t) - np.array(path.center)
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 0.05, rtol=1e-14)
    np.testing.assert_allclose(offset @ np.array([0.0, 1.0, 1.0]), 0.0, atol=1e-16)
    eight = CartesianPath("figure-eight", (0.0, 0.0, 0.0), 1.0, 1.0)
    u, v = eight.axes()
    x, y = eight(t) @ u, eight(t) @ v
    np.testing.assert_allclose(y ** 2, x ** 2 * (1.0 - x ** 2), atol=1e-14)  # Gerono: y^2 = x^2 (1 - x^2)


@pytest.mark.parametrize("change, field, reason", [
    ({"shape": "square"}, "reference.cartesian.shape", "unknown value 'square'"),
    ({"radius": -0.1}, "reference.cartesian.radius", "must be positive"),
    ({"center": [0.6, 0.0]}, "reference.cartesian.center", "must be 3 numbers"),
    ({"normal": [0.0, 0.0, 0.0]}, "reference.cartesian.normal", "must not be zero"),
    ({"posture": None}, "reference.cartesian.posture", "missing"),
    ({"period": math.inf}, "reference.cartesian.period", "must be a finite number"),
    ({"speed": 1.0}, "reference.cartesian.speed", "unknown field"),
])
def test_bad_fields_are_one_line_errors(change, field, reason):
    with pytest.raises(ExperimentError) as caught:
        parse_experiment(document(**change))
    assert caught.value.field == field and reason in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("change, reason", [
    ({"center": [3.0, 0.0, 0.3]}, "the path comes 3.027 m from the base, beyond the 0.9568 m the tool of wam7 can "
                                  "reach"),
    ({"center": [0.0, 0.0, 0.94], "radius": 0.01, "normal": [0.0, 0.0, 1.0]},
     "the tool does not reach the path at t = 0 s"),  # within that bound, above the arm stretched upright
    ({"posture": POSTURE[:6]}, "needs 7 joint angles, got 6"),
    ({"posture": [0.0, 2.5, 0.0, 1.5, 0.0, 0.9, 0.0]}, "joint 2: 2.5 rad is outside its limits"),
])
def test_what_needs_the_robot_is_checked_when_the_experiment_is_resolved(change, reason):
    with pytest.raises(ExperimentError) as caught:
        resolve(parse_experiment(document(**change)))
    assert caught.value.field.startswith("reference.cartesian") and reason in str(caught.value)


def test_the_file_round_trips_and_a_run_tracks_the_path(wam):
    """The shipped cartesian_circle.toml as written back (spec_to_toml) parses to itself; 3 s of
    it with the CT law (C engine): the tool stays within 1 mm of the circle."""
    _, dynamics = wam
    spec = load_experiment("cartesian_circle")
    assert parse_experiment(copy.deepcopy(spec_to_toml(spec))) == spec
    short = parse_experiment({**spec_to_toml(spec), "duration": 3.0, "controller": {"law": "ct"}})
    rollout = simulate(resolve(short))
    metrics = tool_tracking(short.reference.cartesian.path, dynamics, rollout.time, rollout.q, 0.5)
    assert metrics["tool_error_steady_max_m"] <= 1e-3


def test_the_command_writes_the_tool_metrics_and_figure(tmp_path):
    experiment = tmp_path / "eight.toml"
    text = Path(load_experiment("cartesian_circle").source).read_text()
    experiment.write_text(text.replace('shape = "circle"', 'shape = "figure-eight"').replace("duration = 20.0",
                                                                                              "duration = 2.0"))
    from wamrc.__main__ import main

    assert main(["run", str(experiment), "--out", str(tmp_path / "out")]) == 0
    folder = tmp_path / "out" / "cartesian_circle"
    assert (folder / "tool_path.png").is_file()
    cartesian = json.loads((folder / "metrics.json").read_text())["cartesian"]
    assert set(cartesian) == {"tool_error_max_m", "tool_error_steady_max_m", "tool_error_steady_rms_m"}
    assert 0.0 < cartesian["tool_error_steady_rms_m"] <= cartesian["tool_error_steady_max_m"] <= 2e-3
