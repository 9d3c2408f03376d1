"""Straight-line C from a CasADi SX Function's instruction list.

CasADi evaluates an SX Function as a register machine: each instruction reads work registers
(or an input nonzero), applies one scalar operation and writes one register (or an output
nonzero). Translating it one statement per instruction keeps the emitted C the same
computation CasADi's own virtual machine performs, with its dead-code elimination and
register reuse (live-variable analysis) already done.

One exception: the sine and cosine of an input element (a joint angle q_j) are not computed
where the graph first needs them but all together, once per call, before the first statement
(the function's `angles`, gen.emit.trig): an instruction sin(q_j) or cos(q_j) becomes a read of
`sine[k]` or `cosine[k]`, k the angle's slot. Every other operation is translated as it stands.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import casadi as ca

from gen.opcount import OPERATION_NAMES

UNARY = {
    ca.OP_ASSIGN: "{0}",
    ca.OP_NEG: "-{0}",
    ca.OP_SQ: "{0} * {0}",
    ca.OP_TWICE: "{0} + {0}",
    ca.OP_INV: "1.0 / {0}",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})",
    ca.OP_TAN: "tan({0})",
    ca.OP_ASIN: "asin({0})",
    ca.OP_ACOS: "acos({0})",
    ca.OP_ATAN: "atan({0})",
    ca.OP_SINH: "sinh({0})",
    ca.OP_COSH: "cosh({0})",
    ca.OP_TANH: "tanh({0})",
    ca.OP_EXP: "exp({0})",
    ca.OP_LOG: "log({0})",
    ca.OP_FABS: "fabs({0})",
}
BINARY = {
    ca.OP_ADD: "{0} + {1}",
    ca.OP_SUB: "{0} - {1}",
    ca.OP_MUL: "{0} * {1}",
    ca.OP_DIV: "{0} / {1}",
    ca.OP_POW: "pow({0}, {1})",
    ca.OP_CONSTPOW: "pow({0}, {1})",
    ca.OP_ATAN2: "atan2({0}, {1})",
    ca.OP_FMIN: "fmin({0}, {1})",
    ca.OP_FMAX: "fmax({0}, {1})",
    ca.OP_COPYSIGN: "copysign({0}, {1})",
    ca.OP_HYPOT: "hypot({0}, {1})",
}


class UnsupportedOperation(ValueError):
    """The Function uses an operation the C emitter has no translation for."""


SINE, COSINE = "sine", "cosine"
"""The arrays of the trig prologue (gen.emit.trig) that the statements read."""
TRIGONOMETRIC = {ca.OP_SIN: SINE, ca.OP_COS: COSINE}


@dataclass(frozen=True)
class Statement:
    """One C statement of a translated Function, with what gen.emit.split needs to move it into
    a part of its own: the registers it reads and writes, the parameter array it accesses, and
    whether it loads a literal (which a later part re-emits instead of receiving)."""

    text: str
    reads: tuple[int, ...] = ()
    writes: int | None = None
    array: str | None = None
    constant: bool = False


def c_literal(value: float) -> str:
    """A C double literal that round-trips exactly (Python's shortest repr, as %.17g would)."""
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"constant {text} has no C99 literal")
    return text


def output_offsets(function: ca.Function, index: int) -> list[int]:
    """Row-major offsets in the dense C array of each structural nonzero of output `index`
    (CasADi stores nonzeros column-major)."""
    sparsity = function.sparsity_out(index)
    rows, cols = sparsity.get_triplet()
    return [row * sparsity.size2() + col for row, col in zip(rows, cols)]


def single_precision(statement: str) -> str:
    """A double statement in single precision: float literals (`0.5f`) and the float math
    functions (`sinf`, `cosf`, ...), so that nothing is promoted to double."""
    statement = re.sub(r"\b([a-z][a-z0-9]*)\(", lambda m: f"{m.group(1)}f(", statement)
    return re.sub(r"(?<![\w.])(-?(?:\d+\.\d*|\.\d+|\d+)(?:e[-+]?\d+)?)(?![\w.\]])", r"\1f", statement)


@dataclass(frozen=True)
class Translation:
    """A Function's statements, and the input elements (array, index) whose sine and cosine
    they read from `sine[k]` and `cosine[k]`, k the position in `angles` (sorted)."""

    statements: tuple[Statement, ...]
    angles: tuple[tuple[str, int], ...] = ()


def angles(function: ca.Function) -> tuple[tuple[str, int], ...]:
    """The input elements (name, index) that `function` takes the sine or cosine of, sorted by
    input position and index."""
    inputs = function.name_in()
    holds: dict[int, tuple[int, int]] = {}  # register -> (input, index) it holds
    found: set[tuple[int, int]] = set()
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        args = function.instruction_input(k)
        if op in TRIGONOMETRIC and args[0] in holds:
            found.add(holds[args[0]])
        if op != ca.OP_OUTPUT:
            register = function.instruction_output(k)[0]
            holds.pop(register, None)
            if op == ca.OP_INPUT:
                holds[register] = (args[0], args[1])
    return tuple((inputs[position], index) for position, index in sorted(found))


def translate(function: ca.Function, precision: str = "double") -> Translation:
    """Translate an SX Function whose inputs are dense column vectors named like the C
    parameters and whose outputs are written as dense row-major arrays of the same names: its
    instructions in order (the sines and cosines of input elements read from the trig
    prologue's arrays), then the zeros of the outputs' structural zeros; precision "float"
    writes every literal and math function in single precision."""
    if not function.is_a("SXFunction"):
        raise TypeError(f"{function.name()}: only SX Functions can be emitted, got {function.class_name()}")
    inputs, outputs = function.name_in(), function.name_out()
    for k, name in enumerate(inputs):
        sparsity = function.sparsity_in(k)
        if not (sparsity.is_dense() and sparsity.is_column()):
            raise ValueError(f"{function.name()}: input {name!r} must be a dense column vector")
    offsets = [output_offsets(function, k) for k in range(function.n_out())]
    trig = angles(function)
    slots = {angle: slot for slot, angle in enumerate(trig)}
    holds: dict[int, tuple[str, int]] = {}  # register -> the input element it holds
    zero_registers: set[int] = set()  # registers holding the literal +0.0
    zeros: list[set[int]] = [set() for _ in outputs]  # offsets of each output that are +0.0
    statements: list[Statement] = []
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        args = function.instruction_input(k)
        result = function.instruction_output(k)[0]
        held = holds.get(args[0]) if op in TRIGONOMETRIC else None
        if op != ca.OP_OUTPUT:
            holds.pop(result, None)
            zero_registers.discard(result)
        if held is not None:
            array = TRIGONOMETRIC[op]
            statements.append(Statement(f"w{result} = {array}[{slots[held]}];", writes=result, array=array))
        elif op == ca.OP_INPUT:
            holds[result] = (inputs[args[0]], args[1])
            text = f"w{result} = {inputs[args[0]]}[{args[1]}];"
            statements.append(Statement(text, writes=result, array=inputs[args[0]]))
        elif op == ca.OP_OUTPUT:
            offset = offsets[result][function.instruction_output(k)[1]]
            if args[0] in zero_registers:
                zeros[result].add(offset)
                continue
            text = f"{outputs[result]}[{offset}] = w{args[0]};"
            statements.append(Statement(text, reads=(args[0],), array=outputs[result]))
        elif op == ca.OP_CONST:
            value = function.instruction_constant(k)
            statements.append(Statement(f"w{result} = {c_literal(value)};", writes=result, constant=True))
            if value == 0.0 and math.copysign(1.0, value) > 0.0:
                zero_registers.add(result)
        elif op in UNARY:
            text = f"w{result} = " + UNARY[op].format(f"w{args[0]}") + ";"
            statements.append(Statement(text, reads=(args[0],), writes=result))
        elif op in BINARY:
            text = f"w{result} = " + BINARY[op].format(f"w{args[0]}", f"w{args[1]}") + ";"
            statements.append(Statement(text, reads=(args[0], args[1]), writes=result))
        else:
            name = OPERATION_NAMES.get(op, str(op))
            raise UnsupportedOperation(f"{function.name()}: instruction {k}: operation {name!r} has no C translation")
    for k, name in enumerate(outputs):
        structural = set(offsets[k])
        zeros[k] |= {i for i in range(function.sparsity_out(k).numel()) if i not in structural}
        statements.extend(Statement(f"{name}[{i}] = 0.0;", array=name) for i in sorted(zeros[k]))
    statements = _without_unread_loads(statements)
    if precision == "float":
        statements = [replace(statement, text=single_precision(statement.text)) for statement in statements]
    return Translation(tuple(statements), trig)


def _without_unread_loads(statements: list[Statement]) -> list[Statement]:
    """The statements without the loads (of a literal, an input or a trig value) that no
    statement reads: a zero only the outputs' zero entries took (now written as literals), a
    joint angle only its sine and cosine took (now the prologue's)."""
    unread: set[int] = set()
    pending: dict[int, int] = {}  # register -> index of the load it holds, unread so far
    for index, statement in enumerate(statements):
        for register in statement.reads:
            pending.pop(register, None)
        if statement.writes is not None:
            overwritten = pending.pop(statement.writes, None)
            if overwritten is not None:
                unread.add(overwritten)
            if not statement.reads:
                pending[statement.writes] = index
    unread |= set(pending.values())
    return [statement for index, statement in enumerate(statements) if index not in unread]

