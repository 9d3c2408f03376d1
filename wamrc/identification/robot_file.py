"""The robot files of the identification: the shipped ones (FILES_DIR: wam7_friction, the
simulated true arm; `load_robot`) and the identified robot file: the input robot file's kinematics and drive data (DH rows, joint
types, limits, transmissions, efforts, velocities, gravity, coulomb_width) with the identified
link inertias and drive parameters, in the robot file's conventions (gen.robot):

- mass m, com c = h / m (frame i), inertia = the tensor about the COM in frame-i axes
  [Ixx, Iyy, Izz, Ixy, Ixz, Iyz], from the standard parameters about the frame origin by the
  parallel-axis theorem, I_C = I_O - m (|c|^2 1 - c c^T);
- rotor_inertia, viscous, coulomb for every joint, for each kind the input file gives.

Numbers are written with Python's repr (the shortest text that reads back as the same double),
so `gen.robot.load` of the written file gives the estimate to the last bit of the conversions.
The file is written atomically (gen.files.write_atomically).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Sequence

import numpy as np

from gen.drives import drive_kinds
from gen.robot import PARAMETERS_PER_LINK, Robot, load

FILES_DIR = Path(__file__).with_name("files")
"""Shipped robot files of the identification (wam7_friction: the simulated true arm)."""
TOP_FIELDS = ("convention", "gravity", "coulomb_width")
KINEMATIC_FIELDS = ("joint", "a", "alpha", "d", "theta", "transmission", "limits", "effort", "velocity")


def load_robot(name_or_path: str | Path) -> Robot:
    """A robot file: one of FILES_DIR by name (wam7_friction), a shipped robot (gen/robots) by
    name, or a path (gen.robot.load; RobotFileError)."""
    shipped = FILES_DIR / f"{name_or_path}.toml"
    return load(shipped if shipped.is_file() and "/" not in str(name_or_path) else name_or_path)


def link_inertia(parameters: np.ndarray) -> tuple[float, list[float], list[float]]:
    """(mass, com, inertia about the COM [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]) of 10 standard parameters."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (float(value) for value in parameters)
    com = np.array([hx, hy, hz]) / m
    origin = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    centre = origin - m * (com @ com * np.eye(3) - np.outer(com, com))
    inertia = [centre[0, 0], centre[1, 1], centre[2, 2], centre[0, 1], centre[0, 2], centre[1, 2]]
    return m, [float(value) for value in com], [float(value) for value in inertia]


def identified_text(robot: Robot, pi: np.ndarray, name: str, header: Sequence[str]) -> str:
    """The robot file of `robot` with parameters `pi` (gen.drives.parameter_names order, drives
    on if the file has drive data), named `name`, `header` as its opening comment lines."""
    raw = tomllib.loads(robot.source.read_bytes().decode("utf-8").removeprefix("\ufeff"))
    n = robot.ndof
    kinds = drive_kinds(robot)
    drives = np.asarray(pi[PARAMETERS_PER_LINK * n:], dtype=float).reshape(len(kinds), n) if kinds else None
    lines = [f"# {line}" if line else "#" for line in header]
    lines.append(f"name = {_value(name)}")
    lines += [f"{key} = {_value(raw[key])}" for key in TOP_FIELDS if key in raw]
    for i, row in enumerate(raw["link"]):
        mass, com, inertia = link_inertia(pi[PARAMETERS_PER_LINK * i:PARAMETERS_PER_LINK * (i + 1)])
        lines += ["", f"[[link]]  # link {i + 1}"]
        lines += [f"{key} = {_value(row[key])}" for key in KINEMATIC_FIELDS if key in row]
        lines += [f"mass = {_value(mass)}", f"com = {_value(com)}",
                  f"inertia = {_value(inertia)}  # about the COM: Ixx, Iyy, Izz, Ixy, Ixz, Iyz"]
        lines += [f"{kind} = {_value(float(drives[k, i]))}" for k, kind in enumerate(kinds)]
    return "\n".join(lines) + "\n"


def _value(value: object) -> str:
    """A TOML value: a basic string, an integer, a float (repr: exact), or a list of them."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        raise TypeError("a robot file has no boolean fields")
    if isinstance(value, (int, float)):
        return repr(value) if isinstance(value, int) else repr(float(value) + 0.0)  # + 0.0: no "-0.0"
    if isinstance(value, list):
        return "[" + ", ".join(_value(item) for item in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")
