"""The symbolic model: M(q), V(q, qd), G(q), tau and the model terms a controller and an
identification need, as CasADi Functions (the model interface everyone codes against; see
gen.recursive for the algorithms and gen.trace for the reference).

`functions`, by quantity (inputs -> output):
- "mass_matrix" (q) -> M, "coriolis" (q, qd) -> V (gravity excluded), "gravity" (q) -> G,
  "bias" (q, qd) -> V + G (Pinocchio's nonLinearEffects, one pass sharing the kinematics),
  "inverse_dynamics" (q, qd, qdd) -> tau = M qdd + V + G: the thesis' quantities (eqs. 18-22),
  from either derivation;
- "coriolis_matrix" (q, qd) -> C, the Christoffel form (C qd = V, dM/dt = C + C^T);
- "regressor" (q, qd, qdd) -> Y, N x NPARAMS: tau (+ tau_f) = Y pi for every parameter vector pi
  (gen.drives.parameter_names order), exact: the Jacobian of tau in pi;
- "base_regressor" (q, qd, qdd) -> Yb, N x NBASE: tau (+ tau_f) = Yb beta, beta = K pi the base
  parameters (gen.base_parameters);
- "friction" (qd) -> tau_f (only with the drives, when the file gives viscous or Coulomb
  friction; gen.drives);
- "forward_dynamics" (q, qd, tau) -> qdd = M^-1 (tau - V - G) and "mass_matrix_inverse" (q) ->
  Minv, from M = L^T D L (gen.forward_dynamics);
- "inverse_dynamics_derivatives" (q, qd, qdd) -> tau, dtau_dq, dtau_dqd and
  "forward_dynamics_derivatives" (q, qd, tau) -> qdd, dqdd_dq, dqdd_dqd, Minv (= dqdd_dtau),
  the values with their exact derivatives (gen.derivatives);
- "link_poses" (q) -> T_links, the N link frames' 4x4 poses stacked (4N x 4); "tool_pose" (q) ->
  T; "tool_jacobian" (q) -> T, J (6 x N geometric Jacobian, base-frame axes);
  "tool_jacobian_local" (q) -> T, J (tool-frame axes); "tool_jacobian_dot_qd" (q, qd) ->
  Jdot_qd (gen.frames; the tool is the robot file's [tool], the last link frame without one).
Everything after the thesis' four quantities comes with the recursive derivation only. The
forward dynamics' three functions need M(q) non-singular (see below).

With numeric parameters the robot file's data are baked in as constants; with
`runtime_parameters=True` the functions that depend on them take the parameter vector p
(gen.drives.parameter_names order) as their last input. With `drives=True` the robot file's
rotor inertia and friction enter (gen.drives). `derivation="trace"` derives the thesis'
quantities from the literal U_ij trace formulas of eqs. 17-22 (gen.trace) instead.

Building the model also checks M(q) of the robot file's parameters at a few sampled
configurations: an idealised robot may have a joint that moves no mass or inertia (M singular).
Inverse dynamics (tau, M, V, G) is still exact; forward dynamics (M^-1) is not defined, so the
model warns, naming the joint, and leaves out the functions that need M^-1 (FORWARD_DYNAMICS).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from gen import base_frame, derivatives, forward_dynamics, frames, recursive, trace
from gen.base_parameters import BaseParameters, base_parameters, base_regressor, grouped_torque
from gen.drives import Drives, drive_kinds, parameter_names, parameter_values
from gen.robot import DRIVE_FIELDS, PARAMETERS_PER_LINK, Robot, RobotFileError, RobotFileWarning, raise_if_strict
from gen.kinematics import Kinematics
from gen.symbolic import CASADI

QUANTITIES = ("mass_matrix", "coriolis", "gravity", "bias", "inverse_dynamics")
"""The thesis' quantities, which every derivation gives."""
TERMS = ("coriolis_matrix", "regressor", "base_regressor", "friction")
"""The further model terms of the recursive derivation (friction: with the drives only)."""
FORWARD_DYNAMICS = ("forward_dynamics", "mass_matrix_inverse", "forward_dynamics_derivatives")
"""The functions that need M^-1: left out of a model whose M is singular."""
DERIVATIVES = ("inverse_dynamics_derivatives", "forward_dynamics_derivatives")
KINEMATICS = ("link_poses", "tool_pose", "tool_jacobian", "tool_jacobian_local", "tool_jacobian_dot_qd")
"""Frame kinematics: functions of q (and qd) only, which never take p."""
EXTENSIONS = ("forward_dynamics", "mass_matrix_inverse", *DERIVATIVES, *KINEMATICS)
"""The forward dynamics, the derivatives and the kinematics of the recursive derivation, in
emission order after TERMS."""
DERIVATIONS = ("recursive", "trace")
SAMPLED_CONFIGURATIONS = 3  # seeded, inside the joint limits (or [-pi, pi])
SINGULAR_TOLERANCE = 1e-12  # an eigenvalue of M at most this times the largest counts as zero
OUTPUT_NAMES = {"mass_matrix": "M", "coriolis": "V", "gravity": "G", "bias": "bias", "inverse_dynamics": "tau",
                "coriolis_matrix": "C", "regressor": "Y", "base_regressor": "Yb", "friction": "tau_f",
                "forward_dynamics": "qdd", "mass_matrix_inverse": "Minv",
                "inverse_dynamics_derivatives": ("tau", "dtau_dq", "dtau_dqd"),
                "forward_dynamics_derivatives": ("qdd", "dqdd_dq", "dqdd_dqd", "Minv"),
                "link_poses": "T_links", "tool_pose": "T", "tool_jacobian": ("T", "J"),
                "tool_jacobian_local": ("T", "J"), "tool_jacobian_dot_qd": "Jdot_qd"}
"""The output (or outputs, a tuple) of each quantity's Function."""
INPUT_NAMES = {"mass_matrix": ("q",), "coriolis": ("q", "qd"), "gravity": ("q",), "bias": ("q", "qd"),
               "inverse_dynamics": ("q", "qd", "qdd"), "coriolis_matrix": ("q", "qd"),
               "regressor": ("q", "qd", "qdd"), "base_regressor": ("q", "qd", "qdd"), "friction": ("qd",),
               "forward_dynamics": ("q", "qd", "tau"), "mass_matrix_inverse": ("q",),
               "inverse_dynamics_derivatives": ("q", "qd", "qdd"), "forward_dynamics_derivatives": ("q", "qd", "tau"),
               "link_poses": ("q",), "tool_pose": ("q",), "tool_jacobian": ("q",), "tool_jacobian_local": ("q",),
               "tool_jacobian_dot_qd": ("q", "qd")}
PARAMETER_FREE = frozenset({"regressor", "base_regressor", *KINEMATICS})
"""Functions that never take p: the regressors' outputs multiply the parameters, the
kinematics do not depend on them."""
MATRIX_OUTPUTS = frozenset({"M", "C", "Y", "Yb", "Minv", "dtau_dq", "dtau_dqd", "dqdd_dq", "dqdd_dqd", "T_links",
                            "T", "J"})
"""Outputs that are matrices whatever their size (M is 1 x 1 at one DOF); the others with one
column are vectors."""
STACKED_TRANSFORMS = frozenset({"T_links"})
"""Outputs that stack N 4x4 transforms (4N x 4): arrays of shape [N, 4, 4] in C and Python."""


@dataclass(frozen=True)
class SymbolicModel:
    """The Functions of one robot and variant (see the module docstring), by quantity, in the
    order they are emitted."""

    robot: Robot
    runtime_parameters: bool
    functions: dict[str, ca.Function]
    warnings: tuple[RobotFileWarning, ...] = field(default=(), compare=False)  # the robot's, then M's
    drives: bool = False
    derivation: str = "recursive"
    factors: dict[str, ca.Function] = field(default_factory=dict, compare=False)
    """The base-frame factors of the terms a large chain's C computes in a loop (gen.base_frame):
    by quantity, a Function of the same inputs named NAME_QUANTITY_factors."""

    @property
    def name(self) -> str:
        """The emitted name (see `model_name`)."""
        return model_name(self.robot, self.runtime_parameters, self.drives, self.derivation)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The parameters: Y's columns, and p of the run-time-parameter variant."""
        return parameter_names(self.robot, self.drives)

    @property
    def parameter_values(self) -> list[float]:
        """The robot file's values of `parameter_names`."""
        return parameter_values(self.robot, self.drives)

    @property
    def base(self) -> BaseParameters | None:
        """The base parameters of the base regressor (None without one)."""
        return base_parameters(self.robot, self.drives) if "base_regressor" in self.functions else None


def model_name(robot: Robot, runtime_parameters: bool, drives: bool = False, derivation: str = "recursive") -> str:
    """The robot's name, with `_trace` for the trace derivation, `_drives` with the drive model and
    `_params` for the run-time-parameter variant: the generated folder, the C prefix and the
    prefix of every Function name."""
    return (robot.name + ("_trace" if derivation == "trace" else "") + ("_drives" if drives else "")
            + ("_params" if runtime_parameters else ""))


def build_model(robot: Robot, runtime_parameters: bool = False, strict: bool = False, drives: bool = False,
                derivation: str = "recursive", extensions: bool = True) -> SymbolicModel:
    """Derive the Functions (module docstring): by default with the recursive algorithms of
    gen.recursive (Newton-Euler for V and tau, composite-rigid-body for M, composite moments for
    G, the O(N^2) Christoffel algorithm for C), CSE'd; the quantities are those of thesis eqs.
    20-22 and 1. The model's warnings are the robot's plus those of `singular_mass_matrix` and of
    the base parameters' rank decisions; `strict` raises the first as a RobotFileError. Raises
    RobotFileError if `drives` is asked of a file that gives no drive data. `extensions=False`
    leaves out EXTENSIONS (the forward dynamics, the derivatives and the kinematics)."""
    if derivation not in DERIVATIONS:
        raise ValueError(f"derivation: unknown value {derivation!r} (expected one of {list(DERIVATIONS)})")
    if drives and not drive_kinds(robot):
        raise RobotFileError(robot.source, "link", f"the drive model (--drives) needs {', '.join(DRIVE_FIELDS[:-1])} "
                                                   f"or {DRIVE_FIELDS[-1]} on some link; the file gives none")
    n = robot.ndof
    q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
    values = parameter_values(robot, drives)
    p_sym = ca.SX.sym("p", len(values))
    symbols = [p_sym[k] for k in range(p_sym.numel())]
    p = symbols if runtime_parameters else values
    if derivation == "trace":
        outputs = _trace_quantities(robot, p, drives, q, qd, qdd)
    else:
        outputs = _recursive_quantities(robot, p, drives, q, qd, qdd)
        outputs["regressor"] = ca.jacobian(_torque(robot, symbols, drives, q, qd, qdd), p_sym)
        outputs["base_regressor"] = base_regressor(robot, drives, q, qd, qdd)
    model_drives = Drives.of(robot, p) if drives else None
    if model_drives is not None and model_drives.has_friction:
        outputs["friction"] = ca.vertcat(*model_drives.friction([qd[k] for k in range(n)], ca.tanh))
    symbols = {"q": q, "qd": qd, "qdd": qdd, "tau": ca.SX.sym("tau", n), "p": p_sym}
    prefix = model_name(robot, runtime_parameters, drives, derivation)
    functions = {quantity: _function(prefix, quantity, outputs[quantity], symbols, runtime_parameters)
                 for quantity in (*QUANTITIES, *TERMS) if quantity in outputs}
    factors = {}
    if derivation == "recursive":
        parameter_symbols = [p_sym[k] for k in range(p_sym.numel())]
        for quantity, expressions in _base_frame_factors(robot, p, parameter_symbols, drives, q, qd, qdd).items():
            names = _input_names(quantity, runtime_parameters)
            factors[quantity] = ca.Function(f"{prefix}_{quantity}_factors", [symbols[name] for name in names],
                                            _cse_together(list(expressions.values())), list(names), list(expressions))
    parameters = [values] if runtime_parameters else []
    singular = singular_mass_matrix(robot, lambda q: functions["mass_matrix"](q, *parameters))
    warnings = robot.warnings + singular
    if "base_regressor" in functions:
        warnings += base_parameters(robot, drives).warnings
    raise_if_strict(warnings, strict)
    if derivation == "recursive" and extensions:
        expressions = _extensions(robot, p, drives, symbols, forward=not singular)
        functions.update((quantity, _function(prefix, quantity, expressions[quantity], symbols, runtime_parameters))
                         for quantity in EXTENSIONS if quantity in expressions)
    return SymbolicModel(robot, runtime_parameters, functions, warnings, drives, derivation, factors)


def _input_names(quantity: str, runtime_parameters: bool) -> tuple[str, ...]:
    """The inputs of the Function of `quantity`: INPUT_NAMES[quantity] (and p)."""
    return INPUT_NAMES[quantity] + (("p",) if runtime_parameters and quantity not in PARAMETER_FREE else ())


def _function(prefix: str, quantity: str, outputs: ca.SX | tuple[ca.SX, ...], symbols: dict[str, ca.SX],
              runtime_parameters: bool) -> ca.Function:
    """The Function PREFIX_QUANTITY of `outputs` (one expression, or one per name of
    OUTPUT_NAMES[quantity], CSE'd together), inputs INPUT_NAMES[quantity] (and p)."""
    names = _input_names(quantity, runtime_parameters)
    output_names = OUTPUT_NAMES[quantity] if isinstance(OUTPUT_NAMES[quantity], tuple) else (OUTPUT_NAMES[quantity],)
    expressions = outputs if isinstance(outputs, tuple) else (outputs,)
    return ca.Function(f"{prefix}_{quantity}", [symbols[name] for name in names], _cse_together(expressions), list(names),
                       list(output_names))


def _extensions(robot: Robot, p: list[Any], drives: bool, symbols: dict[str, ca.SX],
                forward: bool) -> dict[str, ca.SX | tuple[ca.SX, ...]]:
    """The expressions of EXTENSIONS (without FORWARD_DYNAMICS unless `forward`): the forward
    dynamics from M = L^T D L and the bias V + G (gen.forward_dynamics), the derivatives
    (gen.derivatives) and the frame kinematics (gen.frames)."""
    n = robot.ndof
    q, qd, qdd, tau = (symbols[name] for name in ("q", "qd", "qdd", "tau"))
    states, bodies, rotor, _ = _model_parts(robot, p, drives, q)
    gravity = tuple(float(g) for g in robot.gravity)
    qd_list = [qd[k] for k in range(n)]
    torque, dtau_dq, dtau_dqd = derivatives.inverse_dynamics_derivatives(
        states, bodies, q, qd_list, [qdd[k] for k in range(n)], gravity, rotor)
    tool, jacobian = frames.tool_jacobian(robot, q)
    result: dict[str, ca.SX | tuple[ca.SX, ...]] = {
        "inverse_dynamics_derivatives": (torque, dtau_dq, dtau_dqd),
        "link_poses": ca.vertcat(*frames.link_poses(robot, q)),
        "tool_pose": frames.tool_pose(robot, q),
        "tool_jacobian": (tool, jacobian),
        "tool_jacobian_local": (tool, frames.in_tool_frame(tool, jacobian)),
        "tool_jacobian_dot_qd": frames.jacobian_derivative_times_velocity(jacobian, q, qd),
    }
    if forward:
        bias = recursive.inverse_dynamics(states, bodies, qd_list, [0.0] * n, gravity, rotor)
        mass = recursive.mass_matrix(states, bodies, rotor)
        acceleration, factors = forward_dynamics.forward_dynamics(mass, bias, [tau[k] for k in range(n)])
        inverse = _matrix(forward_dynamics.inverse(factors))
        qdd_value = ca.vertcat(*acceleration)
        result.update({
            "forward_dynamics": qdd_value,
            "mass_matrix_inverse": inverse,
            "forward_dynamics_derivatives": (qdd_value, *derivatives.forward_dynamics_derivatives(
                acceleration, inverse, qdd, dtau_dq, dtau_dqd), inverse),
        })
    return result


def _model_parts(robot: Robot, p: list[Any], drives: bool, q: ca.SX, fold_rotors: bool = True):
    """States, grouped bodies (internal frames), rotor inertias (those that act like a body's
    I_zz folded into it, if `fold_rotors`) and drive terms of parameters p."""
    n = robot.ndof
    joints, offsets = recursive.chain(robot)
    bodies = recursive.base_parameters(joints, offsets, recursive.link_inertias(robot, p[:PARAMETERS_PER_LINK * n]))
    model_drives = Drives.of(robot, p) if drives else None
    rotor = model_drives.rotor_inertia if model_drives else None
    if rotor is not None and fold_rotors:
        bodies, rotor = recursive.with_rotor_inertia(joints, bodies, rotor)
    states = recursive.joint_states(robot, joints, [q[k] for k in range(n)])
    return states, bodies, rotor, model_drives


def _recursive_quantities(robot: Robot, p: list[Any], drives: bool, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> dict[str, ca.SX]:
    n = robot.ndof
    states, bodies, rotor, _ = _model_parts(robot, p, drives, q)
    gravity = tuple(float(g) for g in robot.gravity)
    zero = [0.0] * n
    qd_list, qdd_list = [qd[k] for k in range(n)], [qdd[k] for k in range(n)]
    return {
        "mass_matrix": _matrix(recursive.mass_matrix(states, bodies, rotor)),
        "coriolis": ca.vertcat(*recursive.inverse_dynamics(states, bodies, qd_list, zero, recursive.ZERO)),
        "gravity": ca.vertcat(*recursive.gravity_torques(states, bodies, gravity)),
        "bias": ca.vertcat(*recursive.inverse_dynamics(states, bodies, qd_list, zero, gravity)),
        "inverse_dynamics": ca.vertcat(*recursive.inverse_dynamics(states, bodies, qd_list, qdd_list, gravity, rotor)),
        "coriolis_matrix": _matrix(recursive.coriolis_matrix(states, bodies, qd_list)),
    }


def _cse_together(expressions: list[ca.SX] | tuple[ca.SX, ...]) -> list[ca.SX]:
    """The expressions, dense, common subexpressions eliminated across all of them."""
    return list(ca.cse([ca.densify(ca.SX(expression)) for expression in expressions]))


def _base_frame_factors(robot: Robot, p: list[Any], symbols: list[ca.SX], drives: bool, q: ca.SX, qd: ca.SX,
                        qdd: ca.SX) -> dict[str, dict[str, ca.SX]]:
    """The base-frame factors (gen.base_frame) of the terms that a chain of this size computes in
    a loop: M and C of the model's parameters p, Y of the symbols (its columns are the
    derivatives in them)."""
    n = robot.ndof
    wanted = [quantity for quantity in base_frame.LOOP_FROM if base_frame.looped(quantity, n)]
    if not wanted:
        return {}
    states, bodies, rotor, _ = _model_parts(robot, p, drives, q)
    qd_list, qdd_list = [qd[k] for k in range(n)], [qdd[k] for k in range(n)]
    result = {}
    if "mass_matrix" in wanted:
        result["mass_matrix"] = base_frame.mass_matrix_factors(states, bodies, rotor)
    if "coriolis_matrix" in wanted:
        result["coriolis_matrix"] = base_frame.coriolis_matrix_factors(states, bodies, qd_list)
    if "regressor" in wanted:
        standard = ca.vertcat(*symbols[:PARAMETERS_PER_LINK * n])
        links = recursive.link_inertias(robot, symbols[:PARAMETERS_PER_LINK * n])
        drive_symbols = ca.vertcat(*symbols[PARAMETERS_PER_LINK * n:])
        drive_columns = (ca.jacobian(_torque(robot, symbols, drives, q, qd, qdd), drive_symbols)
                         if drive_symbols.numel() else ca.SX(n, 0))
        gravity = tuple(float(g) for g in robot.gravity)
        result["regressor"] = base_frame.regressor_factors(states, standard, links, qd_list, qdd_list, gravity,
                                                           drive_columns)
    return result


def _torque(robot: Robot, p: list[Any], drives: bool, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """tau (+ tau_f with friction) of parameters p: what the regressor's columns multiply (the
    rotor inertias not folded, so that their columns are exactly qdd_j on row j)."""
    _, bodies, _, model_drives = _model_parts(robot, p, drives, q, fold_rotors=False)
    return grouped_torque(robot, bodies, model_drives, q, qd, qdd)


def _trace_quantities(robot: Robot, p: list[Any], drives: bool, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> dict[str, ca.SX]:
    """M, V, G, V + G and tau from the literal trace formulas (eqs. 17-22, gen.trace), with the
    rotor inertias added to M's diagonal and to tau if `drives`."""
    n = robot.ndof
    standard = p[:PARAMETERS_PER_LINK * n]
    kinematics = Kinematics(robot, q, CASADI)
    mass = trace.mass_matrix(robot, q, standard, CASADI, kinematics)
    velocity = trace.coriolis(robot, q, qd, standard, CASADI, kinematics)
    gravity = trace.gravity(robot, q, standard, CASADI, kinematics)
    rotor = Drives.of(robot, p).rotor_inertia if drives else None
    if rotor is not None:
        mass = mass + ca.diag(ca.vertcat(*rotor))
    tau = mass @ qdd + velocity + gravity
    return {"mass_matrix": mass, "coriolis": velocity, "gravity": gravity, "bias": velocity + gravity,
            "inverse_dynamics": tau}


def _matrix(rows: list[list[Any]]) -> ca.SX:
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def singular_mass_matrix(robot: Robot, mass_matrix: Callable[[np.ndarray], Any]) -> tuple[RobotFileWarning, ...]:
    """Warnings for the joints that move no mass or inertia at any of SAMPLED_CONFIGURATIONS
    seeded configurations (`mass_matrix(q)` evaluates M with the robot file's parameters): one
    per joint whose diagonal entry of M vanishes (its row and column vanish with it, M being
    semi-definite), and one naming together the joints of M's remaining null space, a
    combination of motions that moves nothing. "Vanishes" is at most SINGULAR_TOLERANCE times
    M's largest entry. The null space is named by the support of its projector, which unlike
    an eigenvector basis does not depend on the LAPACK build."""
    rng = np.random.default_rng(0)
    low = np.array([link.limits[0] if link.limits else -np.pi for link in robot.links])
    high = np.array([link.limits[1] if link.limits else np.pi for link in robot.links])
    alone: set[int] = set()
    together: set[int] = set()
    for q in rng.uniform(low, high, (SAMPLED_CONFIGURATIONS, robot.ndof)):
        matrix = np.array(mass_matrix(q), dtype=float)
        threshold = SINGULAR_TOLERANCE * np.abs(matrix).max()
        dead = np.diag(matrix) <= threshold
        alone.update(int(j) + 1 for j in np.flatnonzero(dead))
        live = np.flatnonzero(~dead)
        eigenvalues, vectors = np.linalg.eigh(matrix[np.ix_(live, live)])
        projector_diagonal = (vectors[:, eigenvalues <= threshold] ** 2).sum(axis=1)
        together.update(int(live[j]) + 1 for j in np.flatnonzero(projector_diagonal > 1e-6))
    consequence = ("M(q) is singular; inverse dynamics is valid, forward dynamics (M^-1) is not (its functions are "
                   f"not generated: {', '.join(FORWARD_DYNAMICS)})")
    warnings = [RobotFileWarning(str(robot.source), f"link[{joint}].joint",
                                 f"joint {joint} moves no mass or inertia: {consequence}") for joint in sorted(alone)]
    if together - alone:
        joints = sorted(together - alone)
        warnings.append(RobotFileWarning(str(robot.source), f"link[{joints[0]}].joint",
                                         f"joints {', '.join(map(str, joints))} together move no mass or inertia "
                                         f"(a combination of their motions): {consequence}"))
    return tuple(warnings)
