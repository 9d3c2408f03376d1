"""Render NAME_dynamics.h and the dynamics' translation units (NAME_dynamics.c, NAME_regressor.c,
..., gen.emit.units) from templates/ (Jinja2)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import jinja2

import gen
from gen.emit import loops
from gen.emit.instructions import COSINE, SINE, translate
from gen.drives import drive_kinds
from gen.emit.split import WORK, split
from gen.emit.trig import LANES, REDUCTION_LIMIT, prologue
from gen.emit.units import MAX_UNIT_STATEMENTS, Unit, units
from gen.model import MATRIX_OUTPUTS, STACKED_TRANSFORMS, SymbolicModel
from gen.robot import ROBOTS_DIR, Robot



def _templates_dir() -> Path:
    """gen/templates/ when installed from a wheel (pyproject.toml maps the repository's top-level
    templates/ there), else the top-level templates/ of the source checkout."""
    package = Path(__file__).resolve().parents[1]
    installed = package / "templates"
    return installed if installed.is_dir() else package.parent / "templates"


TEMPLATES_DIR = _templates_dir()
DECLARATIONS_PER_LINE = 12
MAX_STATEMENTS = 4000  # per emitted C function, transfers included (gen.emit.split)
SUMMARIES = {
    "mass_matrix": "M(q): joint-space inertia matrix, symmetric positive definite (thesis eq. 20).",
    "coriolis": "V(q, qd): Coriolis and centripetal torques, gravity excluded (thesis eq. 21, errata form).",
    "gravity": "G(q): gravity torques (thesis eq. 22, errata sign).",
    "bias": "V(q, qd) + G(q): Coriolis, centripetal and gravity torques in one pass (Pinocchio's nonLinearEffects).",
    "inverse_dynamics": "tau = M(q) qdd + V(q, qd) + G(q) (thesis eq. 18).",
    "coriolis_matrix": "C(q, qd): Coriolis matrix (Christoffel symbols), C qd = V, dM/dt = C + C^T.",
    "regressor": "Y(q, qd, qdd): tau = Y pi for every parameter vector pi.",
    "base_regressor": "Yb(q, qd, qdd): tau = Yb beta, beta = the base parameters.",
    "friction": "tau_f(qd) = F_v qd + F_c tanh(qd / w): joint friction of the drive model.",
    "forward_dynamics": "qdd = M(q)^-1 (tau - V(q, qd) - G(q)): forward dynamics (M = L^T D L).",
    "mass_matrix_inverse": "Minv = M(q)^-1, symmetric positive definite (M = L^T D L).",
    "inverse_dynamics_derivatives": "tau and its exact derivatives dtau_dq, dtau_dqd (N x N each; dtau/dqdd = M).",
    "forward_dynamics_derivatives": "qdd = M^-1 (tau - V - G) and its exact derivatives dqdd_dq, dqdd_dqd, "
                                    "Minv = dqdd/dtau (N x N each).",
    "link_poses": "T_links: the 4x4 pose of every link frame 1..N in the base frame, stacked (T_links[4 N][4]).",
    "tool_pose": "T: the 4x4 pose of the tool frame in the base frame.",
    "tool_jacobian": "T and the tool's 6 x N geometric Jacobian J (rows v, w; base-frame axes).",
    "tool_jacobian_local": "T and the tool's 6 x N geometric Jacobian J (rows v, w; tool-frame axes).",
    "tool_jacobian_dot_qd": "Jdot_qd = (d/dt J) qd: the tool's acceleration (v', w'; base-frame axes) at qdd = 0.",
}
DRIVE_SUMMARIES = {
    "mass_matrix": "M(q) + diag(I_a): joint-space inertia with the rotor inertias (thesis eq. 20).",
    "inverse_dynamics": "tau = M(q) qdd + V(q, qd) + G(q), M with the rotor inertias (thesis eq. 18).",
}
FRICTION_SUMMARIES = {
    "regressor": "Y(q, qd, qdd): tau + tau_f = Y pi for every parameter vector pi.",
    "base_regressor": "Yb(q, qd, qdd): tau + tau_f = Yb beta, beta = the base parameters.",
}


def summary(quantity: str, drives: bool, friction: bool) -> str:
    """The one-line description of a generated function."""
    return ((FRICTION_SUMMARIES if friction else {}) | (DRIVE_SUMMARIES if drives else {})).get(quantity, SUMMARIES[quantity])


@dataclass(frozen=True)
class CPart:
    """One C function of translated statements: a whole public function, or one part of a long
    one (gen.emit.split; its signature without linkage: static, or external when another unit
    calls it, gen.emit.units)."""

    name: str
    signature: str
    call: str
    registers: tuple[str, ...]
    statements: tuple[str, ...]
    real: str = "double"

    @property
    def declarations(self) -> list[str]:
        """The `double w0, w1, ...;` (or float) lines, DECLARATIONS_PER_LINE registers each."""
        return [
            f"{self.real} " + ", ".join(self.registers[k:k + DECLARATIONS_PER_LINE]) + ";"
            for k in range(0, len(self.registers), DECLARATIONS_PER_LINE)
        ]


@dataclass(frozen=True)
class CFunction:
    """One emitted public C function: its prototype, documentation, the inputs it never reads
    (cast to void, or -Wextra rejects the unused parameter) and its body, either one part (the
    statements inline) or several static parts called in order, which pass values through a
    `work` array of work_size doubles; `prologue`: the trig prologue (gen.emit.trig), run first;
    a base-frame form (gen.base_frame) declares its factor arrays (`locals`), which the
    statements fill, and combines them in the `epilogue` loop (gen.emit.loops)."""

    name: str
    summary: str
    signature: str
    operations: str
    parts: tuple[CPart, ...]
    work_size: int
    unused_inputs: tuple[str, ...]
    prologue: tuple[str, ...] = ()
    locals: tuple[str, ...] = ()
    epilogue: tuple[str, ...] = ()


def c_parameters(function: ca.Function) -> list[dict]:
    """The C parameters of `function` in prototype order: inputs, then outputs, then the
    run-time parameter vector p last (the C API of the brief). Each is {"name", "direction":
    "in" | "out", "shape"}: [rows, cols] (row-major) for a matrix (gen.model.MATRIX_OUTPUTS, or
    more than one column), [n] for a vector, [N, 4, 4] for stacked transforms
    (gen.model.STACKED_TRANSFORMS)."""
    def shape(name: str, sparsity: ca.Sparsity) -> list[int]:
        if name in STACKED_TRANSFORMS:
            return [sparsity.size1() // 4, 4, 4]
        matrix = name in MATRIX_OUTPUTS or not sparsity.is_column()
        return [sparsity.size1(), sparsity.size2()] if matrix else [sparsity.size1()]

    inputs = [{"name": name, "direction": "in", "shape": shape(name, function.sparsity_in(k))}
              for k, name in enumerate(function.name_in())]
    outputs = [{"name": name, "direction": "out", "shape": shape(name, function.sparsity_out(k))}
               for k, name in enumerate(function.name_out())]
    return ([parameter for parameter in inputs if parameter["name"] != "p"] + outputs
            + [parameter for parameter in inputs if parameter["name"] == "p"])


def parameters(function: ca.Function, real: str = "double") -> list[tuple[str, str]]:
    """(name, C declaration) of the C parameters (`c_parameters`), of C type `real` ("double"
    or "float")."""
    return [(parameter["name"], ("const " if parameter["direction"] == "in" else "") + f"{real} *{parameter['name']}")
            for parameter in c_parameters(function)]


def signature(function: ca.Function, name: str | None = None, real: str = "double") -> str:
    """`void NAME(const double *q, ..., double *OUT[, const double *p])`; `name` (default the
    Function's) and `real` for the other precision's variant."""
    return f"void {name or function.name()}({', '.join(declaration for _, declaration in parameters(function, real))})"


def c_function(prefix: str, name: str, function: ca.Function, summary: str, operations: str,
               max_statements: int | None, precision: str = "double", factors: ca.Function | None = None,
               quantity: str = "") -> CFunction:
    """Translate `function` (gen.emit.instructions) in `precision` as the C function `name`, cut
    into parts of at most max_statements statements each (gen.emit.split; None: never cut); with
    `factors`, `quantity`'s base-frame form: the factors translated, then the loop."""
    real = "float" if precision == "float" else "double"
    computed = function if factors is None else factors
    translation = translate(computed, precision)
    parts, work_size = split(translation.statements, max_statements)
    used = {array for part in parts for array in part.arrays} | {array for array, _ in translation.angles}
    unused = tuple(arg for arg in function.name_in() if arg not in used)
    whole = signature(function, name, real)
    trig = tuple(prologue(prefix, translation.angles, real))
    local, epilogue = (), ()
    if factors is not None:
        sizes = [factors.sparsity_out(k).numel() for k in range(factors.n_out())]
        local = tuple(f"{real} {array}[{size}];" for array, size in zip(factors.name_out(), sizes) if size)
        epilogue = tuple(loop_lines(quantity, function, factors, real))
    if len(parts) == 1:
        emitted = [CPart(name, whole, "", parts[0].registers, parts[0].statements, real)]
        return CFunction(name, summary, whole, operations, tuple(emitted), 0, unused, trig, local, epilogue)
    declarations = (dict(parameters(computed, real)) | {SINE: f"const {real} *{SINE}", COSINE: f"const {real} *{COSINE}"}
                    | {WORK: f"{real} *{WORK}"})
    order = list(declarations)
    emitted = []
    for k, part in enumerate(parts):
        arrays = sorted(part.arrays, key=order.index)
        part_name = f"{name}_part{k}"
        emitted.append(CPart(
            part_name, f"void {part_name}({', '.join(declarations[a] for a in arrays)})",
            f"{part_name}({', '.join(arrays)});", part.registers, part.statements, real,
        ))
    return CFunction(name, summary, whole, operations, tuple(emitted), work_size, unused, trig, local, epilogue)


def loop_lines(quantity: str, function: ca.Function, factors: ca.Function, real: str) -> list[str]:
    """The loop (gen.emit.loops) that makes `function`'s output of its base-frame `factors`."""
    (output,) = function.name_out()
    n = function.size_out(0)[0]
    if quantity == "mass_matrix":
        return loops.mass_matrix(n, output, "D" in factors.name_out())
    if quantity == "coriolis_matrix":
        return loops.coriolis_matrix(n, output, real)
    if quantity == "regressor":
        return loops.regressor(n, output, factors.size_out(factors.name_out().index("Yd"))[1],
                               "0.0f" if real == "float" else "0.0")
    raise ValueError(f"{quantity}: no base-frame form")



def describe_operations(counts: dict[str, int]) -> str:
    """`Operations: 12 add, 30 mul, ...` (gen.opcount's convention; zero counts left out)."""
    used = [f"{count} {name}" for name, count in sorted(counts.items()) if count]
    return "Operations: " + (", ".join(used) if used else "none")


def regenerate_command(robot: Robot, runtime_parameters: bool, precision: str = "double", drives: bool = False,
                       derivation: str = "recursive") -> str:
    """The command the generated files name as their origin (the robot's name if shipped)."""
    shipped = robot.source.resolve().parent == ROBOTS_DIR.resolve()
    target = robot.name if shipped else robot.source.name
    return (f"python -m gen {target}" + (" --derivation trace" if derivation == "trace" else "")
            + (" --drives" if drives else "") + (" --runtime-parameters" if runtime_parameters else "")
            + (f" --precision {precision}" if precision != "double" else ""))


def tool_description(robot: Robot) -> str:
    """How the header names the tool frame: the robot file's [tool], or the last link frame."""
    tool = robot.tool
    if not any(tool.xyz) and not any(tool.rpy):
        return "link frame NDOF itself (the robot file has no [tool])"
    return (f"link frame NDOF moved by the robot file's [tool], xyz = ({', '.join(repr(x) for x in tool.xyz)}) m, "
            f"rpy = ({', '.join(str(angle) for angle in tool.rpy)}) rad")


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES_DIR),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def sincos_source(prefix: str, real: str = "double") -> str:
    """The C of PREFIX_sincos (templates/sincos.c.j2), which a trig prologue calls
    (gen.emit.trig; it needs <math.h>, and for double <stdint.h> and <string.h>)."""
    return _environment().get_template("sincos.c.j2").render(
        prefix=prefix, real=real, lanes=LANES, reduction_limit=repr(REDUCTION_LIMIT))


def render(
    prefix: str,
    model: SymbolicModel,
    operations: dict[str, dict[str, int]],
    precision: str = "double",
    max_statements: int | None = MAX_STATEMENTS,
    max_unit_statements: int | None = MAX_UNIT_STATEMENTS,
) -> tuple[str, list[tuple[Unit, str]]]:
    """The header text and the translation units (gen.emit.units) with their text of `model`'s
    functions, in its order, C functions named PREFIX_QUANTITY in double or single ("float")
    precision, each at most max_statements statements long (None: one C function per
    Function), each unit at most max_unit_statements (None: one unit per group)."""
    real = "float" if precision == "float" else "double"
    robot = model.robot
    friction = "friction" in model.functions
    emitted = {
        quantity: c_function(prefix, f"{prefix}_{quantity}", function, summary(quantity, model.drives, friction),
                             describe_operations(operations[quantity]), max_statements, precision,
                             model.factors.get(quantity), quantity)
        for quantity, function in model.functions.items()
    }
    sources = units(prefix, emitted, max_unit_statements)
    base = model.base
    context = dict(
        prefix=prefix,
        version=gen.__version__,
        robot=robot,
        runtime_parameters=model.runtime_parameters,
        drives=model.drives,
        derivation=model.derivation,
        friction=friction,
        real=real,
        command=regenerate_command(robot, model.runtime_parameters, precision, model.drives, model.derivation),
        gravity=", ".join(repr(g) for g in robot.gravity),
        functions=list(emitted.values()),
        units=sources,
        max_statements=max_statements,
        nparams=len(model.parameter_names),
        drive_kinds=drive_kinds(robot) if model.drives else (),
        coulomb_width=repr(robot.coulomb_width) if robot.coulomb_width is not None else "",
        regressor="regressor" in model.functions,
        nbase=base.count if base else 0,
        lanes=LANES,
        reduction_limit=repr(REDUCTION_LIMIT),
        looped=[f"{prefix}_{quantity}" for quantity in model.factors if quantity in model.functions],
        forward_dynamics="forward_dynamics" in model.functions,
        derivatives="inverse_dynamics_derivatives" in model.functions,
        kinematics="link_poses" in model.functions,
        tool=tool_description(robot),
    )
    environment = _environment()
    header = environment.get_template("dynamics.h.j2").render(context)
    template = environment.get_template("dynamics.c.j2")
    return header, [(unit, template.render(context, unit=unit)) for unit in sources]
