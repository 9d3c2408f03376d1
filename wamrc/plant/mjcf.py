"""The MuJoCo model of a robot file, built with MuJoCo's own model-editing API (`mujoco.MjSpec`):
one body per link from the DH table and link inertias. `mjcf` gives the same model as MJCF text
(`MjSpec.to_xml`), which MuJoCo's viewer opens.

Every link becomes one MuJoCo body whose frame sits on the link's joint axis, so the hinge (or
slide) is always about/along the body's z axis at the body origin:
- standard DH (Spong, thesis eq. 10): joint i turns about z_{i-1}; the body of link i is frame
  i-1 turned by q_i, and link i's own frame i (where its COM and inertia are given) is
  ^{i-1}T_i(0) in body coordinates, because ^{i-1}T_i(q) = Rz(q) ^{i-1}T_i(0) (Tz(q) for a
  prismatic joint);
- modified DH (Craig): frame i is on joint i's axis, ^{i-1}T_i(q) = ^{i-1}T_i(0) Rz(q), so the
  body of link i is frame i at q = 0 and the inertial data is used as given.
The robot file holds the inertia TENSOR about the COM in frame-i axes; MuJoCo's `fullinertia`
takes the same tensor (off-diagonals are tensor entries, not products of inertia), rotated
here into body axes. Geoms are visual only (no mass, no collision).

Idealised links (a point mass, a massless link, a slender rod, a tensor violating the triangle
inequality) are valid robot data that MuJoCo cannot simulate as given: a moving body needs a
positive mass and positive principal moments that satisfy the triangle inequality. They are
handled the MuJoCo way, by its compiler's boundmass and boundinertia (lower bounds, PlantOptions
.bound_mass / .bound_inertia) and balanceinertia (all three moments set to their mean when one
exceeds the sum of the other two). `compile_plant` reports every body the compiler changed, and
by how much, as one warning each, and gives the robot MuJoCo simulates (the bounded values),
against which the plant's dynamics are exact. A principal moment within the validator's
tolerance below zero is given to MuJoCo in principal axes, so that boundinertia raises it.
Sources: MuJoCo documentation, XML reference, `compiler` (boundmass, boundinertia,
balanceinertia) and `inertial` (fullinertia, diaginertia).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import mujoco
import numpy as np

from gen.geometry import constant_transform
from gen.robot import Link, Robot, RobotFileWarning, principal_moments

INTEGRATORS = ("RK4", "implicitfast", "Euler", "implicit")
FRICTION_FIELD = "wamrc_friction"  # custom numeric: d0, d1, R per joint (eq. 169), read by the callback
LINK_RADIUS = 0.03
JOINT_RADIUS = 0.045
COLOURS = ((0.55, 0.58, 0.62, 1.0), (0.85, 0.55, 0.25, 1.0))


@dataclass(frozen=True)
class PlantOptions:
    """Choices of the MuJoCo plant. Defaults are the thesis' plant (section 5.5.1): 100 us
    step, no joint damping, no armature, no contacts, joint limits on.

    Integrator: MuJoCo's semi-implicit Euler. It is the only choice that runs the thesis'
    600,000 steps of a 60 s rollout in about a second here (1.6 us per step of the WAM's closed
    loop on the 2-core CI machine, with wamrc/plant/plant_step.c; RK4 costs four forward passes,
    6.6 us). For this model (no damping, no actuators) "implicitfast" gives bit-identical
    results at 18 % more cost. Against RK4 at
    the same 100 us step the sampled joint angles differ by at most about 1.5e-4 rad; the
    tables' int |u| by < 0.03 %, their int |e| by 1-2 % for RC and up to 8 % for CT with D0 and
    no friction (whose error is only the zero-order-hold residue), and every conclusion of
    Tables 2-5 comes out the same. `python -m wamrc tables` reports that check, and the
    commands take --integrator RK4 for the accurate, 4x slower plant.

    bound_mass [kg] and bound_inertia [kg m^2]: MuJoCo's compiler boundmass and boundinertia,
    the least mass and principal moment of every body (idealised links only; every link of
    the shipped robots is far above them).

    rotor_inertia and joint_friction: the robot file's drive model (gen.drives) in MuJoCo's
    terms, joint armature = rotor_inertia, damping = viscous and frictionloss = coulomb. MuJoCo's
    friction loss is a dry-friction constraint (its force at most frictionloss, opposing the
    motion), where the generated NAME_friction smooths the sign with tanh(qd / coulomb_width):
    the two agree to 4.2e-9 of F_c for |qd| >= 10 coulomb_width."""

    timestep: float = 1e-4
    integrator: str = "Euler"
    joint_limits: bool = True
    rotor_inertia: bool = False
    joint_friction: bool = False
    visual: bool = True
    bound_mass: float = 1e-6
    bound_inertia: float = 1e-9

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator: unknown value {self.integrator!r} (expected one of {list(INTEGRATORS)})")
        if not self.timestep > 0.0:
            raise ValueError(f"timestep: must be positive, got {self.timestep}")
        for name in ("bound_mass", "bound_inertia"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}: must be positive, got {getattr(self, name)}")


class PlantError(ValueError):
    """MuJoCo cannot compile the plant of a robot file; one line: `file: field: reason`."""


@dataclass(frozen=True)
class CompiledPlant:
    """The MuJoCo model of a robot file: `spec` (its MJCF is spec.to_xml()), the compiled
    `model`, `simulated` (the robot with the mass and inertia MuJoCo uses: the robot file's,
    except for the links its compiler bounded or balanced) and one warning per such change."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    simulated: Robot
    warnings: tuple[RobotFileWarning, ...]


@dataclass(frozen=True)
class BodyFrame:
    """Where link i's MuJoCo body sits and where its DH frame i is, as 4x4 transforms."""

    parent_from_body: np.ndarray  # body pose in the parent body at q = 0
    body_from_link: np.ndarray  # DH frame i in body coordinates
    next_joint_path: tuple[np.ndarray, ...]  # polyline (body coords) to the next joint's origin


def body_frames(robot: Robot) -> list[BodyFrame]:
    """The MuJoCo body frame of every link (see the module docstring)."""
    at_zero = [constant_transform(link, robot.convention) for link in robot.links]
    frames = []
    for i, link in enumerate(robot.links):
        if robot.convention == "standard":
            parent_from_body = at_zero[i - 1] if i > 0 else np.eye(4)
            body_from_link = at_zero[i]
            # Rz(theta) Tz(d) then Tx(a): elbow at (0, 0, d), end at frame i's origin
            path = (np.array([0.0, 0.0, link.d]), at_zero[i][:3, 3])
        else:
            parent_from_body = at_zero[i]
            body_from_link = np.eye(4)
            if i + 1 < robot.ndof:
                # Rx(alpha_i) Tx(a_i) then Rz Tz(d_{i+1}): elbow at (a_i, 0, 0)
                nxt = at_zero[i + 1]
                path = (np.array([robot.links[i + 1].a, 0.0, 0.0]), nxt[:3, 3])
            else:
                path = ()
        frames.append(BodyFrame(parent_from_body, body_from_link, path))
    return frames


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat


def _rotation(quat: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat, dtype=float))
    return matrix.reshape(3, 3)


def plant_spec(robot: Robot, options: PlantOptions = PlantOptions()) -> mujoco.MjSpec:
    """The MuJoCo model of `robot` as an MjSpec, one body per link (see the module docstring)."""
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = False
    spec.compiler.boundmass = options.bound_mass
    spec.compiler.boundinertia = options.bound_inertia
    spec.compiler.balanceinertia = True
    spec.compiler.savecompiled = False  # to_xml: the values as given, to the last bit, not 6 digits
    spec.compiler.savecanonical = False  # ... in the notation given (fullinertia, fromto)
    spec.option.timestep = options.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{options.integrator.upper()}")
    spec.option.gravity = robot.gravity
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    visual = spec.add_default("visual", spec.default)
    visual.geom.contype, visual.geom.conaffinity, visual.geom.group = 0, 0, 1
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1920, 1080
    spec.visual.headlight.ambient = (0.35, 0.35, 0.35)
    spec.visual.headlight.diffuse = (0.55, 0.55, 0.55)
    spec.visual.headlight.specular = (0.1, 0.1, 0.1)
    if options.visual:
        _add_scene(spec, visual)
    parent = spec.worldbody
    for i, (link, frame) in enumerate(zip(robot.links, body_frames(robot))):
        n = i + 1
        body = parent.add_body(name=f"link{n}", pos=frame.parent_from_body[:3, 3],
                               quat=_quaternion(frame.parent_from_body[:3, :3]))
        _set_inertial(body, link, frame)
        joint = body.add_joint(name=f"joint{n}", axis=(0.0, 0.0, 1.0), pos=(0.0, 0.0, 0.0),
                               type=mujoco.mjtJoint.mjJNT_HINGE if link.revolute else mujoco.mjtJoint.mjJNT_SLIDE)
        if options.joint_limits and link.limits is not None:
            joint.limited, joint.range = mujoco.mjtLimited.mjLIMITED_TRUE, link.limits
        else:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        if options.rotor_inertia and link.rotor_inertia:
            joint.armature = link.rotor_inertia
        if options.joint_friction:
            # damping holds MuJoCo 4's polynomial coefficients, the linear one first
            joint.damping, joint.frictionloss = (link.viscous or 0.0, 0.0, 0.0), link.coulomb or 0.0
            joint.solref_friction = (2.0 * options.timestep, 1.0)  # the stiffest dry friction MuJoCo allows
        if options.visual:
            colour = COLOURS[n % 2]
            body.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(JOINT_RADIUS, 0.0, 0.0), rgba=colour)
            points = [np.zeros(3), *frame.next_joint_path]
            for start, end in zip(points[:-1], points[1:]):
                if np.linalg.norm(end - start) > 1e-9:
                    body.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.concatenate([start, end]),
                                  size=(LINK_RADIUS, 0.0, 0.0), rgba=colour)
        parent = body
    friction = [value for link in robot.links for value in (0.0, 0.0, link.transmission or 0.0)]
    spec.add_numeric(name=FRICTION_FIELD, size=len(friction), data=friction)
    return spec


def _add_scene(spec: mujoco.MjSpec, visual: mujoco.MjsDefault) -> None:
    """Sky, floor, light and base plate (visual only)."""
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=(0.92, 0.94, 0.97), rgb2=(0.55, 0.62, 0.7), width=32, height=512)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=(0.82, 0.82, 0.82), rgb2=(0.7, 0.7, 0.7), width=512, height=512)
    floor = spec.add_material(name="floor", texrepeat=(8.0, 8.0), reflectance=0.05)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(pos=(1.0, -1.0, 3.0), dir=(-0.3, 0.3, -1.0), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=(0.6, 0.6, 0.6))
    spec.worldbody.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_PLANE, size=(2.0, 2.0, 0.01), pos=(0.0, 0.0, -0.05),
                            material="floor")
    spec.worldbody.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(0.08, 0.025, 0.0),
                            pos=(0.0, 0.0, -0.025), rgba=COLOURS[0])


def _set_inertial(body: mujoco.MjsBody, link: Link, frame: BodyFrame) -> None:
    """Mass, COM and inertia tensor of `link` in body coordinates: as `fullinertia`, or, for a
    tensor with a principal moment (within tolerance) below zero, which `fullinertia` refuses,
    as principal moments and axes, which boundinertia then raises."""
    rotation, origin = frame.body_from_link[:3, :3], frame.body_from_link[:3, 3]
    tensor = rotation @ np.array(link.inertia_tensor()) @ rotation.T
    body.explicitinertial = True
    body.mass = link.mass
    body.ipos = rotation @ np.array(link.com) + origin
    moments, axes = np.linalg.eigh(tensor)
    if moments[0] >= 0.0:
        body.fullinertia = (tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2])
    else:
        axes[:, 2] *= np.linalg.det(axes)  # a proper rotation
        body.inertia, body.iquat = moments, _quaternion(axes)


def compile_plant(robot: Robot, options: PlantOptions = PlantOptions()) -> CompiledPlant:
    """Compile the plant of `robot`; raise PlantError (naming the link) if MuJoCo cannot."""
    spec = plant_spec(robot, options)
    try:
        model = spec.compile()
    except ValueError as error:
        lines = str(error).splitlines()
        element = re.search(r"Element name '(?:link|joint)(\d+)'", str(error))
        where = f"link[{element.group(1)}]" if element else "plant"
        raise PlantError(f"{robot.source}: {where}: MuJoCo cannot compile the plant ({lines[0] if lines else error})") \
            from None
    links, warnings = [], []
    for i, (link, frame) in enumerate(zip(robot.links, body_frames(robot))):
        simulated, changes = _simulated_link(link, frame, model, i + 1, options)
        links.append(simulated)
        warnings += [RobotFileWarning(str(robot.source), f"link[{i + 1}].{key}", f"MuJoCo plant: {change}")
                     for key, change in changes]
    return CompiledPlant(spec, model, dataclasses.replace(robot, links=tuple(links)), tuple(warnings))


def _simulated_link(link: Link, frame: BodyFrame, model: mujoco.MjModel, body: int,
                    options: PlantOptions) -> tuple[Link, list[tuple[str, str]]]:
    """Link `link` with the mass and inertia tensor MuJoCo compiled for it (frame-i axes), and
    what changed: (field, description). Changes below 1e-12 of the largest moment are rounding
    of MuJoCo's principal-axes decomposition, not changes."""
    rotation = frame.body_from_link[:3, :3]
    axes = _rotation(model.body_iquat[body])
    tensor = rotation.T @ axes @ np.diag(model.body_inertia[body]) @ axes.T @ rotation
    before, after = principal_moments(link.inertia), np.sort(model.body_inertia[body])
    changes = []
    mass = float(model.body_mass[body])
    if mass != link.mass:
        changes.append(("mass", f"{link.mass:.6g} kg raised to {mass:.6g} kg (boundmass)"))
    scale = max(np.abs(before).max(), np.abs(after).max())
    if np.abs(after - before).max() > 1e-12 * scale:
        raised = np.maximum(before, options.bound_inertia)
        how = [name for name, used in (("boundinertia", bool((before < options.bound_inertia).any())),
                                       ("balanceinertia", bool(raised[2] > raised[0] + raised[1]))) if used]
        changes.append(("inertia", f"principal moments {_moments(before)} changed to {_moments(after)} kg m^2 "
                                   f"({', '.join(how) or 'MuJoCo compiler'})"))
    if not changes:
        return link, []
    full = (tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2])
    return dataclasses.replace(link, mass=mass, inertia=tuple(float(v) for v in full)), changes


def _moments(values: np.ndarray) -> list[float]:
    return [float(f"{value:.6g}") for value in values]


def mjcf(robot: Robot, options: PlantOptions = PlantOptions()) -> str:
    """The MJCF document of `robot` (a string), one body per link, see the module docstring."""
    return plant_spec(robot, options).to_xml()
