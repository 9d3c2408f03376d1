"""gen.opcount's counting convention, the op-count targets of the emitted model (Panda arm,
numeric parameters, after CSE), and the absence of multiplications by exact 0, 1 or -1."""

from __future__ import annotations

import casadi as ca
import pytest

from gen.model import build_model
from gen.opcount import count_operations
from gen.robot import load

# Issue 4's targets (multiplications) on the Panda arm; SymPyBotics reaches 459/723/130/442.
PANDA_MULTIPLICATION_TARGETS = {"inverse_dynamics": 400, "mass_matrix": 480, "gravity": 115, "coriolis": 390}


def test_counting_convention():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    expression = ca.vertcat(x * y + x * x, (x - y) / y, 2 * x, -ca.sin(x) * ca.cos(y))
    counts = count_operations(ca.Function("f", [x, y], [expression]))
    # x*y, sq(x), and (-sin x)*cos y: 3 mul; +, -, twice: 3 add; one neg, one div, one sin, cos
    assert counts == {"mul": 3, "add": 3, "neg": 1, "div": 1, "sin": 1, "cos": 1}


def test_mx_function_is_rejected():
    x = ca.MX.sym("x")
    with pytest.raises(TypeError, match="SX Function"):
        count_operations(ca.Function("f", [x], [2 * x]))


@pytest.fixture(scope="module")
def panda_model():
    return build_model(load("panda"))


@pytest.mark.parametrize("quantity", sorted(PANDA_MULTIPLICATION_TARGETS))
def test_panda_multiplications_within_target(panda_model, quantity):
    counts = count_operations(panda_model.functions[quantity])
    assert counts["mul"] <= PANDA_MULTIPLICATION_TARGETS[quantity], counts


def multiplications_by(function: ca.Function, values=(0.0, 1.0, -1.0)) -> list[int]:
    """Instruction indices of x*c with c one of the constant `values` (exact 0, 1, -1)."""
    constants, found = {}, []
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        if op == ca.OP_CONST:
            constants[function.instruction_output(k)[0]] = function.instruction_constant(k)
        elif op == ca.OP_MUL:
            if any(constants.get(i) in values for i in function.instruction_input(k)):
                found.append(k)
        for work in function.instruction_output(k):
            if op != ca.OP_CONST:
                constants.pop(work, None)
    return found


def test_multiplication_detector_finds_constant_factors():
    x = ca.SX.sym("x")
    function = ca.Function("f", [x], [3.0 * x + x * x])
    assert len(multiplications_by(function, (3.0,))) == 1 and multiplications_by(function) == []


@pytest.mark.parametrize("robot_name", ["panda", "wam7", "ur5"])
@pytest.mark.parametrize("runtime_parameters", [False, True], ids=["numeric", "params"])
def test_no_multiplication_by_zero_or_unit(robot_name, runtime_parameters):
    model = build_model(load(robot_name), runtime_parameters)
    for quantity, function in model.functions.items():
        assert multiplications_by(function) == [], quantity
