"""The imperfections of a real arm that an experiment can switch on (its [imperfections] table,
wamrc.experiments.schema), and their realisation as the arrays of one rollout.

Sensing, clock and actuation (realised as a wamrc.plant.closed_loop.LoopConditions):
- encoder quantisation: an encoder of `encoder_counts` counts per MOTOR revolution behind a
  transmission of ratio R_j measures the joint angle in steps of 2 pi / (counts R_j) (the
  WAM: 4096 counts, R = 42 ... 14.93, steps of 3.7e-5 ... 1.0e-4 rad);
- velocity estimation: the controller gets a first-order low-pass (cut-off `velocity_cutoff`
  [Hz]) of the finite difference of the measured angle instead of the true qd;
- white measurement noise: N(0, position_noise^2) [rad] on q, N(0, velocity_noise^2) [rad/s]
  on qd, independent per sample and joint;
- actuator delay: the torque commanded at sample k is applied from sample k + actuator_delay;
- sample-time jitter: sample k is taken at k Ts + delta_k, delta_k uniform on the plant steps
  within +-jitter [s] (delta_0 = 0; no drift: the instants scatter about the nominal grid);
- missed control steps: each sample (but the first) is missed with probability
  `missed_steps`; a missed sample holds the previous torque and the controller does not run.
Plant and model:
- torque saturation at the robot file's `effort` limits, in the controller (its
  direction-preserving scaling and RC anti-windup, generated/NAME/NAME_controller.h);
- an unmodelled payload at the tool (wamrc.plant.simulator adds it to the plant only);
- parametric error of the controller's nominal model: the description D0-D3
  (wamrc.control.linearization), then per-link factors (`link_scale`: the 10 standard
  parameters of link j times s_j: the same link s_j times heavier) and per-parameter factors
  (`parameter_scale`, 10 N values, Robot.standard_parameters order);
- period mismatch: the task's period is (1 + period_mismatch) L_Ref while the RC's delay stays
  designed for L_Ref (the controller's `period`).
Another machine:
- rounding: every value of the reference r, r', r'' moved by one unit in the last place, up or
  down at random (pattern `rounding` = 1, 2, ...; its own generator, so the other sequences of
  `seed` stay as they are): the last bits another CPU's math kernels may give (numpy's SIMD sin
  and cos differ between AVX2 and AVX-512 machines). A result that changes with it depends on
  the machine by as much; `python -m wamrc robustness --rounding N` measures it for every cell.

Every random sequence is drawn in numpy from the experiment's seed, one independent stream per
imperfection (numpy.random.SeedSequence(seed).spawn), so switching one on does not change the
others' draws and both engines get the same arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gen.robot import Robot
from wamrc.plant.closed_loop import LoopConditions
from wamrc.trajectories import Reference

STREAMS = ("position_noise", "velocity_noise", "jitter", "missed_steps")
"""The random sequences, in the order of their SeedSequence children."""


@dataclass(frozen=True)
class Payload:
    """A rigid body fixed to the last link's DH frame N: mass [kg], COM [m] in frame N, inertia
    tensor about the COM [kg m^2] in frame-N axes (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Imperfections:
    """The [imperfections] of an experiment (module docstring); the defaults are the thesis'
    ideal loop."""

    encoder_counts: int | None = None
    transmission: tuple[float, ...] | None = None  # default: the robot file's
    velocity_cutoff: float | None = None  # [Hz]; None: the true qd
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    saturation: bool = False
    payload: Payload | None = None
    description: str = "D0"
    link_scale: tuple[float, ...] | None = None
    parameter_scale: tuple[float, ...] | None = None
    period_mismatch: float = 0.0
    actuator_delay: int = 0
    jitter: float = 0.0
    missed_steps: float = 0.0
    rounding: int = 0  # 0: off
    seed: int = 0

    @property
    def random(self) -> bool:
        """Whether any sequence is random (the seed matters)."""
        return bool(self.position_noise or self.velocity_noise or self.jitter or self.missed_steps)

    def stream(self, name: str) -> np.random.Generator:
        """The random generator of the sequence `name` (one of STREAMS)."""
        return np.random.default_rng(np.random.SeedSequence(self.seed).spawn(len(STREAMS))[STREAMS.index(name)])

    def reference(self, reference: Reference) -> Reference:
        """The reference the loop runs on: `reference`, or with `rounding` each of its values one
        unit in the last place up or down (module docstring)."""
        if not self.rounding:
            return reference
        generator = np.random.default_rng(self.rounding)
        return Reference(*(np.where(generator.random(np.shape(values)) < 0.5, np.nextafter(values, -np.inf),
                                    np.nextafter(values, np.inf)) for values in reference))

    def resolution(self, robot: Robot) -> np.ndarray:
        """The encoder step per joint [rad] (zeros without quantisation)."""
        if self.encoder_counts is None:
            return np.zeros(robot.ndof)
        ratios = self.transmission or tuple(link.transmission for link in robot.links)
        return np.array([2.0 * math.pi / (self.encoder_counts * ratio) for ratio in ratios])

    def nominal_parameters(self, robot: Robot) -> np.ndarray:
        """The controller's model p: description, then link and parameter factors."""
        from wamrc.control.linearization import description_parameters

        p = description_parameters(robot, self.description)
        if self.link_scale is not None:
            p = p * np.repeat(np.asarray(self.link_scale, dtype=float), 10)
        if self.parameter_scale is not None:
            p = p * np.asarray(self.parameter_scale, dtype=float)
        return p

    def conditions(self, robot: Robot, nticks: int, sample_time: float, plant_timestep: float) -> LoopConditions:
        """The realised LoopConditions of one rollout of `nticks` samples."""
        ndof = robot.ndof
        substeps = int(round(sample_time / plant_timestep))
        position_noise = (self.position_noise * self.stream("position_noise").standard_normal((nticks, ndof))
                          if self.position_noise else np.zeros((nticks, ndof)))
        velocity_noise = (self.velocity_noise * self.stream("velocity_noise").standard_normal((nticks, ndof))
                          if self.velocity_noise else np.zeros((nticks, ndof)))
        plant_steps = np.full(nticks, substeps, dtype=np.intc)
        if self.jitter:
            reach = self.jitter_steps(plant_timestep)
            offsets = self.stream("jitter").integers(-reach, reach, size=nticks + 1, endpoint=True)
            offsets[0] = 0
            plant_steps += np.diff(offsets).astype(np.intc)
        missed = np.zeros(nticks, dtype=bool)
        if self.missed_steps:
            missed = self.stream("missed_steps").random(nticks) < self.missed_steps
            missed[0] = False
        cutoff = self.velocity_cutoff
        return LoopConditions(sample_time, plant_steps, self.resolution(robot), position_noise, velocity_noise,
                              missed, None if cutoff is None else -math.expm1(-2.0 * math.pi * cutoff * sample_time),
                              self.actuator_delay)

    def jitter_steps(self, plant_timestep: float) -> int:
        """The jitter's reach in plant steps."""
        return int(round(self.jitter / plant_timestep))
