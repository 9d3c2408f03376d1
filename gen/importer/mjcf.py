"""MJCF -> gen.importer.tree.Tree, through MuJoCo's own compiler.

`mujoco.MjSpec.from_file(...).compile()` resolves what only MuJoCo should resolve: defaults and
`childclass`, `<frame>`s, angle units and Euler sequences, `inertiafromgeom` (a body's inertia
from its geoms), `ref` (qpos0). The tree is read off the compiled MjModel, the numbers MuJoCo
simulates with:

- a body with no joint is welded to its parent (a fixed joint);
- a body with joints j1 ... jk becomes k joints in a row with massless links between them
  (MuJoCo applies a body's joints in order, each about its axis through its anchor `jnt_pos`);
  the link after the last joint carries the body's inertia, and its frame is the body frame
  moved to that joint's anchor, so that it turns about its own origin as a URDF link does;
- a joint's `ref` is folded into its origin (the body is at its modelled pose when q = ref);
- hinge -> revolute (continuous when not limited), slide -> prismatic, ball -> spherical,
  free -> floating; `range` -> limits, `actuatorfrcrange` -> effort, `armature` -> rotor
  inertia, `damping` -> viscous friction, `frictionloss` -> Coulomb friction;
- an active equality constraint is kept as a coupling of the bodies and joints it names, which
  gen.importer.chain refuses on the moving part (a closed loop or coupled joints);
- gravity is the model's `option/gravity`, in the world frame;
- the frames --tool may name (Tree.frames): a body whose link frame sits at its last joint's
  anchor (its body frame, moved back), and every named site (on its body; a site named like a
  body is shadowed by the body).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gen.importer.tree import Inertial, Joint, Tree, homogeneous, joint_element, rotation_about, tree
from gen.robot import RobotFileError, RobotFileWarning

KINDS = {0: "floating", 1: "spherical", 2: "prismatic", 3: "revolute"}  # mjtJoint: free, ball, slide, hinge


def read_mjcf(path: Path, raw: bytes, sha256: str) -> Tree:
    """The tree of the MJCF file at `path` (`raw`: its bytes, already read and hashed)."""
    import mujoco

    try:
        model = mujoco.MjSpec.from_file(str(path)).compile()
    except Exception as error:  # noqa: BLE001 - MuJoCo reports every compile failure as a ValueError-like
        raise RobotFileError(path, "file", f"MuJoCo cannot compile it ({error})") from None
    body_names = [model.body(b).name or f"body{b}" for b in range(model.nbody)]
    joint_names = [model.joint(j).name or f"joint{j}" for j in range(model.njnt)]
    anchors = [np.array(model.jnt_pos[model.body_jntadr[b] + model.body_jntnum[b] - 1]) if model.body_jntnum[b]
               else np.zeros(3) for b in range(model.nbody)]
    links: list[tuple[str, Inertial | None]] = [(body_names[0], None)]
    joints: list[Joint] = []
    warnings: list[RobotFileWarning] = []
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        placement = homogeneous(np.eye(3), -anchors[parent]) @ _pose(mujoco, model.body_pos[b], model.body_quat[b])
        name, previous, anchor = body_names[b], body_names[parent], np.zeros(3)
        body_joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
        if not body_joints:
            joints.append(Joint(f"{name} (welded)", "fixed", previous, name, placement))
        for k, j in enumerate(body_joints):
            child = name if k == len(body_joints) - 1 else f"{name}:{joint_names[j]}"
            position = np.array(model.jnt_pos[j])
            origin = placement @ homogeneous(np.eye(3), position - anchor) if k == 0 else \
                homogeneous(np.eye(3), position - anchor)
            joints.append(_joint(model, j, joint_names[j], previous, child, origin, warnings, path))
            if child != name:
                links.append((child, None))
            previous, anchor = child, position
        inertia_frame = homogeneous(np.eye(3), -anchors[b]) @ _pose(mujoco, model.body_ipos[b], model.body_iquat[b])
        links.append((name, Inertial(float(model.body_mass[b]), inertia_frame, np.diag(model.body_inertia[b]))))
    result = tree(path, sha256, "MJCF", _model_name(model), links, joints, np.array(model.opt.gravity))
    frames = {}
    for i in range(model.nsite):
        body = int(model.site_bodyid[i])
        frames[model.site(i).name] = (body_names[body], homogeneous(np.eye(3), -anchors[body])
                                      @ _pose(mujoco, model.site_pos[i], model.site_quat[i]))
    frames.pop("", None)
    for b in range(model.nbody):
        frames.pop(body_names[b], None)
        if anchors[b].any():
            frames[body_names[b]] = (body_names[b], homogeneous(np.eye(3), -anchors[b]))
    return replace(_with_couplings(result, model, body_names, joint_names, tuple(warnings)), frames=frames)


def _pose(mujoco, position, quaternion) -> np.ndarray:
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(quaternion, dtype=float))
    return homogeneous(rotation.reshape(3, 3), np.asarray(position, dtype=float))


def _joint(model, j: int, name: str, parent: str, child: str, origin: np.ndarray, warnings: list[RobotFileWarning],
           path: Path) -> Joint:
    kind = KINDS[int(model.jnt_type[j])]
    axis = np.array(model.jnt_axis[j], dtype=float) if kind in ("revolute", "prismatic") else None
    limited = bool(model.jnt_limited[j])
    if kind == "revolute" and not limited:
        kind = "continuous"
    reference = float(model.qpos0[model.jnt_qposadr[j]]) if axis is not None else 0.0
    if reference != 0.0:  # the body is at its modelled pose at q = ref
        motion = rotation_about(axis, -reference) if kind != "prismatic" else np.eye(3)
        shift = -reference * axis if kind == "prismatic" else np.zeros(3)
        origin = origin @ homogeneous(motion, shift)
    dof = int(model.jnt_dofadr[j])
    effort = None
    if model.jnt_actfrclimited[j]:
        low, high = (float(v) for v in model.jnt_actfrcrange[j])
        effort = min(-low, high) if min(-low, high) > 0 else None
        if low != -high:
            warnings.append(RobotFileWarning(str(path), joint_element(name) + ".actuatorfrcrange",
                                             f"not symmetric ({low:g}, {high:g}): effort = {effort}"))
    if float(model.jnt_stiffness[j]) != 0.0:
        warnings.append(RobotFileWarning(str(path), joint_element(name) + ".stiffness",
                                         f"{float(model.jnt_stiffness[j]):g}: a joint spring is not part of the robot "
                                         "file's model and is left out"))
    limits = (float(model.jnt_range[j][0]), float(model.jnt_range[j][1])) if limited and axis is not None else None
    return Joint(name, kind, parent, child, origin, axis, limits, effort, None,
                 float(model.dof_damping[dof]), float(model.dof_frictionloss[dof]), float(model.dof_armature[dof]))


def _model_name(model) -> str:
    names = bytes(model.names)
    return names[:names.index(b"\0")].decode("utf-8", "replace") if b"\0" in names else ""


def _with_couplings(result: Tree, model, body_names: list[str], joint_names: list[str],
                    warnings: tuple[RobotFileWarning, ...]) -> Tree:
    """The tree with the model's active equality constraints as couplings (module docstring)."""
    import mujoco

    couplings = []
    for e in range(model.neq):
        if not model.eq_active0[e]:
            continue
        kind = int(model.eq_type[e])
        ids = [int(model.eq_obj1id[e]), int(model.eq_obj2id[e])]
        element = f"equality {model.eq(e).name or str(e)!r}"
        if kind == mujoco.mjtEq.mjEQ_JOINT:
            names = {joint_names[i] for i in ids if i >= 0}
        elif kind in (mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_WELD):
            if int(model.eq_objtype[e]) == mujoco.mjtObj.mjOBJ_SITE:
                ids = [int(model.site_bodyid[i]) if i >= 0 else 0 for i in ids]
            names = {body_names[max(i, 0)] for i in ids}
        else:
            raise RobotFileError(result.source, element, "an equality constraint of this type (tendon, flex) "
                                                         "cannot be part of a serial chain's model")
        couplings.append((element, frozenset(names)))
    return replace(result, couplings=tuple(couplings), warnings=warnings)
