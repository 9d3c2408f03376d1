"""`python -m wamrc case2`: one Case 2 rollout (thesis section 5.5) of the WAM in MuJoCo.

The plant (wamrc.plant) is the robot file's own description D0 in MuJoCo, stepped every
100 us, with the joint friction of eq. 169 added to the torque (eq. 171). Every 1 ms the
controller samples q, qd, computes nu per joint (computed torque, eq. 128, or repetitive,
eq. 140) and the feedback linearisation tau_c = M^(q) nu + V^(q, qd) + G^(q) (eq. 27) through
the compiled generated C with the parameter vector of description D0..D3 (section 5.5.1);
tau_c is held until the next sample. Trajectory A runs repetitive control on joint 2 only
(computed torque on the others), trajectory B on every joint; "ct" is computed torque
everywhere (section 5.5.1).

Metrics are those of Table 1 (see the errata): int |e| dt and int |u| dt, u = nu, over
[17, 60] s and [0, 60] s, as sums over the 1 ms samples (rectangle rule, wamrc.experiments.metrics);
a run of 17 s or less has its steady-state window over its second half instead. Beside them
(wamrc.experiments.runner.Rollout.metrics): the feedback effort int |u - r''| over [0, 60] s,
the RMS of u above 50 Hz over [17, 60] s and the peak |tau| per joint; `info["limits"]` counts,
per joint, the samples at or beyond its position range, its continuous torque (the robot
file's `effort`) and its velocity limit.

Controllers (`Experiment.controller`, with the RC gains `Experiment.gains`, default the
thesis'): "rc" and "ct" are the thesis' experiments; the fair baselines run the joints that
"rc" puts under RC (`baseline_joints`) with "pd", the RC's PD part alone (Kbar3 = Krc = 0,
no r''), or "ct-rc", CT at the RC's stiffness with r'' (KP = -Kbar1, KD = -Kbar2), the other
joints with the thesis' CT (64/16) as in "rc". Each is a controller of the runner with
explicit gains (`Experiment.controller_spec`).

Every experiment here is an experiment file of the runner (wamrc.experiments.runner;
`experiment_spec` gives it, wamrc/experiments/files/thesis_*.toml are four of them).

Two engines run the same loop: "c" (wamrc/plant/closed_loop.c: one C call per rollout through
the shipped C controller, generated/NAME_params/NAME_params_controller.c with the thesis'
settings; the default) and "python" (the reference
controllers of wamrc.control.computed_torque / wamrc.control.repetitive stepped from Python);
they give bit-identical results (tests/test_case2.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from gen.robot import Robot, load
from wamrc.cli import check_output_folder, comma_separated, input_error
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.linearization import DESCRIPTIONS, generated_folder, load_controller
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_DELAY
from wamrc.dynamics.generated import GeneratedCodeError
from wamrc.experiments.imperfections import Imperfections
from wamrc.experiments.metrics import STEADY_STATE_FROM
from wamrc.experiments.outputs import report
from wamrc.experiments.verdict import EXIT_UNBOUNDED
from wamrc.experiments.runner import THESIS_CT, Gains, Resolved, Rollout, resolve, resolve_gains
from wamrc.experiments.runner import simulate as runner_simulate
from wamrc.experiments.schema import ControllerSpec, ExperimentSpec, PlantSpec, ReferenceSpec
from wamrc.plant.closed_loop import DivergedError
from wamrc.plant.simulator import PlantOptions
from wamrc.trajectories import THESIS_PERIOD, JointTrajectory, Reference, trajectory_a, trajectory_b

TRAJECTORIES = {"A": trajectory_a, "B": trajectory_b}
CONTROLLERS = ("rc", "ct", "pd", "ct-rc")
ENGINES = ("c", "python")
__all__ = ["Experiment", "Rollout", "run", "simulate"]
SIMULATION_OPTIONS = PlantOptions(visual=False)
"""The plant of the experiments (visual geoms only cost time; they carry no mass)."""
PLANT_INTEGRATORS = ("Euler", "implicitfast", "RK4")
"""The MuJoCo integrators the commands offer (wamrc.plant.PlantOptions discusses them)."""
METRICS = (("e", STEADY_STATE_FROM), ("u", STEADY_STATE_FROM), ("e", 0.0), ("u", 0.0))
"""(quantity, window start [s]) of the four Table 1 columns (wamrc.experiments.metrics)."""


@dataclass(frozen=True)
class Experiment:
    """One experiment of section 5.5: trajectory, controller, description and friction."""

    trajectory: str = "A"
    controller: str = "rc"
    description: str = "D0"
    friction: tuple[float, float] = (0.0, 0.0)
    duration: float = 60.0
    gains: tuple[float, float, float] = (THESIS_GAINS.kp, THESIS_GAINS.kd, THESIS_GAINS.krc)

    def __post_init__(self) -> None:
        if self.trajectory not in TRAJECTORIES:
            raise ValueError(f"trajectory: unknown value {self.trajectory!r} (expected one of {list(TRAJECTORIES)})")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller: unknown value {self.controller!r} (expected one of {list(CONTROLLERS)})")
        if self.description not in DESCRIPTIONS:
            raise ValueError(f"description: unknown value {self.description!r} (expected one of {list(DESCRIPTIONS)})")
        if len(self.friction) != 2 or not all(math.isfinite(d) and d >= 0.0 for d in self.friction):
            raise ValueError(f"friction: need two finite non-negative coefficients d0,d1, got {self.friction!r}")
        if not self.duration >= SAMPLE_TIME:
            raise ValueError(f"duration: must be at least one controller sample ({SAMPLE_TIME:g} s), "
                             f"got {self.duration!r}")
        if len(self.gains) != 3 or not all(math.isfinite(g) for g in self.gains):
            raise ValueError(f"gains: need three finite numbers KP,KD,KRC, got {self.gains!r}")

    def baseline_joints(self, ndof: int) -> np.ndarray:
        """The joints "rc" runs under repetitive control: joint 2 for A, all for B (section
        5.5.1); the baselines "pd" and "ct-rc" replace the RC on exactly these."""
        if self.trajectory == "A":
            return np.arange(ndof) == 1
        return np.ones(ndof, dtype=bool)

    def repetitive_mask(self, ndof: int) -> np.ndarray:
        """Joints under the repetitive law (eq. 140): `baseline_joints` for "rc" and "pd"."""
        if self.controller in ("ct", "ct-rc"):
            return np.zeros(ndof, dtype=bool)
        return self.baseline_joints(ndof)

    def controller_spec(self, ndof: int) -> ControllerSpec:
        """The runner's controller of this experiment: the laws of `repetitive_mask`, the thesis'
        gains for "ct" and for "rc" with the thesis' gains, else explicit numbers: "rc" with
        `gains`, "pd" with their PD part (RepetitiveGains.pd_part), "ct-rc" with their stiffness
        (RepetitiveGains.stiffness) on `baseline_joints` and 64/16 on the others."""
        law = tuple("rc" if rc else "ct" for rc in self.repetitive_mask(ndof))
        rc = RepetitiveGains(*self.gains)
        if self.controller == "ct" or (self.controller == "rc" and rc == THESIS_GAINS):
            return ControllerSpec(law=law, gains="thesis")
        if self.controller == "ct-rc":
            stiff = self.baseline_joints(ndof)
            explicit = tuple((key, tuple(float(x) for x in np.where(stiff, value, thesis)))
                             for key, value, thesis in zip(("ct_kp", "ct_kd"), rc.stiffness(), THESIS_CT))
            return ControllerSpec(law=law, gains="explicit", explicit=explicit)
        rc = rc.pd_part() if self.controller == "pd" else rc
        return ControllerSpec(law=law, gains="explicit",
                              explicit=(("rc_kp", rc.kp), ("rc_kd", rc.kd), ("rc_krc", rc.krc)))

    def loop_gains(self, ndof: int) -> Gains:
        """The per-joint gains the runner resolves for `controller_spec`."""
        spec = ExperimentSpec(name=self.name, controller=self.controller_spec(ndof))
        return resolve_gains(spec, ndof, THESIS_DELAY)

    @property
    def name(self) -> str:
        """A file-name-safe label, e.g. A_rc_D0_d0=0_d1=0 (the output folder of `case2`), with
        _gains=KP,KD,KRC appended for other than the thesis' gains."""
        d0, d1 = self.friction
        name = f"{self.trajectory}_{self.controller}_{self.description}_d0={d0:g}_d1={d1:g}"
        if self.gains != (THESIS_GAINS.kp, THESIS_GAINS.kd, THESIS_GAINS.krc):
            name += "_gains=" + ",".join(f"{g:.6g}" for g in self.gains)
        return name


def experiment_spec(experiment: Experiment, plant_options: PlantOptions = SIMULATION_OPTIONS) -> ExperimentSpec:
    """The experiment file's content of a thesis experiment (wamrc/experiments/files/thesis_*.toml
    are four of them)."""
    return ExperimentSpec(
        name=experiment.name, robot="wam7", reference=ReferenceSpec(trajectory=experiment.trajectory),
        controller=experiment.controller_spec(7),
        plant=PlantSpec(integrator=plant_options.integrator, timestep=plant_options.timestep,
                        friction=experiment.friction),
        imperfections=Imperfections(description=experiment.description), duration=experiment.duration)


def simulate(robot: Robot, trajectory: JointTrajectory, repetitive_mask: np.ndarray, parameters: np.ndarray,
             friction: tuple[float, float] = (0.0, 0.0), duration: float = 60.0, *, engine: str = "c",
             plant_options: PlantOptions = SIMULATION_OPTIONS, generated: str | Path | None = None,
             q0: np.ndarray | None = None, qd0: np.ndarray | None = None, gains: Gains | None = None) -> Rollout:
    """Run the thesis' loop (1 ms, L = 0.984 s, the thesis' gains unless `gains`, e.g.
    Experiment.loop_gains) for `duration` seconds on any joint trajectory, from (q0, qd0)
    (default: rest at q = 0), with the linearisation's description p."""
    spec = ExperimentSpec(name="case2", robot=robot.name, plant=PlantSpec(plant_options.integrator,
                                                                          plant_options.timestep, friction),
                          duration=duration)
    nticks = int(round(duration / SAMPLE_TIME))
    reference = Reference(*(np.ascontiguousarray(x) for x in trajectory(np.arange(nticks) * SAMPLE_TIME)))
    n = robot.ndof
    if gains is None:
        gains = resolve_gains(spec, n, THESIS_DELAY)  # the thesis' (the spec's default controller)
    resolved = Resolved(spec, robot, reference, trajectory.periodic_from, THESIS_PERIOD, THESIS_PERIOD,
                        np.asarray(repetitive_mask, dtype=bool), gains, THESIS_DELAY,
                        np.asarray(parameters, dtype=float), np.full(n, np.inf),
                        replace(plant_options, visual=False))
    initial = (np.zeros(n) if q0 is None else q0, np.zeros(n) if qd0 is None else qd0)
    try:
        return runner_simulate(resolved, engine=engine, generated=generated, initial=initial)
    except DivergedError as error:
        raise RuntimeError(str(error)) from None


def run(experiment: Experiment, robot: Robot | None = None, *, engine: str = "c",
        plant_options: PlantOptions = SIMULATION_OPTIONS, generated: str | Path | None = None) -> Rollout:
    """One thesis experiment on the WAM (or `robot`, which must have transmissions for d1 > 0),
    through the experiment runner."""
    robot = robot if robot is not None else load("wam7")
    spec = experiment_spec(experiment, plant_options)
    rollout = runner_simulate(resolve(dataclasses.replace(spec, robot=robot.name), robot), engine=engine,
                              generated=generated)
    rollout.experiment = experiment
    return rollout


def add_experiment_arguments(parser: argparse.ArgumentParser, trajectory: str = "A",
                             duration: float = 60.0) -> None:
    """--trajectory, --controller, --description, --friction, --duration: one `Experiment`."""
    parser.add_argument("--trajectory", choices=sorted(TRAJECTORIES), default=trajectory)
    parser.add_argument("--controller", choices=CONTROLLERS, default="rc",
                        help="rc: repetitive (joint 2 for A, all joints for B), ct: computed torque; the "
                             "baselines on rc's joints: pd (its PD part, Krc = 0), ct-rc (CT at its stiffness)")
    parser.add_argument("--gains", type=comma_separated(3, "KP,KD,KRC"), default=None, metavar="KP,KD,KRC",
                        help="RC gains of rc / pd / ct-rc (default the thesis' -8.90e3,-3.03e2,2.38e3)")
    parser.add_argument("--description", choices=sorted(DESCRIPTIONS), default="D0",
                        help="description used by the linearisation (D1-D3: +10/20/30 %% COM and inertia)")
    parser.add_argument("--friction", type=comma_separated(2, "d0,d1"), default=(0.0, 0.0), metavar="d0,d1",
                        help="joint friction coefficients of eq. 169 [N m s/rad] (default 0,0)")
    parser.add_argument("--duration", type=float, default=duration,
                        help=f"simulated time [s] (default {duration:g})")


def experiment_from_arguments(args: argparse.Namespace, command: str) -> Experiment:
    """The `Experiment` of `add_experiment_arguments`' options; a bad value exits with one line."""
    extra = {} if args.gains is None else {"gains": tuple(args.gains)}
    try:
        return Experiment(args.trajectory, args.controller, args.description, args.friction, args.duration, **extra)
    except ValueError as error:
        raise input_error(command, str(error)) from None


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """--integrator of the MuJoCo plant and --generated, the folder of the linearisation's C."""
    parser.add_argument("--integrator", choices=PLANT_INTEGRATORS, default=SIMULATION_OPTIONS.integrator,
                        help="MuJoCo integrator of the plant, 100 us step (default %(default)s; RK4 is ~4x slower)")
    parser.add_argument("--generated", default=None, metavar="DIR",
                        help="folder of the generated run-time-parameter C (default: generated/wam7_params of the "
                             "working directory, else generated once into the per-user cache)")


def load_generated(robot: Robot, folder: str | None, command: str) -> Path:
    """The checked generated folder for a command, its controller compiled: a missing or
    mismatched folder exits with one line."""
    try:
        checked = generated_folder(robot, folder)
        load_controller(robot, checked)
        return checked
    except GeneratedCodeError as error:
        raise input_error(command, f"--generated: {error}" if folder is not None else str(error)) from None


def configure(parser: argparse.ArgumentParser) -> None:
    add_experiment_arguments(parser)
    add_plant_arguments(parser)
    parser.add_argument("--engine", choices=ENGINES, default="c", help="closed loop in C (default) or Python")
    parser.add_argument("--out", type=Path, default=Path("results/case2"), help="output folder")
    parser.add_argument("--allow-unbounded", action="store_true",
                        help="exit 0 even if the run is not bounded or a joint reaches its limit (default: exit 3)")


def main(args: argparse.Namespace) -> int:
    check_output_folder("case2", args.out)
    experiment = experiment_from_arguments(args, "case2")
    options = replace(SIMULATION_OPTIONS, integrator=args.integrator)
    robot = load("wam7")
    generated = load_generated(robot, args.generated, "case2")
    try:
        rollout = run(experiment, robot, engine=args.engine, plant_options=options, generated=generated)
    except DivergedError as error:
        print(f"python -m wamrc case2: unbounded: {experiment.name}: {error}; nothing written (exit {EXIT_UNBOUNDED})",
              file=sys.stderr)
        return EXIT_UNBOUNDED
    return report("case2", rollout, args.out / experiment.name, title=experiment.name,
                  controller=experiment.controller, allow_unbounded=args.allow_unbounded)
