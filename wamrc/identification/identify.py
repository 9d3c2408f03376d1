"""`python -m wamrc identify --robot ROBOT --data RUN.csv --out ROBOT_ID.toml`: the robot's
dynamic parameters from a measurement log (wamrc.identification.log).

1. filter and differentiate the log, compute the base regressor Yb(q, qd, qdd) of the robot file's
   model (with its rotor inertias and friction if the file gives them: the compiled
   NAME_drives base regressor, batched), parallel-filter and decimate it with the torque
   (wamrc.identification.filtering);
2. least squares on the base parameters, weighted per joint (WLS, default) or ordinary, with
   their standard deviations (wamrc.identification.least_squares);
3. the physically consistent standard parameters by semidefinite programming, fitting the data
   through beta = K pi and regularised towards the robot file (wamrc.identification.consistent);
4. write the identified robot file (wamrc.identification.robot_file), which `python -m gen`
   accepts, with a header naming the data (name, SHA-256), the method and the fit; with
   --report DIR also report.md, parameters.csv and the figures (wamrc.identification.report).

Bad input (robot file, log, a log whose joints are not the robot's, too few samples for the
base parameters, a motion that does not excite them, bad options) ends with one line naming the
file and the problem and exit status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gen.base_parameters import BaseParameters, base_parameters
from gen.drives import drive_kinds, parameter_values
from gen.files import UnreadableFile, check_utf8_path, shown, write_atomically
from gen.robot import NAME_MAX_LENGTH, NAME_PATTERN, NAME_RULE, Robot, RobotFileError
from wamrc.cli import check_output_file, input_error, warn
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.dynamics.generated import GeneratedCodeError, find_generated
from wamrc.identification.consistent import (PRIOR_WEIGHT, ConsistencyError, completed_standard,
                                             consistent_estimate, inconsistent_links)
from wamrc.identification.filtering import DEFAULT_CUTOFF, ORDER, SAVGOL_ORDER, TORQUES, Filtering
from wamrc.identification.least_squares import WEIGHTINGS, Estimate, ExcitationError, estimate
from wamrc.identification.log import Log, LogError, read_log
from wamrc.identification.robot_file import identified_text, load_robot
from wamrc.identification import sanity
from wamrc.identification.sanity import FIT_LIMIT

COMMAND = "identify"
THREADS = 2  # of the batched regressor


class IdentificationError(ValueError):
    """A bad input of the identification; one line, `FILE: FIELD: REASON`."""


@dataclass(frozen=True)
class Model:
    """What the estimation needs of a robot file: the robot, its base parameters (with the drive
    parameters if the file has drive data) and the compiled base regressor."""

    robot: Robot
    drives: bool
    base: BaseParameters
    dynamics: CompiledDynamics

    @classmethod
    def of(cls, robot: Robot, generated: str | Path | None = None) -> "Model":
        drives = bool(drive_kinds(robot))
        folder = find_generated(robot, runtime_parameters=False, folder=generated, drives=drives)
        return cls(robot, drives, base_parameters(robot, drives), CompiledDynamics.load(folder))

    @property
    def nominal(self) -> np.ndarray:
        """The robot file's parameters pi (gen.drives.parameter_names order)."""
        return np.array(parameter_values(self.robot, self.drives), dtype=float)


@dataclass(frozen=True)
class Regression:
    """The filtered, decimated data of one log: `regressor` (K, N, NBASE), `torque` (K, N)."""

    log: Log
    filtering: Filtering
    regressor: np.ndarray
    torque: np.ndarray
    sampling: str = "held"  # filtering.TORQUES


@dataclass(frozen=True)
class Identification:
    """Everything one identification computed (the command writes it; tests and the benchmark read it)."""

    model: Model
    data: Regression
    ls: Estimate
    pi_ls: np.ndarray  # the LS estimate as standard parameters (consistent.completed_standard)
    pi: np.ndarray  # the consistent estimate
    prior_weight: float
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def beta_sdp(self) -> np.ndarray:
        """K pi of the consistent estimate."""
        return self.model.base.values(self.pi)

    def relative_residual(self, beta: np.ndarray, data: Regression | None = None) -> np.ndarray:
        """Per joint, the RMS of y - A beta over the RMS of y, on `data` (default: the estimation's)."""
        data = data or self.data
        residual = data.torque - data.regressor @ beta
        return np.sqrt(np.mean(residual ** 2, axis=0) / np.mean(data.torque ** 2, axis=0))


def regression(model: Model, log: Log, cutoff: float, torque: str = "held") -> Regression:
    """The filtered, decimated regressor and torque of `log`, whose torque is `torque` ("held"
    over each sample interval or "sampled", filtering.TORQUES; filtering module docstring)."""
    try:
        filtering = Filtering(cutoff, 1.0 / log.interval)
    except ValueError as error:
        raise IdentificationError(f"{log.path}: --cutoff: {error}") from None
    needed = filtering.minimum_samples() + (model.base.count + 1) * filtering.decimation
    if log.samples < needed:
        raise IdentificationError(
            f"{log.path}: t: {log.samples} samples ({log.samples * log.interval:.3g} s) are too few for "
            f"{model.base.count} base parameters at a cut-off of {cutoff:g} Hz: at least {needed} "
            f"({needed * log.interval:.3g} s: {filtering.trim} trimmed at either end, then more than one "
            f"decimated sample in {filtering.decimation} per base parameter)")
    q, qd, qdd, tau = filtering.rows(log.q, log.qd, log.tau, torque)
    full = model.dynamics.base_regressor(q, qd, qdd, threads=THREADS)
    kept = filtering.kept(log.samples)
    flat = full.reshape(log.samples, -1)
    regressor = filtering.low_pass(flat)[kept].reshape(len(kept), *full.shape[1:])
    return Regression(log, filtering, regressor, filtering.low_pass(tau)[kept], torque)


def identify(model: Model, log: Log, cutoff: float = DEFAULT_CUTOFF, weighting: str = "wls",
             prior_weight: float = PRIOR_WEIGHT, torque: str = "held") -> Identification:
    """Steps 1-3 of the module docstring (`torque`: how the log's torque was sampled,
    filtering.TORQUES); raises IdentificationError naming the bad input."""
    _check_joints(model.robot, log)
    seconds = {}
    start = time.perf_counter()
    data = regression(model, log, cutoff, torque)
    try:
        ls = estimate(data.regressor, data.torque, weighting)
    except ExcitationError as error:
        raise IdentificationError(f"{log.path}: q: {error}") from None
    seconds["least_squares"] = time.perf_counter() - start
    start = time.perf_counter()
    nominal = model.nominal
    try:
        pi = consistent_estimate(model.base.matrix, ls.beta, ls.information, nominal, model.robot.ndof, prior_weight)
    except ConsistencyError as error:
        raise IdentificationError(f"{model.robot.source}: {error}") from None
    seconds["consistent"] = time.perf_counter() - start
    return Identification(model, data, ls, completed_standard(model.base.matrix, ls.beta, nominal), pi,
                          prior_weight, seconds)


def _check_joints(robot: Robot, log: Log) -> None:
    if log.ndof != robot.ndof:
        raise IdentificationError(f"{log.path}: header: the log has {log.ndof} joints (q1..q{log.ndof}), but "
                                  f"{robot.source.name} has {robot.ndof}")


def _geometry(robot: Robot) -> tuple:
    """What the base parameters depend on: the kinematics, gravity and the drive kinds."""
    return (robot.convention, robot.gravity, drive_kinds(robot),
            tuple((link.joint, link.a, link.alpha, link.d, link.theta) for link in robot.links))


def identified_file_text(identification: Identification, name: str) -> str:
    """The identified robot file, named `name`: the model's file with the consistent estimate's
    parameters, opened by `header`."""
    return identified_text(identification.model.robot, identification.pi, name, header(identification))


def header(identification: Identification) -> list[str]:
    """The identified file's opening comment: the data, the method and the fit."""
    model, data, ls = identification.model, identification.data, identification.ls
    log, filtering = data.log, data.filtering
    robot = model.robot

    def percentages(values: np.ndarray) -> str:
        return ", ".join(f"{100.0 * value:.3g}" for value in values)

    inconsistent = inconsistent_links(identification.pi_ls, robot.ndof)
    return [
        f"Identified by `python -m wamrc identify` (wamrc.identification) from robot file {robot.source.name}",
        f"(sha256 {robot.sha256}).",
        f"Data: {log.path.name} (sha256 {log.sha256}), {log.samples} samples at {1.0 / log.interval:.6g} Hz "
        f"({log.samples * log.interval:.6g} s), qd {'measured' if log.qd is not None else 'from q'}.",
        f"Filtering: Butterworth order {ORDER}, zero-phase (forward-backward), cut-off {filtering.cutoff:g} Hz, on q"
        f"{', qd' if log.qd is not None else ''} and, in parallel, on tau and every regressor column;",
        (f"Savitzky-Golay derivatives (degree {SAVGOL_ORDER}, window {2 * filtering.half_window + 1}); "
         if data.sampling == "sampled" else
         "torque held over each sample: rows averaged over two intervals from q (sampled-data model); ")
        + f"decimation 1:{filtering.decimation}; {filtering.trim} samples trimmed at either end; "
        f"{data.torque.shape[0]} samples used.",
        f"Least squares: {ls.weighting.upper()} on {model.base.count} base parameters "
        f"(per-joint noise sigma [N m]: {', '.join(f'{s:.3g}' for s in ls.joint_sigma)}).",
        "Consistent estimate (this file): SDP with the pseudo-inertia LMIs J_i >= 0 per link (Wensing, Kim and Slotine",
        f"2018) and drive parameters >= 0; misfit through beta = K pi plus {identification.prior_weight:g} x the "
        f"second-order log-det divergence",
        "to the robot file's J_i (wamrc.identification.consistent); cvxpy + Clarabel.",
        f"Fit, RMS torque residual per joint relative to RMS torque [%]: LS {percentages(ls.relative_residual)};",
        f"this file {percentages(identification.relative_residual(identification.beta_sdp))}.",
        f"Links physically inconsistent: LS estimate (nominal-completed) "
        f"{', '.join(map(str, inconsistent)) if inconsistent else 'none'}; this file none.",
        "",
    ]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", required=True, metavar="NAME|FILE",
                        help="the robot file (nominal parameters): a shipped robot, wam7_friction or a path")
    parser.add_argument("--data", required=True, type=Path, metavar="RUN.csv", help="the measurement log")
    parser.add_argument("--out", required=True, type=Path, metavar="FILE.toml", help="the identified robot file")
    parser.add_argument("--name", default=None, help="the identified robot's name (default: ROBOT's name + _id)")
    parser.add_argument("--cutoff", type=float, default=DEFAULT_CUTOFF, metavar="HZ",
                        help="low-pass cut-off of q, qd, tau and the regressor (default %(default)s Hz)")
    parser.add_argument("--torque", choices=TORQUES, default="held",
                        help="the log's torque: held over each sample interval (a controller's command, what collect "
                             "logs; default) or sampled (an instantaneous measurement)")
    parser.add_argument("--weighting", choices=WEIGHTINGS, default="wls",
                        help="least squares weighted per joint by its noise variance (wls, default) or ordinary (ols)")
    parser.add_argument("--prior-weight", type=float, default=PRIOR_WEIGHT, metavar="LAMBDA",
                        help="weight of the divergence from the robot file in the consistent estimate "
                             "(default %(default)s)")
    parser.add_argument("--generated", default=None, metavar="DIR",
                        help="folder of ROBOT's generated drive-model code (default: generated/NAME_drives, else "
                             "the per-user cache)")
    parser.add_argument("--report", type=Path, default=None, metavar="DIR",
                        help="also write DIR/report.md, parameters.csv and the figures")
    parser.add_argument("--validate", type=Path, default=None, metavar="HELDOUT.csv",
                        help="a held-out log: the report's torque prediction (torque_heldout.png)")
    parser.add_argument("--truth", default=None, metavar="FILE",
                        help="the true robot file of simulated data: the report's parameter errors")
    parser.add_argument("--max-residual", type=float, default=FIT_LIMIT, metavar="FRACTION",
                        help="refuse a fit whose identified file leaves more than this share of a joint's RMS torque "
                             "unexplained, and clearly more than least squares (default %(default)s: worse than no "
                             "torque at all; wamrc.identification.sanity)")


def main(args: argparse.Namespace) -> int:
    check_output_file(COMMAND, args.out)
    try:
        identification, extras = _run(args)
        text, identified = _verdict(args, identification, extras["name"])
    except (IdentificationError, RobotFileError, LogError, GeneratedCodeError) as error:
        raise input_error(COMMAND, str(error)) from None
    try:
        write_atomically(args.out, text)
    except OSError as error:
        raise input_error(COMMAND, f"{args.out}: --out: {error.strerror or error}") from None
    for warning in identified.warnings:
        print(f"warning: {warning}")
    print(f"wrote {args.out} ({identification.model.base.count} base parameters; least squares "
          f"{identification.seconds['least_squares']:.2f} s, consistent estimate {identification.seconds['consistent']:.2f} s)")
    if args.report is not None:
        from wamrc.identification.report import write_report
        try:
            paths = write_report(args.report, identification, extras["validation"], extras["truth"])
        except OSError as error:
            raise input_error(COMMAND, f"{args.report}: --report: {error.strerror or error}") from None
        for path in paths:
            print(f"wrote {path}")
    return 0


def _verdict(args: argparse.Namespace, identification: Identification, name: str) -> tuple[str, Robot]:
    """The identified file's text and the Robot the generator reads from it, after the checks of
    wamrc.identification.sanity: its torque warnings printed, a fit it cannot honestly give or a
    file the generator refuses an IdentificationError."""
    for warning in sanity.torque_warnings(identification) + sanity.fit_warnings(identification):
        warn(COMMAND, warning)
    problem = sanity.fit_problem(identification, args.max_residual)
    if problem:
        raise IdentificationError(problem)
    text = identified_file_text(sanity.without_rounding_negatives(identification), name)
    identified, problem = sanity.generator_problem(text, args.out)
    if problem:
        raise IdentificationError(problem)
    return text, identified


def _run(args: argparse.Namespace) -> tuple[Identification, dict]:
    """Every check and computation before anything is written."""
    robot = load_robot(args.robot)
    name = args.name if args.name is not None else robot.name[:NAME_MAX_LENGTH - 3].rstrip("_") + "_id"
    if not NAME_PATTERN.match(name) or len(name) > NAME_MAX_LENGTH:
        raise IdentificationError(f"--name: {shown(name)} is not a robot name ({NAME_RULE}, at most "
                                  f"{NAME_MAX_LENGTH} characters)")
    if not args.prior_weight >= 0.0 or not np.isfinite(args.prior_weight):
        raise IdentificationError(f"--prior-weight: must be a finite number >= 0, got {args.prior_weight}")
    if not 0.0 < args.max_residual < np.inf:
        raise IdentificationError(f"--max-residual: must be a positive fraction, got {args.max_residual}")
    for flag, path in (("--out", args.out), ("--data", args.data), ("--report", args.report),
                       ("--validate", args.validate)):
        try:
            check_utf8_path(path or "")
        except UnreadableFile as error:
            raise IdentificationError(f"{path}: {flag}: {error.reason}") from None
    if not args.out.parent.is_dir():
        raise IdentificationError(f"{args.out}: --out: the folder {args.out.parent} does not exist")
    if args.out.is_dir():
        raise IdentificationError(f"{args.out}: --out: is a folder, not a robot file")
    if args.report is not None and args.report.exists() and not args.report.is_dir():
        raise IdentificationError(f"{args.report}: --report: exists and is not a folder")
    log = read_log(args.data)
    _check_joints(robot, log)
    problem = sanity.zero_torque(log)
    if problem:
        raise IdentificationError(problem)
    for warning in sanity.position_warnings(robot, log):
        warn(COMMAND, warning)
    validation_log = read_log(args.validate) if args.validate is not None else None
    if validation_log is not None:
        _check_joints(robot, validation_log)
    truth = load_robot(args.truth) if args.truth is not None else None
    if truth is not None and _geometry(truth) != _geometry(robot):
        raise IdentificationError(f"{truth.source}: link: the true robot file must have {robot.source.name}'s "
                                  f"geometry (convention, gravity, DH rows, joints) and drive data")
    try:
        model = Model.of(robot, args.generated)
    except (FileNotFoundError, ValueError) as error:
        if isinstance(error, (GeneratedCodeError, RobotFileError)):
            raise
        raise IdentificationError(f"--generated: {error}") from None
    identification = identify(model, log, args.cutoff, args.weighting, args.prior_weight, args.torque)
    validation = regression(model, validation_log, args.cutoff, args.torque) if validation_log is not None else None
    return identification, {"name": name, "validation": validation, "truth": truth}
