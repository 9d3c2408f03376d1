"""Pinocchio models for the benchmark (gen.bench), synthetic robot files for timing the
generator, and random chains that have none of the special geometry of real arms.

Panda and UR5 come from example-robot-data's URDFs (gen.urdf_models; the Panda without its hand
and fingers, so that link 7 is the bare arm link of gen/robots/panda.toml); every other robot is
built from its robot file: DH constant parts from gen.geometry at q = 0, revolute/prismatic z
joints.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from gen.geometry import constant_transform
from gen.robot import Robot
from gen.urdf_models import panda_arm_urdf_model, ur5_urdf_model

PREFIX = Path(pin.__file__).parents[4]  # site-packages/cmeel.prefix: Pinocchio's headers and libraries
URDF_MODELS = {"panda": (panda_arm_urdf_model, "URDF panda.urdf without hand"),
               "ur5": (ur5_urdf_model, "URDF ur5_robot.urdf")}


def pinocchio_model(robot: Robot) -> tuple[pin.Model, str]:
    """The Pinocchio model to benchmark against and where it came from."""
    if robot.name in URDF_MODELS:
        build, source = URDF_MODELS[robot.name]
        model = build()
        model.gravity.linear = np.array(robot.gravity, dtype=float)
        return model, source
    return model_from_robot(robot), f"robot file {robot.source.name}"


def model_from_robot(robot: Robot) -> pin.Model:
    """Standard DH: ^{i-1}T_i(q) = Rz(q) C_i, so joint i sits in frame i-1 and link i's inertia
    (frame i) is C_i-transformed into it. Modified DH: ^{i-1}T_i(q) = C_i Rz(q)."""
    model = pin.Model()
    model.name = robot.name
    model.gravity.linear = np.array(robot.gravity, dtype=float)
    parent, previous = 0, pin.SE3.Identity()
    for i, link in enumerate(robot.links):
        constant = pin.SE3(constant_transform(link, robot.convention))
        inertia = pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia_tensor()))
        if robot.convention == "standard":
            placement, inertia = previous, constant.act(inertia)
        else:
            placement = constant
        joint = pin.JointModelRZ() if link.revolute else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, placement, f"joint{i + 1}")
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        previous = constant
    return model


def synthetic_robot_file(ndof: int) -> str:
    """A TOML robot file of an N-DOF revolute chain (standard DH, alpha alternating -pi/2,
    pi/2; link lengths and inertias varying with i) for timing the generator."""
    rows = []
    for i in range(ndof):
        mass = 3.0 / (1 + 0.3 * i)
        rows.append(
            "[[link]]\n"
            'joint = "revolute"\n'
            f"a = {0.05 * (i % 3)}\n"
            f'alpha = "{"-" if i % 2 == 0 else ""}pi/2"\n'
            f"d = {0.3 if i % 2 == 0 else 0.0}\n"
            "theta = 0.0\n"
            f"mass = {mass:.6f}\n"
            f"com = [{0.01 * (i % 4):.3f}, {0.1 / (1 + i):.4f}, {-0.02 * math.cos(i):.4f}]\n"
            f"inertia = [{0.02 * mass:.6f}, {0.018 * mass:.6f}, {0.012 * mass:.6f}, 0.0001, -0.0002, 0.0003]\n"
        )
    header = f'name = "chain{ndof}"\nconvention = "standard"\ngravity = [0.0, 0.0, -9.81]\n\n'
    return header + "\n".join(rows)


RANDOM_SEED = 27


def random_robot_file(ndof: int, seed: int = RANDOM_SEED) -> str:
    """A TOML robot file of a random N-DOF revolute chain, standard DH, named randomN: every a
    and d non-zero (0.05-0.3 m, either sign), the twists of joints 1, 3, 5, ... +-pi/2 and of joints
    2, 4, 6, ... arbitrary (0.2-1.3 rad, either sign: away from 0 and +-pi/2), masses 0.5-3 kg, the centre of mass
    anywhere within 5 cm of the frame origin, and the inertia of a solid box (sides 2-20 cm) in a
    random orientation: no zero, +-1 or pi/2 entry that the generator could exploit except the
    right angles of half the twists."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(ndof):
        a, d = (rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.3) for _ in range(2))
        alpha = f'"{rng.choice(["-", ""])}pi/2"' if i % 2 == 0 else f"{rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 1.3):.6f}"
        mass = rng.uniform(0.5, 3.0)
        sides = rng.uniform(0.02, 0.2, 3) ** 2
        principal = mass / 12.0 * (sides.sum() - sides)
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        tensor = rotation @ np.diag(principal) @ rotation.T
        com = rng.uniform(-0.05, 0.05, 3)
        rows.append(
            "[[link]]\n"
            'joint = "revolute"\n'
            f"a = {a:.6f}\nalpha = {alpha}\nd = {d:.6f}\ntheta = 0.0\nmass = {mass:.6f}\n"
            f"com = [{', '.join(f'{c:.6f}' for c in com)}]\n"
            f"inertia = [{', '.join(f'{tensor[r, c]:.9f}' for r, c in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))}]\n"
        )
    header = f'name = "random{ndof}"\nconvention = "standard"\ngravity = [0.0, 0.0, -9.81]\n\n'
    return header + "\n".join(rows)
