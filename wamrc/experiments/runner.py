"""The experiment runner: an ExperimentSpec (wamrc.experiments.schema) checked against its robot
and resolved into numbers (`resolve`), then one closed-loop rollout (`simulate`) on the MuJoCo
plant with the shipped C controller (engine "c", default) or the Python reference controllers
(engine "python"), bit-identical for every imperfection both implement.

The plant is the robot file's own description (plus an unmodelled payload, if any; plus the
file's rotor inertia and viscous / Coulomb friction with plant.rotor_inertia / joint_friction),
stepped every `plant.timestep` with the joint friction of eq. 169 inside every step (eq. 171).
Every sample time Ts the controller gets the sensed q_m, qd_m (wamrc.plant.closed_loop), computes
nu per joint (computed torque, eq. 128, or repetitive, eq. 140) and tau_c = M^(q_m) nu + V^(q_m,
qd_m) + G^(q_m) (eq. 27) with its nominal model (the parameters of controller.model, a robot file
with the plant's DH and gravity, or of the plant's own file, under the description and scale
factors; with controller.drives also the model file's rotor inertias in M^ and its friction
tau_f(qd_m) added), saturated at the robot's effort if asked. The RC's delay is eq. 139's L for the controller's period L_Ref
with cut-off wc, D = round(L / Ts) samples.

Metrics (`Rollout.summary`), on the true joint angles, e = r - q:
- the steady-state window starts when the reference becomes periodic (17 s for the thesis'
  trajectories) if the run is longer than that, else at half the run. A repetitive controller
  is still learning there (its memory fills over the first periods and converges at its loop's
  decay rate), so the summary also reports the window's second half, after that transient:
  e_late and e_peak_late (the two windows can rank controllers differently; compare both);
- e_ss: sum over joints of int |e_j| dt over the steady window (rectangle rule on the samples);
  e_peak: max |e_j| over the window and joints; tau_ratio: max_j max_k |tau_j| / effort_j of
  the applied torque over the robot file's effort (NaN if the file gives none), saturated or
  not; u_0: sum over joints of int |u_j| dt over the run; feedback: sum over joints of the
  feedback effort int |u_j - r''_j| dt over the run (int |u| is dominated by int |r''|, which
  any controller that tracks has to spend); u_hf: the largest joint's RMS of u above 50 Hz over
  the steady window (what the feedback injects beyond the task's harmonics: quantisation and
  noise through the gains, loop oscillations; wamrc.experiments.metrics); bounded: the rollout
  completed (MuJoCo did not diverge, the supervisor latched no fault) and e_peak < BOUND;
  joint_limit_samples: the samples at which some joint is at or beyond its position range
  (wamrc.experiments.verdict turns these into the run's verdict).
Per joint (`Rollout.metrics`): the four Table 1 columns, the feedback effort, u_hf and the peak
applied torque; `info["limits"]` counts the samples at or beyond each joint's position range,
over its continuous torque (the robot file's effort) and over its velocity limit.
"""

from __future__ import annotations

import dataclasses
import io
import math
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from gen.drives import drive_kinds, parameter_values
from gen.files import MEBIBYTE, UnreadableFile, read_text, shown
from gen.robot import PARAMETERS_PER_LINK, Robot, RobotFileError, load
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.firmware import CT, RC, FirmwareController, unsupervised
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.linearization import FeedbackLinearization, generated_folder, load_dynamics
from wamrc.control.repetitive import JointSwitch, RepetitiveController, corrected_delay
from wamrc.design.stability import MAX_DELAY_SAMPLES, Implementation, LoopSpec
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.dynamics.generated import find_generated
from wamrc.experiments.metrics import STEADY_STATE_FROM, absolute_integral, feedback_effort, high_frequency_rms
from wamrc.experiments.schema import ExperimentSpec
from wamrc.plant.closed_loop import DivergedError, run_closed_loop, run_python_loop
from wamrc.plant.simulator import Plant, PlantOptions
from wamrc.trajectories import JointTrajectory, Reference, SampledPeriodicReference, trajectory_a, trajectory_b

ENGINES = ("c", "python")
THESIS_CT = (64.0, 16.0)
"""KP, KD of the thesis' computed torque (section 5.2: Ts = 0.5 s, xi = 1)."""
BOUND = 0.1
"""A steady-state tracking error above 0.1 rad (5.7 degrees) counts as a lost (unbounded) run."""
TRAJECTORIES = {"A": trajectory_a, "B": trajectory_b}
MAX_SAMPLE_VALUES = 10_000_000
"""Controller samples x joints of one rollout: its dozen K x N signals then take at most ~1 GB."""
MAX_PLANT_STEPS = 100_000_000
"""Plant steps of one rollout (~5 min of MuJoCo at 3 us a step)."""
MAX_BASIS_VALUES = 1_000_000
"""An excitation reference is evaluated in chunks of samples whose Fourier basis has at most this
many values (8 MB each), whatever its length and harmonics."""
MAX_CSV_BYTES = 64 * MEBIBYTE
"""A CSV reference (one period of samples) is at most 64 MiB."""
MAX_REFERENCE = 1e4
"""|r| [rad or m] of a reference at most this (a position of 10,000 rad is a unit or typing error)."""


@dataclass(frozen=True)
class Gains:
    """Per-joint gains of both laws (CT: nu = r'' + KD e' + KP e; RC: eq. 140)."""

    ct_kp: np.ndarray
    ct_kd: np.ndarray
    rc_kp: np.ndarray
    rc_kd: np.ndarray
    rc_krc: np.ndarray

    def as_dict(self) -> dict[str, list[float]]:
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class Resolved:
    """An experiment checked against its robot, every choice turned into numbers."""

    spec: ExperimentSpec
    robot: Robot
    reference: Reference  # r, r', r'' at the K samples, K x N
    periodic_from: float
    task_period: float
    design_period: float
    repetitive: np.ndarray  # N bools: joints under RC
    gains: Gains
    delay: float  # L [s]
    parameters: np.ndarray  # the controller's nominal model p
    effort: np.ndarray  # N; inf without saturation
    plant_options: PlantOptions
    model: Robot | None = None  # the controller's model file (controller.model); None: the plant's robot

    @property
    def controller_robot(self) -> Robot:
        """The robot file whose generated run-time-parameter code the controller runs: the plant's
        (same DH and gravity as the model's), or with controller.drives the model file's drive
        variant."""
        return self.model if self.spec.controller.drives and self.model is not None else self.robot

    @property
    def nticks(self) -> int:
        return self.reference.position.shape[0]

    @property
    def substeps(self) -> int:
        return int(round(self.spec.sample_time / self.spec.plant.timestep))

    @property
    def steady_from(self) -> float:
        """Start of the steady-state window [s] (module docstring)."""
        start = max(self.periodic_from, 0.0)
        return start if start < self.spec.duration else self.spec.duration / 2.0


@dataclass
class Rollout:
    """The sampled signals of one rollout (controller samples t_k = k Ts, arrays K x N): true q,
    qd; the measured q_m, qd_m the controller saw; its nu and tau_c; the applied torque; the
    reference's r''. `info`: engine, integrator, timestep, plant_steps, controller_samples,
    cpu_time_s, samples_at_joint_limits, limits (`limit_samples`), fault."""

    time: np.ndarray
    reference: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    nu: np.ndarray
    tau: np.ndarray
    sample_time: float
    wall_time: float
    experiment: object | None = None
    info: dict = field(default_factory=dict)
    q_measured: np.ndarray | None = None
    qd_measured: np.ndarray | None = None
    tau_applied: np.ndarray | None = None
    steady_from: float = STEADY_STATE_FROM
    effort: np.ndarray | None = None
    reference_acceleration: np.ndarray | None = None

    @property
    def error(self) -> np.ndarray:
        """e = r - q at the samples (true q)."""
        return self.reference - self.q

    def integral(self, quantity: str, start: float = 0.0) -> np.ndarray:
        """int_start^end |e| dt or |u| dt per joint (rectangle rule on the samples)."""
        signal = {"e": self.error, "u": self.nu}[quantity]
        return absolute_integral(signal, self.sample_time, start)

    @property
    def windows(self) -> tuple[tuple[str, float], ...]:
        """(quantity, window start) of the four Table 1 columns: steady state, then whole run."""
        return (("e", self.steady_from), ("u", self.steady_from), ("e", 0.0), ("u", 0.0))

    @property
    def applied(self) -> np.ndarray:
        """The torque the arm got (tau_c without an actuator delay or missed samples)."""
        return self.tau_applied if self.tau_applied is not None else self.tau

    def metrics(self) -> dict[str, list[float]]:
        """Per joint: the four Table 1 columns, keyed e_S, u_S, e_0, u_0 (S: steady_from); the
        feedback effort int_0^T |u - r''| dt (feedback_0), the RMS of u above 50 Hz over the
        steady window (u_hf) and the peak applied |tau| (tau_peak)."""
        metrics = {f"{quantity}_{start:g}": self.integral(quantity, start).tolist()
                   for quantity, start in self.windows}
        metrics["feedback_0"] = feedback_effort(self.nu, self.reference_acceleration, self.sample_time).tolist()
        metrics["u_hf"] = high_frequency_rms(self.nu, self.sample_time, start=self.steady_from).tolist()
        metrics["tau_peak"] = np.abs(self.applied).max(axis=0).tolist()
        return metrics

    @property
    def late_from(self) -> float:
        """Start of the steady window's second half [s] (module docstring)."""
        return self.steady_from + (self.time[-1] + self.sample_time - self.steady_from) / 2.0

    def summary(self) -> dict[str, float | bool]:
        """e_ss, e_peak, e_late, e_peak_late, tau_ratio, u_0, feedback, u_hf, bounded and
        joint_limit_samples (module docstring)."""
        e_peak, e_peak_late = (self._peak(start) for start in (self.steady_from, self.late_from))
        effort = self.effort if self.effort is not None else np.full(self.q.shape[1], np.nan)
        finite = np.isfinite(effort)
        ratio = float((np.abs(self.applied[:, finite]) / effort[finite]).max()) if finite.any() else math.nan
        return {"e_ss": float(self.integral("e", self.steady_from).sum()), "e_peak": e_peak,
                "e_late": float(self.integral("e", self.late_from).sum()), "e_peak_late": e_peak_late,
                "tau_ratio": ratio, "u_0": float(self.integral("u", 0.0).sum()),
                "feedback": float(feedback_effort(self.nu, self.reference_acceleration, self.sample_time).sum()),
                "u_hf": float(max(high_frequency_rms(self.nu, self.sample_time, start=self.steady_from))),
                "bounded": bool(not self.info.get("fault") and e_peak < BOUND),
                "joint_limit_samples": int(self.info.get("samples_at_joint_limits", 0))}

    def _peak(self, start: float) -> float:
        """max |e| over the samples from `start` and the joints."""
        window = np.abs(self.error[int(round(start / self.sample_time)):])
        return float(window.max()) if window.size else 0.0


def resolve(spec: ExperimentSpec, robot: Robot | None = None) -> Resolved:
    """Check `spec` against its robot and compute everything the rollout needs; raises
    ExperimentError naming the field. Every check (`check`, then the reference's files and
    values) comes before the one long computation, the gain design."""
    robot = robot if robot is not None else load_robot(spec)
    model = check(spec, robot)
    n = robot.ndof
    trajectory, task_period, design_default, periodic_from = _trajectory(spec, robot)
    design_period, delay = _check_design_period(spec, design_default)
    nticks = int(round(spec.duration / spec.sample_time))
    t = np.arange(nticks) * spec.sample_time
    try:
        with np.errstate(all="ignore"):  # a reference that overflows is named by _check_reference
            reference = Reference(*(np.ascontiguousarray(x, dtype=float) for x in trajectory(t)))
    except OverflowError as error:  # Python's float arithmetic (omega ** 2 of a tiny period)
        raise spec.error("reference", f"its values overflow ({error})") from None
    if reference.position.shape != (nticks, n):
        raise spec.error("reference", f"gives {reference.position.shape[-1]} joints, {robot.name} has {n}")
    _check_reference(spec, robot, t, reference)
    effort = np.array([link.effort for link in robot.links], dtype=float) if spec.imperfections.saturation \
        else np.full(n, np.inf)
    options = PlantOptions(timestep=spec.plant.timestep, integrator=spec.plant.integrator, visual=False,
                           rotor_inertia=spec.plant.rotor_inertia, joint_friction=spec.plant.joint_friction)
    gains = resolve_gains(spec, n, delay)
    return Resolved(spec, robot, reference, periodic_from, task_period, design_period, _law(spec, n), gains, delay,
                    _nominal_parameters(spec, model or robot), effort, options, model)


def _check_design_period(spec: ExperimentSpec, design_default: float,
                         default_field: str = "reference.period") -> tuple[float, float]:
    """(L_Ref, the RC's delay): controller.period or the reference's `design_default` (errors
    name `default_field`), a whole number of samples, its delay within the RC's memory
    (MAX_DELAY_SAMPLES); and the design's own checks (`design_spec`) if the gains are designed."""
    design_period = spec.controller.period or design_default
    where = "controller.period" if spec.controller.period else default_field
    if not _fits(design_period, spec.sample_time):
        raise spec.error(where, f"L_Ref = {design_period:g} s is not a whole number of samples of "
                                f"{spec.sample_time:g} s")
    delay = corrected_delay(design_period, spec.controller.cutoff)
    if not delay / spec.sample_time <= MAX_DELAY_SAMPLES:
        raise spec.error(where, f"L_Ref = {design_period:g} s gives the RC a delay of {delay / spec.sample_time:.4g} "
                                f"samples, more than the {MAX_DELAY_SAMPLES} its memory (and its certificate) holds "
                                "(give controller.period)")
    if spec.controller.gains == "design":
        design_spec(spec, delay)  # the design's own checks, before anything is computed
    return design_period, delay


def load_robot(spec: ExperimentSpec) -> Robot:
    """The plant's robot file of `spec` (a shipped name or a path; gen.robot.load)."""
    try:
        return load(spec.robot)
    except RobotFileError as error:
        raise spec.error("robot", f"unknown robot or bad robot file ({error})") from None


def check(spec: ExperimentSpec, robot: Robot) -> Robot | None:
    """Every check of `spec` against `robot` that needs neither the reference nor the design:
    the clock and the rollout's size, the laws and explicit gains, saturation, imperfections,
    the plant's drive model and the controller's model file (returned; None: the plant's)."""
    n = robot.ndof
    if spec.sample_time < spec.plant.timestep or not _fits(spec.sample_time, spec.plant.timestep):
        raise spec.error("sample_time", f"{spec.sample_time:g} s is not a multiple of the plant step "
                                        f"{spec.plant.timestep:g} s")
    if spec.duration < spec.sample_time:
        raise spec.error("duration", f"{spec.duration:g} s is shorter than one sample ({spec.sample_time:g} s)")
    samples = spec.duration / spec.sample_time
    if samples * n > MAX_SAMPLE_VALUES:
        raise spec.error("duration", f"{spec.duration:g} s at {spec.sample_time:g} s is {samples:.4g} samples of {n} "
                                     f"joints, more than the {MAX_SAMPLE_VALUES:.0e} sample values a rollout may keep")
    if spec.duration / spec.plant.timestep > MAX_PLANT_STEPS:
        raise spec.error("plant.timestep", f"{spec.duration:g} s in steps of {spec.plant.timestep:g} s is "
                                           f"{spec.duration / spec.plant.timestep:.4g} plant steps, more than "
                                           f"{MAX_PLANT_STEPS:.0e}")
    _law(spec, n)
    resolve_gains(spec, n, None)
    if spec.imperfections.saturation:
        missing = [i + 1 for i, link in enumerate(robot.links) if link.effort is None]
        if missing:
            raise spec.error("imperfections.saturation", f"link[{missing[0]}].effort is missing in "
                                                         f"{robot.source.name}")
    _check_imperfections(spec, robot)
    _check_plant_drives(spec, robot)
    return _controller_model(spec, robot)


DH_FIELDS = ("joint", "a", "alpha", "d", "theta")
"""A link's kinematics: the controller's model file must give the plant's."""


def _controller_model(spec: ExperimentSpec, robot: Robot) -> Robot | None:
    """The robot file of controller.model, checked to have the plant's joints, DH table and
    gravity (the generated code of either then computes the other's model from its parameters)."""
    path = spec.controller.model
    model = None
    if path is not None:
        try:
            model = load(str(path))
        except RobotFileError as error:
            raise spec.error("controller.model", f"bad robot file ({error})") from None
        _check_same_kinematics(spec, model, robot)
    drive_model = model or robot
    if spec.controller.drives and not drive_kinds(drive_model):
        raise spec.error("controller.drives", f"{drive_model.source.name} gives no rotor_inertia, viscous or coulomb")
    if spec.controller.drives and model is not None and spec.controller.precision != "double":
        raise spec.error("controller.drives", "the drive-model controller is built in double precision only")
    return model


def _check_same_kinematics(spec: ExperimentSpec, model: Robot, robot: Robot) -> None:
    if model.ndof != robot.ndof:
        raise spec.error("controller.model", f"{model.source.name} has {model.ndof} joints, the plant's "
                                             f"{robot.source.name} has {robot.ndof}")
    if model.convention != robot.convention:
        raise spec.error("controller.model", f"{model.source.name}: convention {model.convention!r}, the plant's is "
                                             f"{robot.convention!r}")
    if model.gravity != robot.gravity:
        raise spec.error("controller.model", f"{model.source.name}: gravity {list(model.gravity)}, the plant's is "
                                             f"{list(robot.gravity)}")
    for j, (ours, theirs) in enumerate(zip(model.links, robot.links)):
        for name in DH_FIELDS:
            if getattr(ours, name) != getattr(theirs, name):
                raise spec.error("controller.model", f"{model.source.name}: link[{j + 1}].{name} = "
                                                     f"{getattr(ours, name)}, the plant's is {getattr(theirs, name)}")


def _nominal_parameters(spec: ExperimentSpec, model: Robot) -> np.ndarray:
    """The controller's p: the model file's 10 N standard parameters under the description and
    scale factors, then, with controller.drives, its drive parameters (gen.drives order)."""
    p = spec.imperfections.nominal_parameters(model)
    if spec.controller.drives:
        p = np.concatenate([p, parameter_values(model, drives=True)[PARAMETERS_PER_LINK * model.ndof:]])
    return p


def _check_plant_drives(spec: ExperimentSpec, robot: Robot) -> None:
    for flag, kinds in (("rotor_inertia", ("rotor_inertia",)), ("joint_friction", ("viscous", "coulomb"))):
        if getattr(spec.plant, flag) and not any(getattr(link, kind) for link in robot.links for kind in kinds):
            raise spec.error(f"plant.{flag}", f"{robot.source.name} gives no {' or '.join(kinds)}")


def _fits(value: float, step: float) -> bool:
    ratio = value / step
    return abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _trajectory(spec: ExperimentSpec, robot: Robot):
    """(callable t -> Reference, task period, L_Ref, periodic_from)."""
    reference, mismatch = spec.reference, spec.imperfections.period_mismatch
    if reference.excitation is not None:
        excitation = _excitation(spec, robot.ndof)
        stretch = 1.0 + mismatch

        def fourier(t: np.ndarray) -> Reference:
            chunk = max(1, MAX_BASIS_VALUES // (1 + 2 * excitation.harmonics))  # the basis of a chunk of samples
            parts = [excitation(np.asarray(t[k:k + chunk]) / stretch) for k in range(0, len(t), chunk)]
            r, rd, rdd = (np.concatenate([part[i] for part in parts]) for i in range(3))
            return Reference(r, rd / stretch, rdd / stretch**2)

        return fourier, excitation.period * stretch, excitation.period, 0.0
    if reference.csv is not None or reference.cartesian is not None:
        spline = _csv_reference(spec, robot.ndof) if reference.csv is not None else _cartesian_reference(spec, robot)
        stretch = 1.0 + mismatch

        def sampled(t: np.ndarray) -> Reference:
            s = np.asarray(t) / stretch
            return Reference(spline(s), spline(s, 1) / stretch, spline(s, 2) / stretch**2)

        return sampled, spline.period * stretch, spline.period, 0.0
    if reference.trajectory is not None:
        if reference.trajectory not in TRAJECTORIES:
            raise spec.error("reference.trajectory", f"unknown value {reference.trajectory!r}")
        joints = TRAJECTORIES[reference.trajectory]().joints
    else:
        joints = reference.joints
    periods = {joint.period for joint in joints if joint.amplitude}
    design = max(periods, default=joints[0].period)
    if len(periods) > 1:
        raise spec.error("reference.joint", f"the oscillating joints have different periods {sorted(periods)}: "
                                            "one RC delay cannot fit them (give controller.period)")
    if mismatch:
        joints = tuple(dataclasses.replace(joint, period=joint.period * (1.0 + mismatch)) for joint in joints)
    trajectory = JointTrajectory(tuple(joints))
    return trajectory, design * (1.0 + mismatch), design, trajectory.periodic_from


def _excitation(spec: ExperimentSpec, ndof: int):
    """The reference's FourierExcitation, checked to have one series per joint."""
    from wamrc.identification.excitation import ExcitationError, load_excitation

    try:
        excitation = load_excitation(spec.reference.excitation)
    except ExcitationError as error:
        raise spec.error("reference.excitation", str(error)) from None
    if excitation.ndof != ndof:
        raise spec.error("reference.excitation", f"{spec.reference.excitation}: gives {excitation.ndof} joints, "
                                                 f"the robot has {ndof}")
    return excitation


def _csv_reference(spec: ExperimentSpec, ndof: int) -> SampledPeriodicReference:
    """The CSV reference's periodic spline: a regular file of at most MAX_CSV_BYTES, a header row,
    then rows t, r_1 .. r_N."""
    path, period = spec.reference.csv, spec.reference.period
    try:
        text = read_text(path, MAX_CSV_BYTES)
    except UnreadableFile as error:
        raise spec.error("reference.csv", f"{path}: {error.reason}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file: numpy's "input contained no data"
            table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise spec.error("reference.csv", f"{path}: cannot read a CSV of numbers with a header row "
                                          f"({shown(str(error))})") from None
    if table.shape[1] != ndof + 1:
        raise spec.error("reference.csv", f"{path}: needs a column t and {ndof} joint columns, has {table.shape[1]}")
    if not np.isfinite(table).all():
        raise spec.error("reference.csv", f"{path}: every value must be finite")
    try:
        return SampledPeriodicReference(table[:, 0], table[:, 1:], period)
    except ValueError as error:
        raise spec.error("reference.csv", f"{path}: {error}") from None


def _cartesian_reference(spec: ExperimentSpec, robot: Robot) -> SampledPeriodicReference:
    """The joint reference of the Cartesian path: damped least-squares IK through the robot's
    generated kinematics (wamrc.experiments.cartesian), from the file's posture. Every check
    that needs no inverse kinematics comes first: the posture's length, size and limits, the
    path within the arm's reach (cartesian.reach), the period at least a sample, against the
    clock and the RC's memory (`_check_design_period`)."""
    from wamrc.experiments.cartesian import SAMPLES, InverseKinematicsError, joint_reference, reach

    cartesian = spec.reference.cartesian
    posture = np.asarray(cartesian.posture, dtype=float)
    if posture.shape != (robot.ndof,):
        raise spec.error("reference.cartesian.posture", f"needs {robot.ndof} joint angles, got {posture.size}")
    for j, link in enumerate(robot.links):
        if abs(posture[j]) > MAX_REFERENCE:
            raise spec.error("reference.cartesian.posture", f"joint {j + 1}: {posture[j]:.4g} is beyond "
                                                            f"{MAX_REFERENCE:g} rad or m")
        if link.limits is not None and not link.limits[0] <= posture[j] <= link.limits[1]:
            raise spec.error("reference.cartesian.posture", f"joint {j + 1}: {posture[j]:g} rad is outside its limits "
                                                            f"[{link.limits[0]:g}, {link.limits[1]:g}]")
    path = cartesian.path
    farthest = float(np.linalg.norm(path(np.arange(SAMPLES) * (path.period / SAMPLES)), axis=-1).max())
    bound = reach(robot)
    if not farthest <= bound:
        raise spec.error("reference.cartesian", f"the path comes {farthest:.4g} m from the base, beyond the "
                                                f"{bound:.4g} m the tool of {robot.name} can reach (the sum of its links' "
                                                "offsets and the tool's)")
    if not path.period >= spec.sample_time:
        raise spec.error("reference.cartesian.period", f"{path.period:g} s is shorter than one sample "
                                                       f"({spec.sample_time:g} s)")
    _check_design_period(spec, path.period, "reference.cartesian.period")
    try:
        return joint_reference(path, load_dynamics(robot), posture)
    except InverseKinematicsError as error:
        raise spec.error("reference.cartesian", str(error)) from None


def _check_reference(spec: ExperimentSpec, robot: Robot, t: np.ndarray, reference: Reference) -> None:
    """r, r', r'' finite, |r| at most MAX_REFERENCE, and r within every joint's limits."""
    for name, values in zip(("position", "velocity", "acceleration"), reference):
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            k, j = bad[0]
            raise spec.error("reference", f"joint {j + 1}'s {name} is {values[k, j]} at t = {t[k]:g} s")
    k, j = np.unravel_index(np.argmax(np.abs(reference.position)), reference.position.shape)
    if abs(reference.position[k, j]) > MAX_REFERENCE:
        raise spec.error("reference", f"joint {j + 1} reaches {reference.position[k, j]:.4g} at t = {t[k]:g} s, "
                                      f"beyond {MAX_REFERENCE:g} rad or m")
    position = reference.position
    for j, link in enumerate(robot.links):
        if link.limits is None:
            continue
        low, high = link.limits
        outside = np.flatnonzero((position[:, j] < low) | (position[:, j] > high))
        if outside.size:
            k = outside[0]
            raise spec.error("reference", f"joint {j + 1} reaches {position[k, j]:.4g} rad at t = {t[k]:g} s, "
                                          f"outside its limits [{low:g}, {high:g}] ({robot.source.name})")


def _law(spec: ExperimentSpec, n: int) -> np.ndarray:
    law = spec.controller.law
    if isinstance(law, tuple):
        if len(law) != n:
            raise spec.error("controller.law", f"needs one law per joint ({n}), got {len(law)}")
        return np.array([item == "rc" for item in law])
    return np.full(n, law == "rc")


def _per_joint(spec: ExperimentSpec, key: str, value, n: int) -> np.ndarray:
    values = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else np.asarray(value)
    if values.shape != (n,):
        raise spec.error(f"controller.gains.{key}", f"needs one number or {n} (one per joint), got {len(values)}")
    return np.array(values, dtype=float)


def resolve_gains(spec: ExperimentSpec, n: int, delay: float | None) -> Gains:
    """The per-joint gains of the experiment's controller: the thesis', updated by the design
    (gains = "design") and by explicit numbers; `delay` is the RC's L [s] (None: the explicit
    numbers are checked, the design is not run and the thesis' RC gains stand in for it)."""
    controller = spec.controller
    values = {"ct_kp": THESIS_CT[0], "ct_kd": THESIS_CT[1], "rc_kp": THESIS_GAINS.kp, "rc_kd": THESIS_GAINS.kd,
              "rc_krc": THESIS_GAINS.krc}
    if controller.gains == "design" and delay is not None:
        designed = designed_gains(controller.cutoff, delay, spec.sample_time, controller.design, spec)
        values.update(rc_kp=designed.kp, rc_kd=designed.kd, rc_krc=designed.krc)
    values.update(dict(controller.explicit))
    gains = Gains(**{key: _per_joint(spec, key, value, n) for key, value in values.items()})
    for key in ("ct_kp", "ct_kd"):
        if not (getattr(gains, key) > 0).all():
            raise spec.error(f"controller.gains.{key}", "computed torque needs positive KP and KD (eq. 124)")
    return gains


def designed_gains(cutoff: float, delay: float, sample_time: float, options: tuple, spec: ExperimentSpec
                   ) -> RepetitiveGains:
    """The LMI gains (eqs. 141-167) for the loop (wc, L, Ts) with the [controller.design]
    `options`; for the as-built method, certified in the loops as built REAL_LOOPS and in the
    experiment's own (`loop_as_built`). An infeasible design names controller.gains."""
    own = loop_as_built(spec) if dict(options).get("method") == "as-built" else None
    try:
        return _design(cutoff, delay, sample_time, options, own)
    except ValueError as error:
        raise spec.error("controller.gains", f"design: {error}") from None


def design_spec(spec: ExperimentSpec, delay: float):
    """The wamrc.design.lmi.DesignSpec of the experiment's gains = "design" (its options checked:
    an ExperimentError naming controller.gains), without solving it."""
    controller = spec.controller
    own = loop_as_built(spec) if dict(controller.design).get("method") == "as-built" else None
    try:
        return _design_spec(controller.cutoff, delay, spec.sample_time, controller.design, own)
    except ValueError as error:
        raise spec.error("controller.gains", f"design: {error}") from None


def loop_as_built(spec: ExperimentSpec) -> Implementation:
    """The experiment's sampled loop as the stability check models it
    (wamrc.design.stability.Implementation): its sample time, its actuator delay as latency and
    its velocity (the true one: "exact"; velocity_cutoff = inf: the backward difference; else
    the low-passed difference)."""
    cutoff = spec.imperfections.velocity_cutoff
    velocity = "exact" if cutoff is None else "difference" if math.isinf(cutoff) else "filtered"
    return Implementation(latency=spec.imperfections.actuator_delay, velocity=velocity,
                          velocity_cutoff=cutoff if velocity == "filtered" else None, sample_time=spec.sample_time)


def _design_spec(cutoff: float, delay: float, sample_time: float, options: tuple, own: Implementation | None):
    """The DesignSpec (wamrc.design.lmi) of the loop with `options` (beta, state_weight,
    input_weight, method, gain_margin). The as-built method certifies REAL_LOOPS (1 kHz and
    500 Hz, one sample of latency, backward-difference velocity) and, unless it is one of them
    or the idealised loop (latency 0, exact velocity: always checked), the experiment's own
    loop as built `own`: the least input weight F whose gains decay at beta and keep the gain
    margin in every one of them (DesignSpec.as_built)."""
    from wamrc.design.lmi import REAL_LOOPS, DesignSpec

    settings = dict(options)
    loop = LoopSpec(wc=cutoff, delay=delay, sample_time=sample_time)
    if settings.get("method") == "as-built":
        ideal = own.latency == 0 and own.velocity == "exact"
        settings["implementations"] = REAL_LOOPS + (() if ideal or own in REAL_LOOPS else (own,))
    return DesignSpec(loop=loop, **settings)


@lru_cache(maxsize=32)
def _design(cutoff: float, delay: float, sample_time: float, options: tuple,
            own: Implementation | None) -> RepetitiveGains:
    """design_gains (wamrc.design.lmi) of `_design_spec`."""
    from wamrc.design.lmi import design_gains

    return design_gains(_design_spec(cutoff, delay, sample_time, options, own)).gains


def _check_imperfections(spec: ExperimentSpec, robot: Robot) -> None:
    imperfections, n = spec.imperfections, robot.ndof
    if imperfections.encoder_counts is not None:
        if imperfections.transmission is not None:
            if len(imperfections.transmission) != n:
                raise spec.error("imperfections.transmission", f"needs {n} ratios, got "
                                                               f"{len(imperfections.transmission)}")
        else:
            missing = [i + 1 for i, link in enumerate(robot.links) if link.transmission is None]
            if missing:
                raise spec.error("imperfections.encoder_counts", f"link[{missing[0]}].transmission is missing in "
                                 f"{robot.source.name} (give imperfections.transmission)")
    elif imperfections.transmission is not None:
        raise spec.error("imperfections.transmission", "only with encoder_counts")
    if imperfections.link_scale is not None and len(imperfections.link_scale) != n:
        raise spec.error("imperfections.link_scale", f"needs {n} factors, got {len(imperfections.link_scale)}")
    if imperfections.parameter_scale is not None and len(imperfections.parameter_scale) != 10 * n:
        raise spec.error("imperfections.parameter_scale",
                         f"needs {10 * n} factors (10 per link), got {len(imperfections.parameter_scale)}")
    if imperfections.jitter:
        reach, substeps = imperfections.jitter_steps(spec.plant.timestep), round(spec.sample_time / spec.plant.timestep)
        if reach < 1 or 2 * reach >= substeps:
            raise spec.error("imperfections.jitter", f"{imperfections.jitter:g} s must be at least one plant step "
                             f"({spec.plant.timestep:g} s) and below half a sample ({spec.sample_time / 2:g} s)")
    if spec.plant.friction[1] and any(link.transmission is None for link in robot.links):
        raise spec.error("plant.friction", "d1 > 0 needs every link's transmission in the robot file (eq. 169)")


def controller_config(controller: FirmwareController, resolved: Resolved):
    """The C controller's configuration for the resolved experiment: its gains, modes, Ts, wc,
    L, nominal parameters, effort (inf: no saturation) and anti-windup; no supervisor limits."""
    config = unsupervised(controller.default_config())
    spec = resolved.spec
    config.sample_time, config.rc_cutoff, config.rc_delay = spec.sample_time, spec.controller.cutoff, resolved.delay
    config.anti_windup = int(spec.controller.anti_windup)
    gains = resolved.gains
    for j in range(controller.ndof):
        config.ct_kp[j], config.ct_kd[j] = gains.ct_kp[j], gains.ct_kd[j]
        config.rc_kp[j], config.rc_kd[j], config.rc_krc[j] = gains.rc_kp[j], gains.rc_kd[j], gains.rc_krc[j]
        config.mode[j] = RC if resolved.repetitive[j] else CT
        config.effort[j] = resolved.effort[j]
    config.p[:] = [float(value) for value in resolved.parameters]
    return config


def load_firmware(robot: Robot, precision: str = "double", generated: str | Path | None = None
                  ) -> FirmwareController:
    """The compiled run-time-parameter controller of `robot` in `precision` (the float build is
    generated once into the per-user cache unless `generated` names it)."""
    if precision == "double":
        return FirmwareController.load(generated_folder(robot, generated))
    if generated is None:
        from gen.cache import generated_cache
        from gen.emit import emit
        from gen.model import build_model

        parent = generated_cache(robot.sha256)
        generated = parent / f"{robot.name}_params_float"
        if not generated.is_dir():
            emit(build_model(robot, runtime_parameters=True), parent, precision="float")
    controller = FirmwareController.load(generated)
    if controller.precision != "float" or not controller.runtime_parameters:
        raise ValueError(f"{generated}: not a run-time-parameter float build (python -m gen {robot.name} "
                         "--runtime-parameters --precision float)")
    return controller


def simulate(resolved: Resolved, *, engine: str = "c", generated: str | Path | None = None,
             initial: tuple[np.ndarray, np.ndarray] | None = None) -> Rollout:
    """One rollout of the resolved experiment from `initial` = (q0, qd0), by default on the
    reference (q0 = r(0), qd0 = r'(0)). Raises DivergedError if MuJoCo diverges."""
    spec = resolved.spec
    check_engine(spec, engine)
    robot = resolved.robot
    plant = Plant(robot, resolved.plant_options)
    if spec.imperfections.payload is not None:
        plant.add_payload(spec.imperfections.payload)
    reference = spec.imperfections.reference(resolved.reference)
    plant.reset(*(initial or (reference.position[0], reference.velocity[0])))
    plant.set_friction(*spec.plant.friction)
    conditions = spec.imperfections.conditions(robot, resolved.nticks, spec.sample_time, plant.timestep)
    start, start_cpu = time.perf_counter(), time.process_time()
    drives = spec.controller.drives  # the drive-model run-time-parameter code of the model file
    folder = find_generated(resolved.controller_robot, runtime_parameters=True, folder=generated, drives=True) \
        if drives else generated
    if engine == "c":
        controller = FirmwareController.load(folder) if drives else load_firmware(robot, spec.controller.precision,
                                                                                  generated)
        controller.init(controller_config(controller, resolved))
        signals = run_closed_loop(plant, controller, reference, conditions)
        fault = int(signals["fault"].max())
    else:
        dynamics = CompiledDynamics.load(folder) if drives else load_dynamics(robot, generated)
        signals = run_python_loop(plant, FeedbackLinearization(dynamics, resolved.parameters),
                                  _python_controller(resolved), reference, conditions)
        fault = 0
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    info = {"engine": engine, "cpu_time_s": cpu, "integrator": resolved.plant_options.integrator,
            "timestep": plant.timestep, "plant_steps": int(conditions.plant_steps.sum()),
            "controller_samples": resolved.nticks, "samples_at_joint_limits": samples_at_limits(robot, signals["q"]),
            "limits": limit_samples(robot, signals["q"], signals["qd"], signals["tau_applied"]), "fault": fault}
    t = np.arange(resolved.nticks) * spec.sample_time
    return Rollout(t, reference.position, signals["q"], signals["qd"], signals["nu"], signals["tau"],
                   spec.sample_time, wall, spec, info, signals["q_measured"], signals["qd_measured"],
                   signals["tau_applied"], resolved.steady_from,
                   np.array([link.effort if link.effort is not None else np.nan for link in robot.links]),
                   reference.acceleration)


def check_engine(spec: ExperimentSpec, engine: str) -> None:
    """What only the C engine has: an ExperimentError if `spec` needs it and `engine` is "python"."""
    if engine not in ENGINES:
        raise ValueError(f"engine: unknown value {engine!r} (expected one of {list(ENGINES)})")
    if engine == "python":
        if spec.imperfections.saturation:
            raise spec.error("imperfections.saturation", "torque saturation is in the C controller only: "
                                                         "use engine c")
        if spec.controller.precision != "double":
            raise spec.error("controller.precision", "the float build is C: use engine c")


def _python_controller(resolved: Resolved) -> JointSwitch:
    gains, spec = resolved.gains, resolved.spec
    if round(resolved.delay / spec.sample_time) != math.floor(resolved.delay / spec.sample_time + 0.5):
        raise spec.error("controller.period", "L / Ts is a half-integer, which rounds differently in C (half up) "
                                              "and Python (half to even)")
    repetitive = RepetitiveController(RepetitiveGains(gains.rc_kp, gains.rc_kd, gains.rc_krc), resolved.robot.ndof,
                                      delay=resolved.delay, cutoff=spec.controller.cutoff,
                                      sample_time=spec.sample_time)
    computed_torque = ComputedTorque(kp=tuple(gains.ct_kp), kd=tuple(gains.ct_kd))
    return JointSwitch(repetitive, computed_torque, resolved.repetitive)


def _position_limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    low = np.array([link.limits[0] if link.limits else -np.inf for link in robot.links])
    high = np.array([link.limits[1] if link.limits else np.inf for link in robot.links])
    return low, high


def samples_at_limits(robot: Robot, q: np.ndarray) -> int:
    """Samples at which some joint is at or beyond its range (the limits then act)."""
    low, high = _position_limits(robot)
    return int(np.any((q <= low) | (q >= high), axis=1).sum())


def limit_samples(robot: Robot, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> dict[str, list[int]]:
    """Per joint, the samples at or beyond its position range ("position"), with |tau| above its
    continuous torque ("effort") and with |qd| above its velocity limit ("velocity"), from the
    robot file (a limit it does not give never counts). Without saturation these say where a
    real arm would have saturated or stopped."""
    low, high = _position_limits(robot)
    effort = np.array([link.effort if link.effort else np.inf for link in robot.links])
    velocity = np.array([link.velocity if link.velocity else np.inf for link in robot.links])
    return {"position": ((q <= low) | (q >= high)).sum(axis=0).tolist(),
            "effort": (np.abs(tau) > effort).sum(axis=0).tolist(),
            "velocity": (np.abs(qd) > velocity).sum(axis=0).tolist()}


def evaluate(spec: ExperimentSpec, *, engine: str = "c", generated: str | Path | None = None,
             resolved: Resolved | None = None) -> dict[str, float | bool]:
    """The summary metrics of one rollout; a diverged rollout is reported, not raised
    (bounded False, errors infinite)."""
    resolved = resolved or resolve(spec)
    try:
        rollout = simulate(resolved, engine=engine, generated=generated)
    except DivergedError as error:
        return {"e_ss": math.inf, "e_peak": math.inf, "e_late": math.inf, "e_peak_late": math.inf,
                "tau_ratio": math.inf, "u_0": math.inf, "feedback": math.inf, "u_hf": math.inf, "bounded": False,
                "joint_limit_samples": 0, "diverged_at": error.time}
    return {**rollout.summary(), "diverged_at": math.nan}


LOG_SIGNALS = ("reference", "q", "qd", "q_measured", "qd_measured", "nu", "tau", "tau_applied")


def write_log(rollout: Rollout, path: Path) -> Path:
    """signals.csv: t and every LOG_SIGNALS column per joint (e.g. q_2), one row per sample."""
    ndof = rollout.q.shape[1]
    columns = [getattr(rollout, name) for name in LOG_SIGNALS]
    header = ["t"] + [f"{'r' if name == 'reference' else name}_{j + 1}" for name in LOG_SIGNALS for j in range(ndof)]
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.column_stack([rollout.time, *columns]), fmt="%.17g", delimiter=",",
               header=",".join(header), comments="")
    return path
