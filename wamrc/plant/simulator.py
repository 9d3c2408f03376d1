"""The MuJoCo plant of Case 2 (thesis section 5.5): the arm's MuJoCo model built from its robot
file (wamrc.plant.mjcf), the joint friction of eq. 169 added to the applied torque (eq. 171) inside
MuJoCo at every integrator stage, and the torque input held between controller samples.

The plant always simulates the robot file's own description (D0); parametric error lives only
in the controller's feedback linearisation (wamrc.control.linearization).
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

from gen.robot import Robot
from wamrc.plant.mjcf import FRICTION_FIELD, PlantError, PlantOptions, body_frames, compile_plant, mjcf
from wamrc.plant.native import MJ_STEP, MJCB_TIME, load_library

__all__ = ["Plant", "PlantError", "PlantOptions", "body_frames", "mjcf", "install_friction_callback"]

FRICTION_SOURCE = Path(__file__).with_name("friction_passive.c")
STEP_SOURCE = Path(__file__).with_name("plant_step.c")


@cache
def plant_step_function() -> ctypes._CFuncPtr:
    """plant_step.c's wamrc_plant_step(m, d, nstep, mj_step, &mjcb_time)."""
    function = load_library(STEP_SOURCE).wamrc_plant_step
    function.restype = None
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    return function


def install_friction_callback() -> None:
    """Point MuJoCo's (process-global) passive-force callback at the C friction of eq. 169.
    It acts only on models carrying our custom numeric field FRICTION_FIELD."""
    library = load_library(FRICTION_SOURCE)
    mujoco.set_mjcb_passive(library.wamrc_friction_passive)


class Plant:
    """One MuJoCo simulation of `robot`: `step(tau, nstep)` holds tau for nstep plant steps.

    `simulated` is the robot MuJoCo simulates: `robot` itself, except for idealised links that
    MuJoCo's compiler bounded (see wamrc.plant.mjcf); `warnings` says which and by how much.
    Raises PlantError, naming the link, if MuJoCo cannot compile the model."""

    def __init__(self, robot: Robot, options: PlantOptions = PlantOptions()):
        self.robot, self.options = robot, options
        compiled = compile_plant(robot, options)
        self.xml = compiled.spec.to_xml()
        self.model, self.simulated, self.warnings = compiled.model, compiled.simulated, compiled.warnings
        self.data = mujoco.MjData(self.model)
        self._step = plant_step_function()
        install_friction_callback()
        field = self.model.numeric(FRICTION_FIELD).id
        start = self.model.numeric_adr[field]
        self._friction_coefficients = self.model.numeric_data[start:start + 3 * self.ndof]  # a view

    @property
    def ndof(self) -> int:
        """Number of joints N."""
        return self.robot.ndof

    @property
    def timestep(self) -> float:
        """The plant's integration step [s] (PlantOptions.timestep)."""
        return float(self.model.opt.timestep)

    def add_payload(self, payload) -> None:
        """Fix an unmodelled rigid body (an imperfections.Payload: mass, COM and COM inertia
        tensor in the last link's DH frame N) to the last link: the link's body takes the
        combined mass, COM and inertia (parallel-axis theorem), which is the same rigid body as a
        welded child for the dynamics; MuJoCo's derived constants are recomputed (mj_setConst)."""
        body = self.model.nbody - 1
        frame = body_frames(self.robot)[-1].body_from_link
        rotation, origin = frame[:3, :3], frame[:3, 3]
        ixx, iyy, izz, ixy, ixz, iyz = payload.inertia
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        link_axes = np.zeros(9)
        mujoco.mju_quat2Mat(link_axes, self.model.body_iquat[body])
        link_axes = link_axes.reshape(3, 3)
        parts = [(float(self.model.body_mass[body]), self.model.body_ipos[body].copy(),
                  link_axes @ np.diag(self.model.body_inertia[body]) @ link_axes.T),
                 (float(payload.mass), rotation @ np.asarray(payload.com, dtype=float) + origin,
                  rotation @ tensor @ rotation.T)]
        mass = sum(m for m, _, _ in parts)
        com = sum(m * c for m, c, _ in parts) / mass
        inertia = sum(i + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com))
                      for m, c, i in parts)
        principal, axes = np.linalg.eigh(inertia)
        if np.linalg.det(axes) < 0:
            axes[:, 0] = -axes[:, 0]
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(axes).reshape(9))
        self.model.body_mass[body] = mass
        self.model.body_ipos[body] = com
        self.model.body_iquat[body] = quaternion
        self.model.body_inertia[body] = principal
        mujoco.mj_setConst(self.model, self.data)

    def set_friction(self, d0: float, d1: float) -> None:
        """The coefficients of eq. 169 [N m s/rad], the same on every joint (section 5.5)."""
        if d1 != 0.0:
            missing = [i + 1 for i, link in enumerate(self.robot.links) if link.transmission is None]
            if missing:
                raise ValueError(f"{self.robot.source}: link[{missing[0]}].transmission: missing, but the "
                                 f"friction model (eq. 169) needs R_i when d1 = {d1} != 0")
        coefficients = self._friction_coefficients.reshape(self.ndof, 3)
        coefficients[:, 0] = d0
        coefficients[:, 1] = d1

    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> None:
        """Back to t = 0 at (q, qd) (default rest at q = 0); the friction coefficients stay."""
        mujoco.mj_resetData(self.model, self.data)
        if q is not None:
            self.data.qpos[:] = q
        if qd is not None:
            self.data.qvel[:] = qd
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        """Joint positions (a live view: copy before keeping it)."""
        return self.data.qpos

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (a live view)."""
        return self.data.qvel

    def step(self, tau: np.ndarray, nstep: int = 1) -> None:
        """Apply tau (held, zero-order) for `nstep` plant steps; friction is added inside.

        The steps are MuJoCo's mj_step, bit for bit, made cheaper by plant_step.c (constraint
        stage skipped while no joint limit is active, profiler timer suspended: d.timer stays
        unrecorded). During a step the model's disable flags change; they are restored after."""
        self.data.qfrc_applied[:] = tau
        self._step(self.model._address, self.data._address, nstep, MJ_STEP, MJCB_TIME)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's joint-space inertia M(q) (dense)."""
        self._set_state(q, np.zeros(self.ndof))
        dense = np.zeros((self.ndof, self.ndof))
        mujoco.mj_fullM(self.model, self.data, dense)
        return dense

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """MuJoCo's qfrc_bias = C(q, qd) qd + G(q), i.e. V + G."""
        self._set_state(q, qd)
        return self.data.qfrc_bias.copy()

    def passive(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The passive joint forces MuJoCo applies at (q, qd): the friction of eq. 169."""
        self._set_state(q, qd)
        return self.data.qfrc_passive.copy()

    def _set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        mujoco.mj_forward(self.model, self.data)
