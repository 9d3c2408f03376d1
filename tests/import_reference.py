"""Test support: independent references for robots imported from URDF and MJCF files.

* Pinocchio: `pin.buildModelFromUrdf` on the unmodified file, every joint that is not on the
  chain locked (`pin.buildReducedModel`) at the value the conversion locked it at, or 0 (the
  joints of the fixed base: their value plays no part in the chain's dynamics, except those
  between the root and the chain's base, where 0 is what the conversion assumes too).
* MuJoCo: the compiled model of the same MJCF file, every joint that is not on the chain held
  at its locked value (or qpos0) with zero velocity and acceleration; `mj_fullM`, `mj_rne`,
  and `qfrc_bias` of a copy with gravity switched off (V) and at zero velocity (G).

Both also give `gravity_terms`, the largest ||G|| with gravity of the same magnitude turned along
x, y or z: the size of the terms G sums, against which a G that is 0 up to round-off is measured.

Neither uses gen: the states are plain arrays, the joints are matched by name.
V is computed directly (inverse dynamics at zero acceleration without gravity), not as
nonLinearEffects - G, whose cancellation would cost the reference its last digits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from gen.urdf_models import ROBOTS_SHARE  # noqa: F401 (for the tests)


def _set(model: pin.Model, q: np.ndarray, joint: int, value: float) -> None:
    """Joint `joint`'s configuration at angle / position `value` (continuous joints: cos, sin)."""
    info = model.joints[joint]
    if info.nq == 2:
        q[info.idx_q:info.idx_q + 2] = np.cos(value), np.sin(value)
    else:
        q[info.idx_q] = value


def pinocchio_chain(urdf: Path, chain: list[str], locked: dict[str, float]) -> tuple[pin.Model, list[int]]:
    """Pinocchio's model of `urdf` reduced to the joints `chain`, and their joint ids in it."""
    full = pin.buildModelFromUrdf(str(urdf))
    q = pin.neutral(full)
    others = [joint for joint in range(1, full.njoints) if full.names[joint] not in chain]
    for joint in others:
        _set(full, q, joint, locked.get(full.names[joint], 0.0))
    model = pin.buildReducedModel(full, others, q) if others else full
    return model, [model.getJointId(name) for name in chain]


def pinocchio_chain_values(model: pin.Model, joints: list[int], states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """M, V, G, V + G (nonLinearEffects), tau of the chain's joints (in `joints` order) at each state."""
    data = model.createData()
    still = model.copy()
    still.gravity.linear = np.zeros(3)
    still_data = still.createData()
    turned = []  # gravity of the same magnitude along x, y and z: the size of G's terms
    for axis in np.eye(3):
        copy = model.copy()
        copy.gravity.linear = axis * np.linalg.norm(model.gravity.linear)
        turned.append((copy, copy.createData()))
    v = [model.joints[joint].idx_v for joint in joints]
    values = {"mass_matrix": [], "coriolis": [], "gravity": [], "bias": [], "inverse_dynamics": [],
              "gravity_terms": []}
    for q_chain, qd_chain, qdd_chain in zip(states["q"], states["qd"], states["qdd"]):
        q, qd, qdd = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
        for joint, value in zip(joints, q_chain):
            _set(model, q, joint, value)
        qd[v], qdd[v] = qd_chain, qdd_chain
        mass = pin.crba(model, data, q)
        values["mass_matrix"].append((np.triu(mass) + np.triu(mass, 1).T)[np.ix_(v, v)])
        values["gravity"].append(pin.computeGeneralizedGravity(model, data, q)[v])
        values["gravity_terms"].append(max(np.linalg.norm(pin.computeGeneralizedGravity(copy, copy_data, q)[v])
                                           for copy, copy_data in turned))
        values["coriolis"].append(pin.rnea(still, still_data, q, qd, np.zeros(model.nv))[v])
        values["bias"].append(pin.nonLinearEffects(model, data, q, qd)[v])
        values["inverse_dynamics"].append(pin.rnea(model, data, q, qd, qdd)[v])
    return {quantity: np.array(rows) for quantity, rows in values.items()}


def mjcf_from_urdf(urdf: Path, folder: Path) -> Path:
    """The MJCF MuJoCo's own converter writes from `urdf` (MjModel.from_xml_path, then
    mj_saveLastXML), after removing the <visual> and <collision> geometry, whose meshes
    MuJoCo would have to load (and cannot, for .dae)."""
    root = ElementTree.parse(urdf).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    bare = folder / f"{urdf.stem}.urdf"
    bare.write_text(ElementTree.tostring(root, encoding="unicode"))
    model = mujoco.MjModel.from_xml_path(str(bare))
    mjcf = folder / f"{urdf.stem}.xml"
    mujoco.mj_saveLastXML(str(mjcf), model)
    return mjcf


def mujoco_chain_values(mjcf: Path, chain: list[str], locked: dict[str, float],
                        states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """M (with armature), V, G, V + G (qfrc_bias), tau (mj_rne: without armature) of the chain's joints."""
    model = mujoco.MjModel.from_xml_path(str(mjcf))
    still = mujoco.MjModel.from_xml_path(str(mjcf))
    still.opt.gravity[:] = 0.0
    data, still_data = mujoco.MjData(model), mujoco.MjData(still)
    turned = []  # gravity of the same magnitude along x, y and z: the size of G's terms
    for axis in np.eye(3):
        copy = mujoco.MjModel.from_xml_path(str(mjcf))
        copy.opt.gravity[:] = axis * np.linalg.norm(model.opt.gravity)
        turned.append((copy, mujoco.MjData(copy)))
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in chain]
    assert min(ids) >= 0, f"a chain joint is not in {mjcf}"
    qpos = [int(model.jnt_qposadr[j]) for j in ids]
    dofs = [int(model.jnt_dofadr[j]) for j in ids]
    held = {int(model.jnt_qposadr[j]): value for name, value in locked.items()
            if (j := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)) >= 0}
    values = {"mass_matrix": [], "coriolis": [], "gravity": [], "bias": [], "inverse_dynamics": [],
              "gravity_terms": []}
    for q, qd, qdd in zip(states["q"], states["qd"], states["qdd"]):
        for d in (data, still_data, *(copy_data for _, copy_data in turned)):
            d.qpos[:] = model.qpos0
            for address, value in held.items():
                d.qpos[address] = value
            d.qpos[qpos] = q
            d.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        mass = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass)
        values["mass_matrix"].append(mass[np.ix_(dofs, dofs)])
        values["gravity"].append(data.qfrc_bias[dofs].copy())
        for copy, copy_data in turned:
            mujoco.mj_forward(copy, copy_data)
        values["gravity_terms"].append(max(np.linalg.norm(copy_data.qfrc_bias[dofs]) for _, copy_data in turned))
        still_data.qvel[dofs] = qd
        mujoco.mj_forward(still, still_data)
        values["coriolis"].append(still_data.qfrc_bias[dofs].copy())
        data.qvel[dofs] = qd
        mujoco.mj_forward(model, data)
        values["bias"].append(data.qfrc_bias[dofs].copy())
        data.qacc[:] = 0.0
        data.qacc[dofs] = qdd
        tau = np.zeros(model.nv)
        mujoco.mj_rne(model, data, 1, tau)
        values["inverse_dynamics"].append(tau[dofs])
    return {quantity: np.array(rows) for quantity, rows in values.items()}
