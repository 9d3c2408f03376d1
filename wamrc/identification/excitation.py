"""Optimal excitation trajectories for identification: `python -m wamrc excite --robot wam7
[--period 10] [--harmonics 5] --out EXC.toml`.

Each joint follows a periodic finite Fourier series (Swevers, Ganseman, Tukel, De Schutter and
Van Brussel, "Optimal robot excitation and identification", IEEE Trans. Robotics and
Automation 13(5), 1997, eq. 10), w_f = 2 pi / period:

    q_j(t)   = q_j0 + sum_{k=1..H} [ a_jk / (w_f k) sin(w_f k t) - b_jk / (w_f k) cos(w_f k t) ]
    q_j'(t)  =        sum_k [ a_jk cos(w_f k t) + b_jk sin(w_f k t) ]
    q_j''(t) =        sum_k [ -a_jk w_f k sin(w_f k t) + b_jk w_f k cos(w_f k t) ]

so a_jk, b_jk are velocity amplitudes [rad/s] (m/s for a prismatic joint). The coefficients
minimise the condition number of the stacked base regressor W = [Yb(q(t_1), q'(t_1), q''(t_1));
...; Yb(t_G)] over G = POINTS_PER_CYCLE H samples of one period (Swevers et al.'s criterion; Yb
of gen.base_parameters, with the drive parameters if the robot file gives drive fields, through
the compiled generated NAME_base_regressor), subject to, for every joint and every t,

    low_j + margin <= q_j(t) <= high_j - margin,   |q_j'(t)| <= V_j,   |q_j''(t)| <= A_j.

The series is linear in x = (q_j0, a_jk, b_jk), so the constraints are linear; they are imposed
on the G samples (spacing h = period / G) tightened so that they hold for every t: between
samples a smooth periodic f exceeds its largest sample by at most (h/2)^2 / 2 max|f''| at its
extremum (Taylor), and q'' is a trigonometric polynomial of degree H in w_f t, so
max|q''''| <= (w_f H)^2 max|q''| and max|q'''| <= w_f H max|q''| (Bernstein's inequality;
A. Zygmund, "Trigonometric Series", 1959, ch. X). Hence the sampled constraints

    q_j within [low_j + margin + h^2/8 A_j, high_j - margin - h^2/8 A_j],
    |q_j'| <= V_j - h^2/8 w_f H A_j,   |q_j''| <= A_j (1 - (h w_f H)^2 / 8)

imply the continuous ones.

The objective. cond(W) = sigma_max / sigma_min is not differentiable where the extreme singular
values are multiple, and at its minimisers they are (for the WAM three nearly equal largest and
two smallest): an optimiser on it zigzags, stops anywhere along the way, and a change of the
inputs' last bits moves where (1-ulp bound changes moved the WAM's cond by 0.5 %). So the
optimiser minimises the condition number in the Schatten q-norm (||W||_q = (sum_i sigma_i^q)^(1/q)),

    kappa_q(W) = ||W||_q ||W^+||_q = ((sum_i sigma_i^q) (sum_i sigma_i^-q))^(1/q),  q = SCHATTEN,

smooth wherever W has full rank, with cond(W) <= kappa_q(W) <= NBASE^(2/q) cond(W) and
kappa_q -> cond as q -> inf; scipy's SLSQP on log10 kappa_q converges (to FTOL, within
MAX_ITERATIONS) to a local minimiser, which rounding-level changes of the inputs do not move.
Its gradient, with lambda_i, v_i the eigenpairs of W'W and c_i the derivative of log10 kappa_q
by log lambda_i, is d/dx = 2 sum_k tr(W_k M (dW_k/dx)') over the samples k, M = sum_i c_i v_i v_i' / lambda_i;
dW_k/dx is the partial derivative of Yb by joint j's q, q' or q'' (central differences of the
batched regressor, exact for q'' and for the velocity terms, quadratic in q') times the
basis' entry. The start is random (seeded): offsets at the middle of each range, coefficients
uniform in [-1, 1] scaled per joint to the largest feasible size. The result is rounded to
STORED_DIGITS significant digits, brought back inside the constraints if rounding or the
optimiser's tolerance left it a hair outside (scaling the joint's oscillation about its
offset), and cond(W) (the spectral one, which the file reports) is computed for it and for the
start.

EXC.toml (every number as Python's repr, which reads back exactly):

    # comment lines: the command and the condition numbers
    robot = "wam7"                     # the robot file's name
    period = 10.0                      # [s]
    harmonics = 5                      # H
    seed = 0
    base_parameters = 48               # columns of Yb (drive parameters included if drives)
    drives = true
    samples = 100                      # G
    condition_number = 21.7            # cond(W) of this trajectory
    start_condition_number = 1830.4    # cond(W) of the random start
    position_margin = 0.2              # [rad]
    velocity_bound = [1.5, ...]        # V_j [rad/s]
    acceleration_bound = [6.0, ...]    # A_j [rad/s^2]

    [[joint]]                          # one per joint, base to tip
    offset = 0.0                       # q_j0 [rad]
    a = [...]                          # a_j1 .. a_jH [rad/s]
    b = [...]                          # b_j1 .. b_jH [rad/s]

`load_excitation(path)` reads it back (ExcitationError naming file, field and reason); a
FourierExcitation is callable, t -> wamrc.trajectories.Reference, which is how an experiment's
`[reference] excitation = "EXC.toml"` tracks it.
"""

from __future__ import annotations

import argparse
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from gen.drives import drive_kinds
from gen.files import MEBIBYTE, UnreadableFile, read_text, shown, write_atomically
from gen.robot import MAX_MAGNITUDE, Robot, RobotFileError
from wamrc.cli import check_output_file, input_error, per_joint, per_joint_numbers, progress_bar
from wamrc.identification.robot_file import load_robot
from wamrc.trajectories import Reference

DEFAULT_PERIOD = 10.0
DEFAULT_HARMONICS = 5
DEFAULT_VELOCITY = 1.5
"""V_j [rad/s] of a joint whose robot file gives no `velocity`."""
DEFAULT_ACCELERATION = 6.0
"""A_j [rad/s^2] (robot files have no acceleration limit)."""
DEFAULT_MARGIN = 0.2
"""Distance kept from each position limit [rad]: room for the tracking error of the arm the
model is wrong about. `collect`'s computed torque on the nominal WAM tracking a default design
on arms with every link's mass and inertia 30 % off, COMs moved 2 cm and a 0.25 kg payload
leaves errors up to 0.09 rad at the wrist (its small inertia over the gravity error), which a
0.1 rad margin left 0.04 rad from a limit; this keeps twice that error (tests/test_estimation.py)."""
POINTS_PER_CYCLE = 20
"""Samples per period of the highest harmonic: G = POINTS_PER_CYCLE H per period."""
SCHATTEN = 24.0
"""q of the objective kappa_q (module docstring): cond <= kappa_q <= NBASE^(1/12) cond."""
MAX_ITERATIONS = 400
"""SLSQP's iteration cap; the WAM's default design converges in about 200."""
FTOL = 1e-12
"""SLSQP's stopping tolerance on log10 kappa_q."""
STORED_DIGITS = 12
FD_STEP = 1e-6
"""Central-difference step of Yb's partial derivatives [rad, rad/s, rad/s^2]."""
TIGHTENING = 1e-9
"""Relative tightening of the optimiser's constraints, room for rounding the result."""
MAX_FILE_BYTES = MEBIBYTE
"""An excitation file is at most 1 MiB (the WAM's, 5 harmonics, is 3 KiB)."""
MAX_HARMONICS = 200
"""Of an excitation file (`excite` designs far fewer: MAX_CONSTRAINT_ENTRIES)."""
MAX_JOINTS = 256
MAX_PERIOD = 3600.0
"""s: an excitation's period (the optimiser's samples grow with the harmonics, not the period)."""
MAX_CONSTRAINT_ENTRIES = 20_000_000
"""The optimiser's dense constraint matrix, 3 G N x N (1 + 2H) (G = POINTS_PER_CYCLE H): the WAM
at H = 5 has 0.16e6 entries, at H = 50 15e6."""
FIELDS = {"robot", "period", "harmonics", "seed", "base_parameters", "drives", "samples", "condition_number",
          "start_condition_number", "position_margin", "velocity_bound", "acceleration_bound", "joint"}


class ExcitationError(ValueError):
    """An excitation that cannot be designed or read; one line: `file: field: reason`."""

    def __init__(self, source: Path | str, field_name: str, reason: str):
        self.source, self.field, self.reason = source, field_name, reason
        super().__init__(f"{source}: {field_name}: {reason}")


@dataclass(frozen=True)
class FourierExcitation:
    """The Fourier series of every joint (module docstring) and how it was designed."""

    robot: str
    period: float
    offset: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    seed: int = 0
    base_parameters: int = 0
    drives: bool = False
    samples: int = 0
    condition_number: float = math.nan
    start_condition_number: float = math.nan
    position_margin: float = DEFAULT_MARGIN
    velocity_bound: tuple[float, ...] = ()
    acceleration_bound: tuple[float, ...] = ()
    optimiser: str = field(default="", compare=False)
    """How the optimiser ended (a comment line of EXC.toml; not read back)."""

    @property
    def ndof(self) -> int:
        return len(self.offset)

    @property
    def harmonics(self) -> int:
        return len(self.a[0])

    def __call__(self, t: np.ndarray) -> Reference:
        """q, q', q'' at times t (arrays t.shape + (N,)), the series of the module docstring."""
        t = np.asarray(t, dtype=float)
        position, velocity, acceleration = basis(t.reshape(-1), self.period, self.harmonics)
        x = coefficients(self)  # N x (1 + 2H)
        shape = t.shape + (self.ndof,)
        return Reference(*(np.ascontiguousarray((matrix @ x.T).reshape(shape))
                           for matrix in (position, velocity, acceleration)))

    def to_toml(self, command: str) -> str:
        """The EXC.toml text (module docstring)."""
        numbers = lambda values: "[" + ", ".join(repr(float(v)) for v in values) + "]"  # noqa: E731
        lines = [f"# Fourier excitation (Swevers et al. 1997) of {self.robot}: {command}",
                 f"# cond(Yb) over {self.samples} samples: {self.condition_number:.6g} optimised, "
                 f"{self.start_condition_number:.6g} at the random start ({self.base_parameters} base parameters"
                 f"{', drive parameters included' if self.drives else ''})",
                 *([f"# {self.optimiser}"] if self.optimiser else []),
                 f'robot = "{self.robot}"', f"period = {float(self.period)!r}", f"harmonics = {self.harmonics}",
                 f"seed = {self.seed}", f"base_parameters = {self.base_parameters}",
                 f"drives = {str(self.drives).lower()}", f"samples = {self.samples}"]
        lines += [f"{name} = {float(getattr(self, name))!r}" for name in ("condition_number", "start_condition_number")
                  if math.isfinite(getattr(self, name))]
        lines.append(f"position_margin = {float(self.position_margin)!r}")
        lines += [f"{name} = {numbers(getattr(self, name))}" for name in ("velocity_bound", "acceleration_bound")
                  if getattr(self, name)]
        for j in range(self.ndof):
            lines += ["", f"[[joint]]  # joint {j + 1}", f"offset = {float(self.offset[j])!r}",
                      f"a = {numbers(self.a[j])}", f"b = {numbers(self.b[j])}"]
        return "\n".join(lines) + "\n"


def basis(t: np.ndarray, period: float, harmonics: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The matrices (len(t) x (1 + 2H)) mapping one joint's (q0, a_1..a_H, b_1..b_H) to q, q', q''
    at the times t (module docstring)."""
    frequencies = 2.0 * math.pi / period * np.arange(1, harmonics + 1)
    phase = np.outer(t, frequencies)
    sine, cosine = np.sin(phase), np.cos(phase)
    ones, zeros = np.ones((len(t), 1)), np.zeros((len(t), 1))
    return (np.hstack([ones, sine / frequencies, -cosine / frequencies]),
            np.hstack([zeros, cosine, sine]),
            np.hstack([zeros, -sine * frequencies, cosine * frequencies]))


def coefficients(excitation: FourierExcitation) -> np.ndarray:
    """x as an N x (1 + 2H) array: per joint (q0, a_1..a_H, b_1..b_H)."""
    return np.column_stack([np.asarray(excitation.offset, dtype=float), np.asarray(excitation.a, dtype=float),
                            np.asarray(excitation.b, dtype=float)])


@dataclass(frozen=True)
class _Constraints:
    """The sampled linear constraints of every joint, lower <= B x_j <= upper, rows by kind."""

    matrices: tuple[np.ndarray, ...]  # basis rows per kind (position, velocity, acceleration)
    lower: np.ndarray  # N x 3 (per kind; -inf: none)
    upper: np.ndarray  # N x 3

    def slack(self, x: np.ndarray) -> np.ndarray:
        """Every constraint's slack (>= 0 where satisfied), N x (2 * 3 G)."""
        values = [matrix @ x.T for matrix in self.matrices]  # each G x N
        parts = []
        for kind, value in enumerate(values):
            parts += [value - self.lower[:, kind], self.upper[:, kind] - value]
        return np.concatenate(parts, axis=0).T

    def scale_into(self, x: np.ndarray) -> np.ndarray:
        """x with each joint's oscillation (not its offset) scaled down, about the offset, to the
        largest size (at most 1) that meets its constraints."""
        x = x.copy()
        for j in range(x.shape[0]):
            base = x[j].copy()
            base[1:] = 0.0
            at_rest = np.array([matrix @ base for matrix in self.matrices])  # 3 x G
            swing = np.array([matrix @ (x[j] - base) for matrix in self.matrices])  # 3 x G
            room_up = self.upper[j][:, None] - at_rest
            room_down = at_rest - self.lower[j][:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                limits = np.concatenate([np.where(swing > 0, room_up / swing, np.inf).ravel(),
                                         np.where(swing < 0, room_down / -swing, np.inf).ravel()])
            x[j, 1:] *= min(1.0, float(limits.min()))
        return x


def _constraints(robot: Robot, t: np.ndarray, period: float, harmonics: int, velocity: np.ndarray,
                 acceleration: np.ndarray, margin: float, source: str, tightening: float) -> _Constraints:
    """The sampled constraints of the module docstring, tightened by `tightening` (relative);
    ExcitationError if a joint's bounds leave no room."""
    n = robot.ndof
    h = period / len(t)
    top = 2.0 * math.pi / period * harmonics  # w_f H
    lower, upper = np.full((n, 3), -np.inf), np.full((n, 3), np.inf)
    for j, link in enumerate(robot.links):
        if link.limits is not None:
            reach = margin + h * h / 8.0 * acceleration[j]
            low, high = link.limits[0] + reach, link.limits[1] - reach
            if not high > low:
                raise ExcitationError(source, f"link[{j + 1}].limits",
                                      f"the range [{link.limits[0]:g}, {link.limits[1]:g}] is narrower than the "
                                      f"margin {margin:g} on both sides plus {h * h / 8.0 * acceleration[j]:.3g} for "
                                      f"sampling: no feasible trajectory (reduce --position-margin)")
            lower[j, 0], upper[j, 0] = low + tightening, high - tightening
        speed = velocity[j] - h * h / 8.0 * top * acceleration[j]
        if not speed > 0.0:
            raise ExcitationError(source, "--velocity-bound", f"joint {j + 1}: {velocity[j]:g} rad/s leaves no room "
                                  f"with the acceleration bound {acceleration[j]:g} rad/s^2 at {len(t)} samples")
        upper[j, 1] = speed * (1.0 - tightening)
        upper[j, 2] = acceleration[j] * (1.0 - (h * top) ** 2 / 8.0) * (1.0 - tightening)
        lower[j, 1:] = -upper[j, 1:]
    return _Constraints(basis(t, period, harmonics), lower, upper)


class _Condition:
    """log10 kappa_q(W(x)) and its gradient for one robot, period and sample grid (module
    docstring), and the spectral cond(W(x))."""

    def __init__(self, regressor, t: np.ndarray, period: float, harmonics: int, ndof: int):
        self.regressor, self.ndof, self.width = regressor, ndof, 1 + 2 * harmonics
        self.matrices = basis(t, period, harmonics)
        self._cached: tuple[bytes, tuple] | None = None

    def states(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        return tuple(np.ascontiguousarray(matrix @ x.T) for matrix in self.matrices)  # each G x N

    def stacked(self, x: np.ndarray) -> np.ndarray:
        """W(x), (G N) x NBASE."""
        matrix = self.regressor(*self.states(x))
        return matrix.reshape(-1, matrix.shape[-1])

    def condition(self, x: np.ndarray) -> float:
        """cond(W(x)) (inf if W is rank deficient)."""
        sigma = np.linalg.svd(self.stacked(x), compute_uv=False)
        return float(sigma[0] / sigma[-1]) if sigma[-1] > 0.0 else math.inf

    def _spectrum(self, vector: np.ndarray) -> tuple:
        """The samples' regressors Yb_k (G x N x NBASE) and the eigen-decomposition of W'W
        (eigenvalues ascending, to eps lambda_max: ample for cond(W) << 1e8)."""
        key = vector.tobytes()
        if self._cached is None or self._cached[0] != key:
            states = self.states(vector.reshape(self.ndof, self.width))
            blocks = self.regressor(*states)
            stacked = blocks.reshape(-1, blocks.shape[-1])
            eigenvalues, vectors = np.linalg.eigh(stacked.T @ stacked)
            self._cached = (key, (states, blocks, eigenvalues, vectors))
        return self._cached[1]

    def _weights(self, eigenvalues: np.ndarray) -> tuple[float, np.ndarray]:
        """log10 kappa_q and its derivatives c_i by log lambda_i (inf, nan if W is rank deficient)."""
        if not eigenvalues[0] > 0.0:
            return math.inf, np.full_like(eigenvalues, math.nan)
        power = SCHATTEN / 2.0
        logs = np.log(eigenvalues)
        up, down = power * (logs - logs[-1]), power * (logs[0] - logs)  # <= 0: no overflow
        value = (logs[-1] - logs[0] + (np.log(np.exp(up).sum()) + np.log(np.exp(down).sum())) / power) / 2.0
        derivative = (np.exp(up) / np.exp(up).sum() - np.exp(down) / np.exp(down).sum()) / 2.0
        return value / math.log(10.0), derivative / math.log(10.0)

    def value(self, vector: np.ndarray) -> float:
        return self._weights(self._spectrum(vector)[2])[0]

    def gradient(self, vector: np.ndarray) -> np.ndarray:
        """d log10 kappa_q / dx (module docstring)."""
        states, blocks, eigenvalues, vectors = self._spectrum(vector)
        _, c = self._weights(eigenvalues)
        weighted = blocks @ ((vectors * (c / eigenvalues)) @ vectors.T)  # W_k M, G x N x NBASE
        gradient = np.zeros((self.ndof, self.width))
        for matrix, kind in zip(self.matrices, range(3)):
            for j in range(self.ndof):
                ahead, behind = list(states), list(states)
                for sign, moved in ((1.0, ahead), (-1.0, behind)):
                    moved[kind] = states[kind].copy()
                    moved[kind][:, j] += sign * FD_STEP
                partial = (self.regressor(*ahead) - self.regressor(*behind)) / (2.0 * FD_STEP)  # dYb_k / d state
                gradient[j] += 2.0 * (partial * weighted).sum(axis=(1, 2)) @ matrix
        return gradient.ravel()


def regressor_of(robot: Robot, drives: bool):
    """The batched compiled base regressor (q, qd, qdd each K x N) -> K x N x NBASE of `robot`
    (the generated NAME or NAME_drives folder, wamrc.dynamics.generated.find_generated)."""
    from wamrc.dynamics.compiled import CompiledDynamics
    from wamrc.dynamics.generated import find_generated

    return CompiledDynamics.load(find_generated(robot, runtime_parameters=False, drives=drives)).base_regressor


def design(robot: Robot, period: float = DEFAULT_PERIOD, harmonics: int = DEFAULT_HARMONICS,
           velocity: np.ndarray | None = None, acceleration: np.ndarray | None = None,
           margin: float = DEFAULT_MARGIN, seed: int = 0, progress: bool = False,
           iterations: int = MAX_ITERATIONS) -> FourierExcitation:
    """The optimised excitation of `robot` (module docstring); velocity and acceleration bounds
    per joint (default: the file's `velocity`, else DEFAULT_VELOCITY; DEFAULT_ACCELERATION); at
    most `iterations` SLSQP iterations.
    Raises ExcitationError if the bounds leave no feasible, exciting trajectory."""
    n, source = robot.ndof, robot.source.name
    velocity = np.array([link.velocity or DEFAULT_VELOCITY for link in robot.links] if velocity is None
                        else np.broadcast_to(np.asarray(velocity, dtype=float), (n,)))
    acceleration = np.broadcast_to(np.asarray(DEFAULT_ACCELERATION if acceleration is None else acceleration,
                                              dtype=float), (n,)).copy()
    samples = POINTS_PER_CYCLE * harmonics
    t = np.arange(samples) * (period / samples)
    constraints = _constraints(robot, t, period, harmonics, velocity, acceleration, margin, source, TIGHTENING)
    exact = _constraints(robot, t, period, harmonics, velocity, acceleration, margin, source, 0.0)
    drives = bool(drive_kinds(robot))
    objective = _Condition(regressor_of(robot, drives), t, period, harmonics, n)
    rng = np.random.default_rng(seed)
    middle = np.array([0.5 * (link.limits[0] + link.limits[1]) if link.limits else 0.0 for link in robot.links])
    start = constraints.scale_into(np.column_stack([middle, rng.uniform(-1.0, 1.0, (n, 2 * harmonics))]))
    start_condition = objective.condition(start)
    if not math.isfinite(start_condition):
        raise ExcitationError(source, "--velocity-bound", "the bounds leave no trajectory that excites every base "
                                                          "parameter (cond(Yb) is infinite)")
    rows = np.vstack([np.kron(np.eye(n), matrix) for matrix in constraints.matrices])  # (3 G N) x (N (1 + 2H))
    lower = np.concatenate([np.repeat(constraints.lower[:, kind], samples) for kind in range(3)])
    upper = np.concatenate([np.repeat(constraints.upper[:, kind], samples) for kind in range(3)])
    finite_low, finite_high = np.isfinite(lower), np.isfinite(upper)
    matrix = np.vstack([rows[finite_low], -rows[finite_high]])
    offset = np.concatenate([-lower[finite_low], upper[finite_high]])
    bar = progress_bar(iterations, "excite") if progress else None
    result = minimize(objective.value, start.ravel(), jac=objective.gradient, method="SLSQP",
                      constraints=[{"type": "ineq", "fun": lambda v: matrix @ v + offset, "jac": lambda v: matrix}],
                      options={"maxiter": iterations, "ftol": FTOL},
                      callback=(lambda _: bar.update(1)) if bar else None)
    if bar:
        bar.close()
    optimiser = (f"SLSQP on log10 kappa_{SCHATTEN:g}: converged in {result.nit} iterations" if result.success else
                 f"SLSQP on log10 kappa_{SCHATTEN:g}: NOT converged, stopped after {result.nit} iterations "
                 f"({result.message})")
    found = np.array([float(f"{value:.{STORED_DIGITS}g}") for value in result.x]).reshape(n, -1)
    found = exact.scale_into(found)
    condition = objective.condition(found)
    if not condition < start_condition:  # SLSQP failed outright: keep the random start
        found, condition = start, start_condition
    return FourierExcitation(robot.name, float(period), tuple(found[:, 0].tolist()),
                             tuple(tuple(row) for row in found[:, 1:1 + harmonics].tolist()),
                             tuple(tuple(row) for row in found[:, 1 + harmonics:].tolist()), seed,
                             int(objective.stacked(found).shape[1]), drives, samples, condition, start_condition,
                             float(margin), tuple(velocity.tolist()), tuple(acceleration.tolist()), optimiser)


def violations(excitation: FourierExcitation, robot: Robot, samples: int) -> np.ndarray:
    """The largest violation per joint of (position with margin, velocity, acceleration) on
    `samples` points of one period (<= 0: none), N x 3."""
    t = np.arange(samples) * (excitation.period / samples)
    q, qd, qdd = excitation(t)
    result = np.zeros((excitation.ndof, 3))
    for j, link in enumerate(robot.links):
        if link.limits is not None:
            result[j, 0] = max(link.limits[0] + excitation.position_margin - q[:, j].min(),
                               q[:, j].max() - link.limits[1] + excitation.position_margin)
        else:
            result[j, 0] = -math.inf
        for kind, (signal, bound) in enumerate(((qd, excitation.velocity_bound), (qdd, excitation.acceleration_bound))):
            result[j, kind + 1] = np.abs(signal[:, j]).max() - bound[j] if bound else -math.inf
    return result


def load_excitation(path: str | Path) -> FourierExcitation:
    """Read EXC.toml (module docstring): a regular file of at most MAX_FILE_BYTES (gen.files);
    ExcitationError naming the field."""
    path = Path(path)
    try:
        data = tomllib.loads(read_text(path, MAX_FILE_BYTES))
    except UnreadableFile as error:
        raise ExcitationError(path, "file", error.reason) from None
    except RecursionError:
        raise ExcitationError(path, "file", "not valid TOML (arrays or tables nested too deeply)") from None
    except ValueError as error:  # tomllib.TOMLDecodeError, or an integer of over 4300 digits
        raise ExcitationError(path, "file", f"not valid TOML ({error})") from None
    unknown = sorted(set(data) - FIELDS)
    if unknown:
        raise ExcitationError(path, shown(unknown[0]), f"unknown field (expected one of {sorted(FIELDS)})")

    def number(key: str, value) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                (isinstance(value, float) and not math.isfinite(value)) or abs(value) > MAX_MAGNITUDE:
            raise ExcitationError(path, key, f"must be a finite number of magnitude at most {MAX_MAGNITUDE:g}, "
                                             f"got {shown(value)}")
        return float(value)

    def numbers(key: str, value, length: int | None = None) -> tuple[float, ...]:
        if not isinstance(value, list) or (length is not None and len(value) != length):
            raise ExcitationError(path, key, f"must be a list of {length if length is not None else 'some'} numbers, "
                                             f"got {shown(value)}")
        return tuple(number(key, item) for item in value)

    def integer(key: str, value, maximum: float = MAX_MAGNITUDE) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= maximum:
            raise ExcitationError(path, key, f"must be an integer from 0 to {maximum:g}, got {shown(value)}")
        return value

    for key in ("robot", "period", "harmonics", "joint"):
        if key not in data:
            raise ExcitationError(path, key, "missing")
    if not isinstance(data["robot"], str) or not data["robot"]:
        raise ExcitationError(path, "robot", f"must be a robot name, got {shown(data['robot'])}")
    period = number("period", data["period"])
    if not period > 0.0:
        raise ExcitationError(path, "period", f"must be positive, got {period!r}")
    harmonics = integer("harmonics", data["harmonics"], MAX_HARMONICS)
    if harmonics < 1:
        raise ExcitationError(path, "harmonics", f"must be an integer >= 1, got {harmonics!r}")
    joints = data["joint"]
    if not isinstance(joints, list) or not joints or not all(isinstance(row, dict) for row in joints):
        raise ExcitationError(path, "joint", "must be an array of tables [[joint]]")
    if len(joints) > MAX_JOINTS:
        raise ExcitationError(path, "joint", f"{len(joints)} joints, more than {MAX_JOINTS}")
    offset, a, b = [], [], []
    for i, row in enumerate(joints):
        where = f"joint[{i + 1}]"
        extra = sorted(set(row) - {"offset", "a", "b"})
        if extra:
            raise ExcitationError(path, f"{where}.{shown(extra[0])}", "unknown field (expected offset, a, b)")
        for key in ("offset", "a", "b"):
            if key not in row:
                raise ExcitationError(path, f"{where}.{key}", "missing")
        offset.append(number(f"{where}.offset", row["offset"]))
        a.append(numbers(f"{where}.a", row["a"], harmonics))
        b.append(numbers(f"{where}.b", row["b"], harmonics))
    n = len(joints)
    drives = data.get("drives", False)
    if not isinstance(drives, bool):
        raise ExcitationError(path, "drives", f"must be true or false, got {shown(drives)}")
    optional = {key: number(key, data[key]) if key in data else math.nan
                for key in ("condition_number", "start_condition_number")}
    return FourierExcitation(
        data["robot"], period, tuple(offset), tuple(a), tuple(b), integer("seed", data.get("seed", 0)),
        integer("base_parameters", data.get("base_parameters", 0)), drives, integer("samples", data.get("samples", 0)),
        optional["condition_number"], optional["start_condition_number"],
        number("position_margin", data.get("position_margin", DEFAULT_MARGIN)),
        numbers("velocity_bound", data["velocity_bound"], n) if "velocity_bound" in data else (),
        numbers("acceleration_bound", data["acceleration_bound"], n) if "acceleration_bound" in data else ())


def _positive(kind: type):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not value > 0 or not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return value

    return parse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="wam7", help="a shipped robot or a robot-file path (default %(default)s)")
    parser.add_argument("--period", type=_positive(float), default=DEFAULT_PERIOD,
                        help="period of the series [s] (default %(default)g)")
    parser.add_argument("--harmonics", type=_positive(int), default=DEFAULT_HARMONICS,
                        help="harmonics H per joint (default %(default)d)")
    parser.add_argument("--velocity-bound", type=per_joint_numbers(positive=True), default=None, metavar="V",
                        help=f"|q'| bound [rad/s], one or one per joint (default: the robot file's velocity, else "
                             f"{DEFAULT_VELOCITY:g})")
    parser.add_argument("--acceleration-bound", type=per_joint_numbers(positive=True), default=None, metavar="A",
                        help=f"|q''| bound [rad/s^2], one or one per joint (default {DEFAULT_ACCELERATION:g})")
    parser.add_argument("--position-margin", type=float, default=DEFAULT_MARGIN, metavar="RAD",
                        help="distance kept from the position limits [rad] (default %(default)g)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random start (default %(default)d)")
    parser.add_argument("--out", type=Path, required=True, help="the EXC.toml to write")


def main(args: argparse.Namespace) -> int:
    check_output_file("excite", args.out)
    if not args.period <= MAX_PERIOD:
        raise input_error("excite", f"--period: at most {MAX_PERIOD:g} s, got {args.period:g}")
    if not 0 <= args.seed < 2 ** 64:
        raise input_error("excite", f"--seed: must be an integer from 0 to 2^64 - 1, got {args.seed}")
    try:
        robot = load_robot(args.robot)
    except RobotFileError as error:
        raise input_error("excite", str(error)) from None
    entries = 3 * POINTS_PER_CYCLE * args.harmonics * robot.ndof ** 2 * (1 + 2 * args.harmonics)
    if entries > MAX_CONSTRAINT_ENTRIES:
        raise input_error("excite", f"--harmonics: {args.harmonics} harmonics of {robot.ndof} joints make a constraint "
                                    f"matrix of {entries:.3g} entries, more than {MAX_CONSTRAINT_ENTRIES:.0e} (~160 MB)")
    bounds = {name: None if getattr(args, name) is None else per_joint("excite", flag, getattr(args, name), robot.ndof)
              for name, flag in (("velocity_bound", "--velocity-bound"), ("acceleration_bound", "--acceleration-bound"))}
    if not (math.isfinite(args.position_margin) and args.position_margin >= 0.0):
        raise input_error("excite", f"--position-margin: must be a finite number >= 0, got {args.position_margin!r}")
    start = time.perf_counter()
    try:
        excitation = design(robot, args.period, args.harmonics, bounds["velocity_bound"],
                            bounds["acceleration_bound"], args.position_margin, args.seed, progress=True)
    except ExcitationError as error:
        raise input_error("excite", str(error)) from None
    elapsed = time.perf_counter() - start
    command = (f"python -m wamrc excite --robot {args.robot} --period {args.period:g} --harmonics {args.harmonics} "
               f"--seed {args.seed}")
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(args.out, excitation.to_toml(command))
    except OSError as error:
        raise input_error("excite", f"{args.out}: --out: {error.strerror or error}") from None
    print(f"cond(Yb): {excitation.condition_number:.6g} optimised, {excitation.start_condition_number:.6g} at the "
          f"random start ({excitation.base_parameters} base parameters, {excitation.samples} samples per period)")
    print(excitation.optimiser)
    print(f"designed in {elapsed:.1f} s; wrote {args.out}")
    return 0
