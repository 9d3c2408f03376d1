"""The emitted recursive model (gen.model / gen.recursive) equals the thesis' literal trace
formulas (gen.trace, eqs. 20-22 with the errata's corrections) on every robot kind we ship or
test: standard DH (wam7), modified DH (panda), standard DH with offsets (ur5), and prismatic
joints with general alpha/theta and oblique gravity in both conventions.

Numeric variant: the robot file's parameters, baked in. Run-time variant: random parameter
vectors (all 10N entries non-zero, not necessarily physical: both sides are linear in p), so
the base-parameter regrouping is exercised on general data.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gen import trace
from gen.model import QUANTITIES, TERMS, build_model
from gen.robot import load
from gen.symbolic import CASADI

ROBOTS = ["wam7", "panda", "ur5", "planar2",
          str(Path(__file__).parent / "robots" / "prismatic_standard.toml"),
          str(Path(__file__).parent / "robots" / "prismatic_modified.toml")]
STATES = 6
RELATIVE = 1e-10


def trace_functions(robot):
    """gen.trace's M, V, G, V + G and tau as CasADi Functions of (q, qd, qdd, p)."""
    n = robot.ndof
    q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
    p = ca.SX.sym("p", 10 * n)
    m = trace.mass_matrix(robot, q, p, CASADI)
    v = trace.coriolis(robot, q, qd, p, CASADI)
    g = trace.gravity(robot, q, p, CASADI)
    outputs = {"mass_matrix": m, "coriolis": v, "gravity": g, "bias": v + g, "inverse_dynamics": m @ qdd + v + g}
    return {k: ca.Function(f"trace_{k}", [q, qd, qdd, p], [e]) for k, e in outputs.items()}


def arguments(quantity, q, qd, qdd):
    return {"mass_matrix": [q], "coriolis": [q, qd], "gravity": [q], "bias": [q, qd],
            "inverse_dynamics": [q, qd, qdd]}[quantity]


def assert_close(ours, reference, what):
    ours, reference = np.asarray(ours, dtype=float), np.asarray(reference, dtype=float)
    assert ours.shape == reference.shape, what
    scale = max(1.0, float(np.max(np.abs(reference))))
    error = float(np.max(np.abs(ours - reference)))
    assert error <= RELATIVE * scale, f"{what}: max error {error:.3e} > {RELATIVE:g} x {scale:.3e}"


@pytest.fixture(scope="module", params=ROBOTS, ids=lambda r: Path(r).stem)
def robot_and_trace(request):
    robot = load(request.param)
    return robot, trace_functions(robot)


@pytest.mark.parametrize("runtime_parameters", [False, True], ids=["numeric", "params"])
def test_recursive_equals_trace(robot_and_trace, runtime_parameters):
    robot, reference = robot_and_trace
    model = build_model(robot, runtime_parameters)
    rng = np.random.default_rng(sum(map(ord, robot.name)))
    nominal = np.array(robot.standard_parameters())
    for state in range(STATES):
        q, qd, qdd = (rng.uniform(-np.pi, np.pi, robot.ndof) for _ in range(3))
        p = nominal * rng.uniform(0.5, 1.5, nominal.size) + rng.uniform(-0.1, 0.1, nominal.size) \
            if runtime_parameters else nominal
        for quantity in QUANTITIES:
            args = arguments(quantity, q, qd, qdd) + ([p] if runtime_parameters else [])
            ours = model.functions[quantity](*args)
            assert_close(ours, reference[quantity](q, qd, qdd, p), f"{robot.name} {quantity} state {state}")


@pytest.mark.parametrize("runtime_parameters", [False, True], ids=["numeric", "params"])
def test_function_interface(runtime_parameters):
    robot = load("wam7")
    model = build_model(robot, runtime_parameters, extensions=False)  # the new functions: test_forward_dynamics.py
    n, prefix = robot.ndof, "wam7_params" if runtime_parameters else "wam7"
    expected_inputs = {"mass_matrix": ["q"], "coriolis": ["q", "qd"], "gravity": ["q"], "bias": ["q", "qd"],
                       "inverse_dynamics": ["q", "qd", "qdd"], "coriolis_matrix": ["q", "qd"],
                       "regressor": ["q", "qd", "qdd"], "base_regressor": ["q", "qd", "qdd"]}
    outputs = {"mass_matrix": ("M", (n, n)), "coriolis": ("V", (n, 1)), "gravity": ("G", (n, 1)), "bias": ("bias", (n, 1)),
               "inverse_dynamics": ("tau", (n, 1)), "coriolis_matrix": ("C", (n, n)), "regressor": ("Y", (n, 10 * n)),
               "base_regressor": ("Yb", (n, 43))}
    assert list(model.functions) == [*QUANTITIES, *TERMS[:3]] and model.name == prefix
    for quantity, function in model.functions.items():
        p = ["p"] if runtime_parameters and quantity not in ("regressor", "base_regressor") else []
        inputs = expected_inputs[quantity] + p
        assert function.name() == f"{prefix}_{quantity}"
        assert function.name_in() == inputs
        assert [function.size_in(k) for k in range(len(inputs))] == \
            [(n, 1)] * len(expected_inputs[quantity]) + ([(10 * n, 1)] if p else [])
        name, shape = outputs[quantity]
        assert function.name_out() == [name] and function.size_out(0) == shape
        assert function.sparsity_out(0).is_dense()


def test_tau_is_m_qdd_plus_v_plus_g():
    robot = load("panda")
    f = build_model(robot).functions
    rng = np.random.default_rng(7)
    q, qd, qdd = (rng.uniform(-2, 2, robot.ndof) for _ in range(3))
    m, v, g = np.array(f["mass_matrix"](q)), np.array(f["coriolis"](q, qd)), np.array(f["gravity"](q))
    expected = m @ qdd + v.ravel() + g.ravel()
    assert_close(np.array(f["inverse_dynamics"](q, qd, qdd)).ravel(), expected, "tau")
