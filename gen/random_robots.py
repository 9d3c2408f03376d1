"""Seeded random DH robot files, standard and modified, with prismatic joints and a tool: for
the tests (tests/test_extensions_against_pinocchio.py) and the benchmark's scale table
(gen.bench_extensions), robots without the special geometry of the shipped arms.

Each link draws its joint type (one in three prismatic), a, d, alpha and theta (exact
"k*pi/2" strings and arbitrary floats mixed), and physical inertial data: a mass in [0.5, 4]
kg, a centre of mass within 0.2 m of the frame origin, and a tensor about the COM of random
principal moments satisfying the triangle inequality, rotated by a random rotation. The tool
is a random fixed transform. Nothing here uses gen's geometry or dynamics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

EXACT_ANGLES = ("pi/2", "-pi/2", "pi", "-pi")


def _angle(rng: np.random.Generator) -> str:
    """An exact right angle as a string, or a float (TOML text)."""
    if rng.random() < 0.5:
        return f'"{EXACT_ANGLES[rng.integers(len(EXACT_ANGLES))]}"'
    return repr(float(rng.uniform(-np.pi, np.pi)))


def _tensor(rng: np.random.Generator, mass: float) -> list[float]:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a random physical tensor about the COM."""
    moments = rng.uniform(0.2, 1.0, 3) * 0.02 * mass
    moments[np.argmax(moments)] = min(moments.max(), 0.95 * (moments.sum() - moments.max()))
    axis = rng.normal(size=3)
    angle = np.linalg.norm(axis)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]]) / angle
    rotation = np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k
    tensor = rotation @ np.diag(moments) @ rotation.T
    return [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]


def random_robot_text(seed: int, convention: str, ndof: int, name: str | None = None) -> str:
    """The TOML text of a random `ndof`-link robot in `convention` ("standard" or "modified")."""
    rng = np.random.default_rng(seed)
    gravity = rng.normal(size=3)
    gravity *= 9.81 / np.linalg.norm(gravity)
    lines = [f'name = "{name or f"random_{convention}_{seed}"}"', f'convention = "{convention}"',
             f"gravity = [{', '.join(map(repr, map(float, gravity)))}]", ""]
    for j in range(ndof):
        prismatic = j > 0 and rng.random() < 1 / 3
        mass = float(rng.uniform(0.5, 4.0))
        lines += ["[[link]]", f'joint = "{"prismatic" if prismatic else "revolute"}"',
                  f"a = {float(rng.uniform(-0.3, 0.3))!r}", f"alpha = {_angle(rng)}",
                  f"d = {float(rng.uniform(-0.3, 0.3))!r}", f"theta = {_angle(rng)}", f"mass = {mass!r}",
                  f"com = [{', '.join(repr(float(c)) for c in rng.uniform(-0.2, 0.2, 3))}]",
                  f"inertia = [{', '.join(repr(float(i)) for i in _tensor(rng, mass))}]"]
        if prismatic:
            lines.append("limits = [-0.4, 0.4]")
        lines.append("")
    lines += ["[tool]", f"xyz = [{', '.join(repr(float(x)) for x in rng.uniform(-0.2, 0.2, 3))}]",
              f"rpy = [{_angle(rng)}, {_angle(rng)}, {_angle(rng)}]", ""]
    return "\n".join(lines)


def write_random_robot(directory: Path, seed: int, convention: str, ndof: int) -> Path:
    """random_robot_text written to directory/random_CONVENTION_SEED.toml."""
    path = directory / f"random_{convention}_{seed}.toml"
    path.write_text(random_robot_text(seed, convention, ndof))
    return path
