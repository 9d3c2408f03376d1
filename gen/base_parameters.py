"""Base parameters: the identifiable combinations of a robot's parameters.

tau = Y(q, qd, qdd) pi is linear in the parameters pi (gen.drives.parameter_names: 10 standard
parameters per link, then the drive parameters), but Y has dependent columns, so only
combinations of pi can be identified from measured torques. The base parameters
beta = K pi (NBASE of them, K exact where the rules give it) are a minimal set:
tau = Yb(q, qd, qdd) beta for every pi, and Yb has full column rank NBASE = rank Y.

K is found in two steps (Khalil and Dombre, 2002; Gautier, 1991):

1. Khalil's grouping rules, exact (gen.recursive.base_parameters, the rules the emitter applies
   to every model): the parameters of link j that joint j's motion leaves invariant join link
   j-1's, and the first joint's rotor inertia joins link 1's I_zz (gen.recursive.with_rotor_inertia).
   Each grouped parameter is a linear combination of pi whose coefficients are products of the
   robot file's DH constants, computed in floating point as the emitted code computes them.
2. Numerically, in the style of Gautier: the regressor of the grouped parameters, evaluated at
   random states (seeded) and stacked, is scanned column by column in parameter order (link 1
   to N; m, h, I per link; then the drive parameters); a column is kept if it is not in the span
   of the columns kept before it. A dropped column is either zero (a parameter that no torque
   depends on, e.g. link 1's I_xx) or, for a few geometries the rules do not cover, a
   combination of kept ones; its coefficients are then found by least squares and rounded to
   ROUNDED_DIGITS significant digits (the base parameters it joins are flagged
   `rule == "numerical"`; none of the shipped robots has one).

Every decision of step 2 has a wide gap (relative residual below DEPENDENT or above
INDEPENDENT), so the result does not depend on the last bits of the arithmetic; the regressor is
evaluated with gravity of 9.81 m/s^2 along the file's direction (a dependency holds for the
gravity and the inertial part of a column alike, so the magnitude does not change it, and a
gravity given in other units does not swamp the other columns). A residual between the two,
which only a geometry spanning many orders of magnitude gives, is decided at their geometric
mean and reported as a warning.
Sources: W. Khalil and E. Dombre, "Modeling, Identification and Control of Robots", 2002;
M. Gautier, "Numerical calculation of the base inertial parameters of robots", J. Robotic
Systems 8(4), 1991.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Sequence

import casadi as ca
import numpy as np

from gen import recursive
from gen.drives import Drives, drive_kinds, parameter_names
from gen.recursive import Inertia
from gen.robot import Robot, RobotFileWarning

FIELDS = ("m", "hx", "hy", "hz", "xx", "xy", "xz", "yy", "yz", "zz")
"""The entries of a gen.recursive.Inertia in the order the base parameters are scanned."""
DEPENDENT = 1e-10  # relative residual of a column in the span of the kept ones
INDEPENDENT = 1e-6  # relative residual of a column that adds a dimension
ROUNDED_DIGITS = 12
SHOWN_DIGITS = 15  # of a coefficient in `expressions` (`terms` and `matrix` hold it exactly)
STATES_PER_COLUMN = 2  # stacked rows per candidate column, at least
SEED = 0
EARTH_GRAVITY = 9.81  # m/s^2, the magnitude the rank is decided at


@dataclass(frozen=True)
class BaseParameters:
    """beta = matrix @ pi: row b holds the coefficients of base parameter b over `names` (the
    model's parameters); `rules[b]` is "grouping" (exact) or "numerical" (step 2).
    `locations[b]` places beta_b in the model (gen.base_parameters.base_regressor); `warnings`
    name the columns whose rank decision was not clear-cut (geometry spanning too many orders
    of magnitude: the base regressor may then lose exactness or full rank)."""

    names: tuple[str, ...]
    matrix: np.ndarray
    rules: tuple[str, ...]
    locations: tuple[tuple[str, int, str], ...]
    warnings: tuple[RobotFileWarning, ...] = ()

    @property
    def count(self) -> int:
        """NBASE, the number of base parameters (the rank of the regressor)."""
        return self.matrix.shape[0]

    def values(self, pi: Sequence[float]) -> np.ndarray:
        """beta = K pi for a parameter vector pi (gen.drives.parameter_names order)."""
        return self.matrix @ np.asarray(pi, dtype=float)

    def expressions(self) -> list[str]:
        """Each base parameter as a readable linear combination, e.g.
        `link2.Ixx - link2.Izz + 0.304525 link3.m + 0.09 link3.mcx - 1.1 link3.mcy` (coefficients
        to SHOWN_DIGITS significant digits)."""
        return [_expression(self.names, row) for row in self.matrix]

    def terms(self) -> list[dict[str, float]]:
        """Each base parameter's non-zero coefficients by parameter name."""
        return [{self.names[k]: float(row[k]) for k in np.flatnonzero(row)} for row in self.matrix]


def _expression(names: Sequence[str], row: np.ndarray) -> str:
    """`row` over `names` as text, coefficients to SHOWN_DIGITS significant digits."""
    text = ""
    for k in np.flatnonzero(row):
        coefficient = float(row[k])
        magnitude = "" if abs(coefficient) == 1.0 else f"{abs(coefficient):.{SHOWN_DIGITS}g} "
        sign = ("-" if coefficient < 0 else "") if not text else (" - " if coefficient < 0 else " + ")
        text += sign + magnitude + names[k]
    return text


@dataclass(frozen=True)
class _Candidate:
    """One grouped parameter: where it sits (("body", j, field), ("rotor", j, ""), ...) and its
    coefficients over the model's parameters."""

    location: tuple[str, int, str]
    form: np.ndarray


def base_parameters(robot: Robot, drives: bool = False) -> BaseParameters:
    """The base parameters of `robot` (with the drive parameters if `drives`); see the module
    docstring. Cached per robot file and variant."""
    return _base_parameters(robot, drives, str(robot.source))


@lru_cache(maxsize=32)
def _base_parameters(robot: Robot, drives: bool, source: str) -> BaseParameters:
    """(`source` is part of the key: Robots compare equal without it, and the warnings name it.)"""
    candidates = _candidates(robot, drives)
    stacked = _stacked_regressor(robot, drives, candidates)
    kept, combinations, unclear = _independent_columns(stacked)
    warnings = tuple(RobotFileWarning(str(robot.source), _field(robot, candidates[column].location),
                                      f"the base parameters' rank is not clear-cut here (relative residual "
                                      f"{residual:.1e}): lengths or inertias spanning too many orders of magnitude; "
                                      f"the base regressor may not be exact") for column, residual in unclear)
    rows, rules = [], []
    for k, column in enumerate(kept):
        form = candidates[column].form.copy()
        rule = "grouping"
        for dropped, coefficients in combinations.items():
            if coefficients.get(column, 0.0) != 0.0:
                form = form + coefficients[column] * candidates[dropped].form
                rule = "numerical"
        rows.append(form)
        rules.append(rule)
    names = parameter_names(robot, drives)
    matrix = np.array(rows, dtype=float).reshape(len(rows), len(names))
    matrix.flags.writeable = False  # shared by the cache
    return BaseParameters(names, matrix, tuple(rules), tuple(candidates[column].location for column in kept), warnings)


def _field(robot: Robot, location: tuple[str, int, str]) -> str:
    """The robot-file field of a grouped parameter's link (`link[3].mass`, `link[3].rotor_inertia`)."""
    kind, j, name = location
    field_name = {"m": "mass", "hx": "com", "hy": "com", "hz": "com"}.get(name, "inertia") if kind == "body" else kind
    return f"link[{j + 1}].{field_name}"


def _candidates(robot: Robot, drives: bool) -> list[_Candidate]:
    """The non-zero grouped parameters (step 1), in scan order."""
    names = parameter_names(robot, drives)
    unit = np.eye(len(names))
    forms = [unit[k] for k in range(len(names))]
    joints, offsets = recursive.chain(robot)
    bodies = recursive.base_parameters(joints, offsets, recursive.link_inertias(robot, forms))
    model_drives = Drives.of(robot, forms) if drives else None
    rotor = model_drives.rotor_inertia if model_drives else None
    if rotor is not None:
        bodies, rotor = recursive.with_rotor_inertia(joints, bodies, rotor)
    candidates = []
    for j, body in enumerate(bodies):
        for name, value in zip(FIELDS, _entries(body)):
            if _nonzero(value):
                candidates.append(_Candidate(("body", j, name), np.asarray(value, dtype=float)))
    if model_drives is not None:
        for kind, values in (("rotor_inertia", rotor), ("viscous", model_drives.viscous),
                             ("coulomb", model_drives.coulomb)):
            for j, value in enumerate(values or ()):
                if _nonzero(value):
                    candidates.append(_Candidate((kind, j, ""), np.asarray(value, dtype=float)))
    return candidates


def _entries(body: Inertia) -> tuple[Any, ...]:
    return (body.m, *body.h, body.xx, body.xy, body.xz, body.yy, body.yz, body.zz)


def _nonzero(value: Any) -> bool:
    return bool(np.any(np.asarray(value) != 0.0))


def placed_parameters(robot: Robot, drives: bool, locations: Sequence[tuple[str, int, str]],
                      values: Sequence[Any]) -> tuple[list[Inertia], Drives | None]:
    """The grouped bodies (internal frames) and drive terms holding `values` at `locations`,
    zero elsewhere: the model of the grouped (or base) parameters."""
    n = robot.ndof
    entries = [[0.0] * len(FIELDS) for _ in range(n)]
    drive_values = {kind: [0.0] * n for kind in ("rotor_inertia", "viscous", "coulomb")}
    for (kind, j, name), value in zip(locations, values):
        if kind == "body":
            entries[j][FIELDS.index(name)] = value
        else:
            drive_values[kind][j] = value
    bodies = [Inertia(e[0], (e[1], e[2], e[3]), *e[4:]) for e in entries]
    if not drives:
        return bodies, None
    kinds = drive_kinds(robot)
    model_drives = Drives(*(tuple(drive_values[kind]) if kind in kinds else None
                            for kind in ("rotor_inertia", "viscous", "coulomb")), robot.coulomb_width)
    return bodies, model_drives


def grouped_torque(robot: Robot, bodies: Sequence[Inertia], model_drives: Drives | None,
                   q: ca.SX, qd: ca.SX, qdd: ca.SX, gravity: Sequence[float] | None = None) -> ca.SX:
    """tau (+ tau_f with the drives) of grouped bodies already in the internal frames, with the
    robot's gravity or `gravity`."""
    n = robot.ndof
    joints, _ = recursive.chain(robot)
    states = recursive.joint_states(robot, joints, [q[k] for k in range(n)])
    qd_list, qdd_list = [qd[k] for k in range(n)], [qdd[k] for k in range(n)]
    rotor = model_drives.rotor_inertia if model_drives else None
    gravity = tuple(float(g) for g in (robot.gravity if gravity is None else gravity))
    tau = recursive.inverse_dynamics(states, bodies, qd_list, qdd_list, gravity, rotor)
    if model_drives is not None and model_drives.has_friction:
        tau = [t + f for t, f in zip(tau, model_drives.friction(qd_list, ca.tanh))]
    return ca.vertcat(*tau)


def base_regressor(robot: Robot, drives: bool, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """Yb(q, qd, qdd) (N x NBASE, SX): tau = Yb beta, the regressor of the base parameters."""
    base = base_parameters(robot, drives)
    beta = ca.SX.sym("beta", base.count)
    bodies, model_drives = placed_parameters(robot, drives, base.locations, [beta[k] for k in range(base.count)])
    return ca.jacobian(grouped_torque(robot, bodies, model_drives, q, qd, qdd), beta)


def _stacked_regressor(robot: Robot, drives: bool, candidates: Sequence[_Candidate]) -> np.ndarray:
    """The regressor of the candidates at seeded random states (q within the joint limits),
    stacked: (states * N) x candidates."""
    n = robot.ndof
    q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
    g = ca.SX.sym("g", len(candidates))
    bodies, model_drives = placed_parameters(robot, drives, [c.location for c in candidates],
                                             [g[k] for k in range(len(candidates))])
    magnitude = float(np.linalg.norm(robot.gravity))
    gravity = np.array(robot.gravity, dtype=float) * (EARTH_GRAVITY / magnitude if magnitude > 0.0 else 0.0)
    torque = grouped_torque(robot, bodies, model_drives, q, qd, qdd, gravity)
    regressor = ca.Function("regressor", [q, qd, qdd], [ca.jacobian(torque, g)])
    states = max(10, STATES_PER_COLUMN * len(candidates) // n + 1)
    rng = np.random.default_rng(SEED)
    low = np.array([link.limits[0] if link.limits else -np.pi for link in robot.links])
    high = np.array([link.limits[1] if link.limits else np.pi for link in robot.links])
    arguments = (rng.uniform(low, high, (states, n)).T, rng.uniform(-2.0, 2.0, (states, n)).T,
                 rng.uniform(-5.0, 5.0, (states, n)).T)
    values = np.array(regressor.map(states)(*arguments))  # N x (states * candidates), state-major blocks
    return values.reshape(n, states, len(candidates)).transpose(1, 0, 2).reshape(states * n, len(candidates))


def _independent_columns(stacked: np.ndarray) -> tuple[list[int], dict[int, dict[int, float]], list[tuple[int, float]]]:
    """The columns kept (in order); for each dropped non-zero column its non-zero coefficients by
    kept column (zero columns are dropped with none); and the columns whose relative residual
    fell between DEPENDENT and INDEPENDENT, with it (decided at their geometric mean)."""
    norms = np.linalg.norm(stacked, axis=0)
    largest = norms.max() if norms.size else 0.0
    kept: list[int] = []
    combinations: dict[int, dict[int, float]] = {}
    unclear: list[tuple[int, float]] = []
    basis = np.zeros((stacked.shape[0], 0))
    for column in range(stacked.shape[1]):
        if norms[column] <= DEPENDENT * largest:
            continue
        vector = stacked[:, column] / norms[column]
        residual = vector - basis @ (basis.T @ vector)
        residual = residual - basis @ (basis.T @ residual)  # reorthogonalised
        size = np.linalg.norm(residual)
        if DEPENDENT < size < INDEPENDENT:
            unclear.append((column, float(size)))
        if size >= np.sqrt(DEPENDENT * INDEPENDENT):
            kept.append(column)
            basis = np.column_stack([basis, residual / size])
        else:
            coefficients, *_ = np.linalg.lstsq(stacked[:, kept], stacked[:, column], rcond=None)
            relative = coefficients * norms[kept] / norms[column]  # of the normalised columns
            combinations[column] = {kept_column: _rounded(c) for kept_column, c, r in zip(kept, coefficients, relative)
                                    if abs(r) >= 10.0 ** -ROUNDED_DIGITS}
    return kept, combinations, unclear


def _rounded(value: float) -> float:
    """`value` to ROUNDED_DIGITS significant digits."""
    return float(f"{value:.{ROUNDED_DIGITS}g}")
