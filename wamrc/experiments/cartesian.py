"""Cartesian periodic references: the tool traces a circle or a figure-eight in a plane, mapped
to a joint reference by damped least-squares inverse kinematics through the generated
kinematics (NAME_tool_jacobian: the tool's pose and geometric Jacobian, gen.frames).

The path, period T, phase s = 2 pi t / T, in the plane through the centre c with unit normal n
and orthonormal axes u, v (u: the base x axis projected on the plane, or y if x is normal to
it; v = n x u):
    circle:        p(t) = c + r (cos s u + sin s v)
    figure-eight:  p(t) = c + r (sin s u + sin 2s / 2 v)      (Gerono's lemniscate)

The inverse kinematics solves for the tool position only, its orientation left free, with
the damped least squares of Wampler (1986) and Nakamura & Hanafusa (1986) (see S. R. Buss,
"Introduction to inverse kinematics with Jacobian transpose, pseudoinverse and damped least
squares methods", 2004), the redundancy pulled towards the posture q0 of the file in the
damped pseudo-inverse's null space:
    A  = J J^T + lambda^2 I,   J = the position rows of the tool Jacobian (base frame),
    dq = J^T A^-1 e,   e = p(t) - p_tool(q),
iterated at each of SAMPLES samples of a period, warm-started from the previous one, until
|e| <= TOLERANCE, after one posture step (I - J^T A^-1 J) k (q0 - q) per sample; the period
is marched again from where it ended until it closes (q at its end equals q at its start to
CLOSURE: the posture steps make the periodic orbit attract), and the last period's samples
become a SampledPeriodicReference (the periodic cubic spline of the CSV references: r, r', r''
continuous and exactly periodic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gen.robot import Robot
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.trajectories import SampledPeriodicReference

SHAPES = ("circle", "figure-eight")
SAMPLES = 1000  # per period
DAMPING = 1e-3  # lambda [m]
POSTURE_GAIN = 0.05  # k, per iteration
TOLERANCE = 1e-9  # [m]
CLOSURE = 1e-9  # [rad]
MAX_ITERATIONS = 200  # per sample
MAX_PERIODS = 50


class InverseKinematicsError(ValueError):
    """The tool cannot follow the path (unreachable, or the iteration does not converge): the
    message names the time and the remaining error."""


@dataclass(frozen=True)
class CartesianPath:
    """A closed curve of the tool in a plane (module docstring)."""

    shape: str
    center: tuple[float, float, float]
    radius: float
    period: float
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, v), the plane's orthonormal axes."""
        n = np.asarray(self.normal, dtype=float)
        n = n / np.linalg.norm(n)
        base = np.eye(3)[0] if abs(n[0]) < 0.9 else np.eye(3)[1]
        u = base - (base @ n) * n
        u /= np.linalg.norm(u)
        return u, np.cross(n, u)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """p(t), shape t.shape + (3,)."""
        s = 2.0 * math.pi * np.asarray(t, dtype=float)[..., None] / self.period
        u, v = self.axes()
        if self.shape == "circle":
            planar = np.cos(s) * u + np.sin(s) * v
        else:
            planar = np.sin(s) * u + 0.5 * np.sin(2.0 * s) * v
        return np.asarray(self.center) + self.radius * planar


def reach(robot: Robot) -> float:
    """An upper bound of the tool's distance from the base origin over every q: each DH frame
    sits at most sqrt(a^2 + d^2) from the one before (d plus its joint's largest |q| for a
    prismatic joint), the tool |xyz| from the last; inf if a prismatic joint has no limits."""
    total = math.hypot(*robot.tool.xyz)
    for link in robot.links:
        d = abs(link.d)
        if not link.revolute:
            if link.limits is None:
                return math.inf
            d += max(abs(limit) for limit in link.limits)
        total += math.hypot(link.a, d)
    return total


def solve_position(dynamics: CompiledDynamics, target: np.ndarray, q: np.ndarray, posture: np.ndarray,
                   time: float = 0.0) -> np.ndarray:
    """The joint angles that put the tool at `target`, from `q`: one step towards the posture
    in the null space, then damped least-squares steps until |e| <= TOLERANCE (module
    docstring)."""
    q = np.array(q, dtype=float)
    error = np.inf
    for iteration in range(MAX_ITERATIONS):
        pose, jacobian = dynamics.tool_jacobian(q)
        e = target - pose[:3, 3]
        error = float(np.linalg.norm(e))
        if error <= TOLERANCE and iteration:
            return q
        position = jacobian[:3]
        damped = position @ position.T + DAMPING ** 2 * np.eye(3)
        q = q + position.T @ np.linalg.solve(damped, e)
        if iteration == 0:
            pull = POSTURE_GAIN * (posture - q)
            q = q + pull - position.T @ np.linalg.solve(damped, position @ pull)
    raise InverseKinematicsError(f"the tool does not reach the path at t = {time:g} s: {error:.3g} m away after "
                                 f"{MAX_ITERATIONS} iterations (out of reach, or the posture far from the path)")


def joint_reference(path: CartesianPath, dynamics: CompiledDynamics, posture: np.ndarray,
                    samples: int = SAMPLES) -> SampledPeriodicReference:
    """The periodic joint reference whose tool follows `path` (module docstring)."""
    posture = np.asarray(posture, dtype=float)
    times = np.arange(samples) * (path.period / samples)
    targets = path(times)
    q = solve_position(dynamics, targets[0], posture, posture)
    for _ in range(MAX_PERIODS):
        start = q
        rows = []
        for time, target in zip(times, targets):
            q = solve_position(dynamics, target, q, posture, float(time))
            rows.append(q)
        q = solve_position(dynamics, targets[0], q, posture, path.period)
        if np.abs(q - start).max() <= CLOSURE:
            rows[0] = q
            return SampledPeriodicReference(times, np.array(rows), path.period)
    raise InverseKinematicsError(f"the joint path does not close after {MAX_PERIODS} periods "
                                 f"(|q(T) - q(0)| = {np.abs(q - start).max():.3g} rad)")


def tool_positions(dynamics: CompiledDynamics, q: np.ndarray) -> np.ndarray:
    """The tool's position at each row of q (batched NAME_tool_pose)."""
    return dynamics.tool_pose(np.ascontiguousarray(q, dtype=float))[..., :3, 3]


def tool_tracking(path: CartesianPath, dynamics: CompiledDynamics, time: np.ndarray, q: np.ndarray,
                  steady_from: float, stretch: float = 1.0) -> dict[str, float]:
    """The tool's distance from the path (the tool at q, from the generated kinematics, against
    p(t / stretch), `stretch` = 1 + the period mismatch): max and RMS [m] from steady_from on,
    and max over the whole run."""
    distance = np.linalg.norm(tool_positions(dynamics, q) - path(np.asarray(time) / stretch), axis=-1)
    steady = distance[np.asarray(time) >= steady_from]
    return {"tool_error_max_m": float(distance.max()), "tool_error_steady_max_m": float(steady.max()),
            "tool_error_steady_rms_m": float(np.sqrt(np.mean(steady ** 2)))}


def plot_tool_path(path: CartesianPath, dynamics: CompiledDynamics, time: np.ndarray, q: np.ndarray,
                   steady_from: float, out: Path, title: str, stretch: float = 1.0) -> Path:
    """The planned path and the tool's path from steady_from on, in the plane's axes (u, v) [mm]
    about the centre, and the distance over time."""
    from wamrc.experiments.figures import COLORS, label_axes, new_figure, save_figure

    u, v = path.axes()
    steady = np.asarray(time) >= steady_from
    offset = tool_positions(dynamics, q[steady]) - np.asarray(path.center)
    planned = path(np.linspace(0.0, path.period, 401)) - np.asarray(path.center)
    figure, (plane, error) = new_figure(columns=2, title=f"{title}: tool path", size=(11.0, 4.5), sharex=False)
    plane.plot(1e3 * planned @ u, 1e3 * planned @ v, color=COLORS["reference"], linestyle="--", label="path")
    plane.plot(1e3 * offset @ u, 1e3 * offset @ v, color=COLORS["RC"], linewidth=0.8, label=f"tool, t >= {steady_from:g} s")
    plane.set_aspect("equal", adjustable="datalim")
    label_axes(plane, "u [mm]", "v [mm]")
    distance = np.linalg.norm(tool_positions(dynamics, q) - path(np.asarray(time) / stretch), axis=-1)
    error.semilogy(time, np.maximum(1e3 * distance, 1e-9), color=COLORS["RC"], linewidth=0.8)
    label_axes(error, "time t [s]", "distance from the path [mm]", legend=False)
    return save_figure(figure, out)
