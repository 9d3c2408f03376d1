"""Identification data: `python -m wamrc collect --robot wam7 --excitation EXC.toml --out RUN.csv
[--periods 6] [--encoder-counts 4096] [--torque-noise 0.0] [--description D0] [--seed 0]`.

The arm tracks the excitation (wamrc.identification.excitation) in the experiment runner's
closed loop (wamrc.experiments.runner: the shipped C computed-torque controller, eq. 128, at
1 kHz, the MuJoCo plant stepped every 100 us with MuJoCo's RK4, PLANT_INTEGRATOR: the experiments'
semi-implicit Euler treats the joint damping implicitly and lags the velocity by a step, which
puts a bias of about 1e-4 of the torque between the logged torque and the logged motion; RK4's
is below 1e-12), with the runner's
imperfections (quantised encoders, noise, the controller's description D0-D3 or its own model
file) and the plant's drive model from the robot file (rotor inertia as joint armature, viscous
and Coulomb friction; wamrc.plant.mjcf.PlantOptions: on by default where the file gives them).
The log is written at the controller rate. The default CT gains are KP = 2500 1/s^2, KD = 100 1/s
(critically damped, 50 rad/s), not the thesis' 64 and 16: CT's stiffness is M^ KP, and at the
WAM's wrist, where M is about 2e-3 kg m^2, the thesis' gains hold 0.2 N m of friction only at
1.4 rad of error (on wam7_friction: 0.6 rad errors on joints 5, 6 where the dry friction sticks
at each reversal; 0.015 rad with the default gains).

RUN.csv, the format the estimation reads:

    # comment lines start with '#': provenance (robot, excitation file, controller,
    # imperfections, seed)
    t,q1,...,qN,tau1,...,tauN[,qd1,...,qdN]

comma-separated, one header row naming the columns exactly so, t [s] uniformly sampled and
strictly increasing (t_k = k Ts), q [rad] (m for a prismatic joint) the MEASURED joint
position (quantised to 2 pi / (counts R_j), plus position noise if asked), tau [N m] the
measured joint torque: the torque the drive applied at the joint over [t_k, t_k + Ts) (the
controller's command, held; which includes what the rotor inertia and friction take; `identify`
models it as held, wamrc.identification.filtering.TORQUES) plus white torque noise N(0, torque_noise_j^2) drawn from the seed
(its own stream, independent of the runner's, numpy.random.SeedSequence(seed).spawn), and, with
--velocities, qd [rad/s] the velocity the controller was given. The file is written by
wamrc.identification.log.write_log (every number as Python's repr, which reads back exactly),
the one writer of the format that `identify` reads. Robot and excitation are named by file
name and SHA-256, not by path.
"""

from __future__ import annotations

import argparse
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gen.drives import drive_kinds
from gen.files import MEBIBYTE, UnreadableFile, read_bytes
from gen.robot import Robot, RobotFileError, load
from wamrc.cli import check_output_file, input_error, number, per_joint, per_joint_numbers, warn
from wamrc.control.linearization import DESCRIPTIONS
from wamrc.experiments.imperfections import STREAMS, Imperfections
from wamrc.experiments.runner import Rollout, resolve, simulate
from wamrc.experiments.schema import ControllerSpec, ExperimentError, ExperimentSpec, PlantSpec, ReferenceSpec
from wamrc.experiments.verdict import diverged
from wamrc.identification.excitation import ExcitationError, load_excitation
from wamrc.identification.log import write_log
from wamrc.identification.robot_file import load_robot
from wamrc.plant.closed_loop import DivergedError
from wamrc.plant.simulator import PlantError

DEFAULT_PERIODS = 6
DEFAULT_ENCODER_COUNTS = 4096
MAX_PERIODS = 10_000
MAX_DIGESTED_BYTES = 16 * MEBIBYTE
PLANT_INTEGRATOR = "RK4"
"""MuJoCo's integrator for the collected data (module docstring)."""
DEFAULT_GAINS = (2500.0, 100.0)
"""KP [1/s^2], KD [1/s] of the collection's computed torque (module docstring)."""


@dataclass(frozen=True)
class Collection:
    """What `collect` ran and logged: the rollout, the logged columns (K x N each) and the
    provenance (the log's comment lines)."""

    rollout: Rollout
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray
    provenance: tuple[str, ...]

    def write(self, path: Path, velocities: bool) -> Path:
        """RUN.csv (module docstring), with qd if `velocities`."""
        return write_log(path, self.rollout.time, self.q, self.tau, self.qd if velocities else None, self.provenance)


def experiment(robot: Robot, excitation: Path, periods: int, encoder_counts: int | None, description: str,
               seed: int, model: Path | None = None, rotor_inertia: bool | None = None,
               joint_friction: bool | None = None, velocity_cutoff: float | None = None,
               position_noise: float = 0.0, controller_drives: bool | None = None,
               gains: tuple[float, float] = DEFAULT_GAINS) -> ExperimentSpec:
    """The runner's experiment of one collection: CT tracking `excitation` for `periods` periods
    (rotor_inertia / joint_friction None: on if the robot file gives them; controller_drives
    None: the controller compensates the drive terms its model file gives, if any)."""
    period = load_excitation(excitation).period
    if controller_drives is None:
        try:
            controller_drives = bool(drive_kinds(load(model) if model else robot))
        except RobotFileError:
            controller_drives = False  # the runner names the bad model file
    if rotor_inertia is None:
        rotor_inertia = any(link.rotor_inertia for link in robot.links)
    if joint_friction is None:
        joint_friction = any(link.viscous or link.coulomb for link in robot.links)
    return ExperimentSpec(
        name=f"collect_{robot.name}", robot=str(robot.source), reference=ReferenceSpec(excitation=excitation),
        controller=ControllerSpec(law="ct", gains="explicit", explicit=(("ct_kp", gains[0]), ("ct_kd", gains[1])),
                                  model=model, drives=controller_drives),
        plant=PlantSpec(integrator=PLANT_INTEGRATOR, rotor_inertia=rotor_inertia, joint_friction=joint_friction),
        imperfections=Imperfections(encoder_counts=encoder_counts, velocity_cutoff=velocity_cutoff,
                                    position_noise=position_noise, description=description, seed=seed),
        duration=periods * period, log=True)


def torque_noise_stream(seed: int) -> np.random.Generator:
    """The torque noise's generator: the child after the runner's STREAMS of the seed."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(len(STREAMS) + 1)[-1])


def collect(robot: Robot, spec: ExperimentSpec, torque_noise: np.ndarray, provenance: list[str]) -> Collection:
    """Run `spec` on `robot` and return the log (module docstring)."""
    rollout = simulate(resolve(spec, robot))
    noise = np.zeros_like(rollout.applied)
    if np.any(torque_noise):
        noise = torque_noise * torque_noise_stream(spec.imperfections.seed).standard_normal(rollout.applied.shape)
    return Collection(rollout, rollout.q_measured, rollout.applied + noise, rollout.qd_measured, tuple(provenance))


def _digest(path: Path) -> str:
    """The SHA-256 of a file the collection read (a regular file: gen.files)."""
    try:
        return hashlib.sha256(read_bytes(path, MAX_DIGESTED_BYTES)).hexdigest()
    except UnreadableFile as error:
        raise ExperimentError(path, "file", error.reason) from None


def provenance(robot: Robot, excitation: Path, spec: ExperimentSpec, torque_noise: np.ndarray) -> list[str]:
    """The comment lines of RUN.csv."""
    imperfections, plant = spec.imperfections, spec.plant
    model = spec.controller.model
    return [
        "identification data written by python -m wamrc collect (wamrc.identification.collect)",
        f"robot: {robot.name} ({robot.source.name}, sha256 {robot.sha256})",
        f"excitation: {excitation.name} (sha256 {_digest(excitation)}), {spec.duration:g} s",
        f"controller: computed torque (eq. 128), {', '.join(f'{k} {v:g}' for k, v in spec.controller.explicit)}, "
        f"Ts {spec.sample_time:g} s, model "
        + (f"{model.name} (sha256 {_digest(model)})" if model else "the robot file")
        + f" with description {imperfections.description}, drive terms "
        + ("compensated" if spec.controller.drives else "not compensated"),
        f"plant: MuJoCo {plant.integrator}, step {plant.timestep:g} s, "
        f"rotor_inertia {str(plant.rotor_inertia).lower()}, "
        f"joint_friction {str(plant.joint_friction).lower()}",
        f"imperfections: encoder_counts {imperfections.encoder_counts or 'off'}, velocity_cutoff "
        f"{imperfections.velocity_cutoff or 'off (true qd)'}, position_noise {imperfections.position_noise:g} rad, "
        f"torque_noise {', '.join(f'{v:g}' for v in torque_noise)} N m",
        f"seed: {imperfections.seed}",
        "q: measured joint position [rad]; tau: applied joint torque plus torque noise [N m]",
    ]


def limit_warnings(rollout: Rollout) -> list[str]:
    """One line per joint that reached its position limit during the collection: MuJoCo's limit
    then pushed the arm, the logged (applied) torque lacks that push, and an identification on
    the log is biased (trim the samples, or lower the excitation's amplitude or --position-margin)."""
    return [f"joint {j + 1} at its position limit for {count} sample{'s' if count != 1 else ''} "
            f"({count * rollout.sample_time:.3g} s): the logged torque lacks the limit's, so an identification on "
            "this log is biased (a smaller excitation, or a larger --position-margin of excite)"
            for j, count in enumerate(rollout.info["limits"]["position"]) if count]


def _count(text: str) -> int | None:
    if text == "off":
        return None
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer or off, got {text!r}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of `python -m wamrc collect` to `parser`."""
    parser.add_argument("--robot", default="wam7", help="the simulated arm: a shipped robot, wam7_friction (the "
                                                        "identification study's true arm) or a robot-file path")
    parser.add_argument("--excitation", type=Path, required=True, help="EXC.toml of python -m wamrc excite")
    parser.add_argument("--out", type=Path, required=True, help="the RUN.csv to write")
    parser.add_argument("--periods", type=int, default=DEFAULT_PERIODS, help="periods of the excitation to run "
                                                                             "(default %(default)d)")
    parser.add_argument("--encoder-counts", type=_count, default=DEFAULT_ENCODER_COUNTS, metavar="COUNTS",
                        help="encoder counts per motor revolution, or off (default %(default)s)")
    parser.add_argument("--torque-noise", type=per_joint_numbers(positive=False), default=(0.0,), metavar="STD",
                        help="std of the torque noise [N m], one or one per joint (default 0)")
    parser.add_argument("--position-noise", type=number(minimum=0.0), default=0.0, metavar="STD",
                        help="std of the position noise [rad] (default 0)")
    parser.add_argument("--velocity-cutoff", type=number(positive=True), default=None, metavar="HZ",
                        help="the controller's qd: low-passed difference of the measured q (default: the true qd)")
    parser.add_argument("--description", choices=tuple(DESCRIPTIONS), default="D0",
                        help="the controller's nominal model (default %(default)s)")
    parser.add_argument("--controller-model", type=Path, default=None, metavar="FILE.toml",
                        help="robot file of the controller's model (default: the robot's own)")
    parser.add_argument("--kp", type=number(positive=True), default=DEFAULT_GAINS[0],
                        help="CT KP [1/s^2] (default %(default)g)")
    parser.add_argument("--kd", type=number(positive=True), default=DEFAULT_GAINS[1],
                        help="CT KD [1/s] (default %(default)g)")
    parser.add_argument("--controller-drives", action=argparse.BooleanOptionalAction, default=None,
                        help="the controller compensates its model file's rotor inertia and friction (default: on "
                             "if that file gives them)")
    parser.add_argument("--rotor-inertia", action=argparse.BooleanOptionalAction, default=None,
                        help="the plant's rotor inertia (default: on if the robot file gives it)")
    parser.add_argument("--friction", action=argparse.BooleanOptionalAction, default=None,
                        help="the plant's joint friction (default: on if the robot file gives it)")
    parser.add_argument("--velocities", action="store_true", help="also log qd1..qdN (the controller's qd)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise (default %(default)d)")


def main(args: argparse.Namespace) -> int:
    """Run `python -m wamrc collect` with the parsed `args`; returns the exit code."""
    check_output_file("collect", args.out)
    try:
        robot = load_robot(args.robot)
    except RobotFileError as error:
        raise input_error("collect", str(error)) from None
    noise = per_joint("collect", "--torque-noise", args.torque_noise, robot.ndof)
    if not 1 <= args.periods <= MAX_PERIODS:
        raise input_error("collect", f"--periods: must be from 1 to {MAX_PERIODS}, got {args.periods}")
    if not 0 <= args.seed < 2 ** 64:
        raise input_error("collect", f"--seed: must be an integer from 0 to 2^64 - 1, got {args.seed}")
    try:
        spec = experiment(robot, args.excitation, args.periods, args.encoder_counts, args.description, args.seed,
                          args.controller_model, args.rotor_inertia, args.friction, args.velocity_cutoff,
                          args.position_noise, args.controller_drives, (args.kp, args.kd))
        collection = collect(robot, spec, noise, provenance(robot, args.excitation, spec, noise))
    except (ExcitationError, ExperimentError, PlantError) as error:
        raise input_error("collect", str(error)) from None
    except DivergedError as error:
        return diverged("collect", args.out, error)
    for warning in limit_warnings(collection.rollout):
        warn("collect", f"{args.out}: {warning}")
    try:
        collection.write(args.out, args.velocities)
    except OSError as error:
        raise input_error("collect", f"{args.out}: --out: {error.strerror or error}") from None
    rollout = collection.rollout
    print(f"{rollout.q.shape[0]} samples ({spec.duration:g} s) in {rollout.wall_time:.1f} s; tracking error max "
          f"{np.abs(rollout.error).max():.3g} rad; wrote {args.out}")
    return 0
