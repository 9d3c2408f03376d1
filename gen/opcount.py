"""Operation counts of a CasADi SX Function, the unit the speed targets and manifest.json use.

Convention (one count per executed scalar instruction of the Function's algorithm):
- "mul": multiplications, OP_MUL and OP_SQ (x^2 is one multiplication);
- "add": additions and subtractions, OP_ADD, OP_SUB and OP_TWICE (2x is x + x);
- "neg": negations, OP_NEG (a sign flip, counted apart: free in fused C arithmetic);
- "div", "sin", "cos", ...: every other arithmetic operation under its CasADi name;
inputs, outputs and constants are not operations and are not counted.
"""

from __future__ import annotations

import casadi as ca

OPERATION_NAMES = {getattr(ca, name): name[3:].lower() for name in dir(ca) if name.startswith("OP_")}  # OP_SIN -> "sin"
NOT_OPERATIONS = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}
CATEGORY = {ca.OP_MUL: "mul", ca.OP_SQ: "mul", ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_TWICE: "add",
            ca.OP_NEG: "neg"}
ALWAYS_LISTED = ("mul", "add", "neg", "div", "sin", "cos")  # present even when zero


def count_operations(function: ca.Function) -> dict[str, int]:
    """{"mul": ..., "add": ..., "neg": ..., "div": ..., "sin": ..., "cos": ..., other: ...}."""
    if not function.is_a("SXFunction"):
        raise TypeError(f"{function.name()}: operation counts need an SX Function, got {function.class_name()}")
    counts = dict.fromkeys(ALWAYS_LISTED, 0)
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        if op in NOT_OPERATIONS:
            continue
        key = CATEGORY.get(op, OPERATION_NAMES.get(op, f"op{op}"))
        counts[key] = counts.get(key, 0) + 1
    return counts
