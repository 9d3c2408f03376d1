"""The forward dynamics' algorithm (gen.forward_dynamics): the LTDL factorisation and its solves
against numpy on random symmetric positive-definite matrices; the emitted forward dynamics
against an independent articulated-body algorithm (gen.articulated_body) and against
tau = M qdd + V + G inverted; the operation counts that chose the factorisation over the ABA
(README, Model terms)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gen import articulated_body, forward_dynamics
from gen.model import build_model
from gen.opcount import count_operations
from gen.robot import load


@pytest.mark.parametrize("n", [1, 2, 7, 12])
def test_ltdl_solve_and_inverse_equal_numpy(n):
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, n))
    m = a @ a.T + 0.1 * np.eye(n)
    factors = forward_dynamics.ltdl(m.tolist())
    lower = np.eye(n) + np.array([[factors.lower[i][j] if j < i else 0.0 for j in range(n)] for i in range(n)])
    np.testing.assert_allclose(lower.T @ np.diag(1.0 / np.array(factors.inverse_diagonal)) @ lower, m,
                               rtol=0, atol=1e-12 * np.abs(m).max())
    b = rng.normal(size=n)
    np.testing.assert_allclose(forward_dynamics.solve(factors, b.tolist()), np.linalg.solve(m, b), rtol=1e-10)
    np.testing.assert_allclose(forward_dynamics.inverse(factors), np.linalg.inv(m), rtol=1e-10,
                               atol=1e-12 * np.abs(np.linalg.inv(m)).max())


def test_exact_zeros_of_m_stay_zeros():
    """A block-diagonal M: the factorisation and the inverse have no arithmetic across the blocks."""
    x = ca.SX.sym("x", 4)
    m = [[x[0], x[1], 0.0, 0.0], [x[1], x[2], 0.0, 0.0], [0.0, 0.0, x[3], 0.0], [0.0, 0.0, 0.0, 2.0]]
    inverse = ca.SX(ca.vertcat(*[ca.horzcat(*row) for row in forward_dynamics.inverse(forward_dynamics.ltdl(m))]))
    for i, j in ((0, 2), (1, 3), (2, 3), (3, 0)):
        assert inverse[i, j].is_zero()
    assert float(inverse[3, 3]) == 0.5


@pytest.mark.parametrize("name", ["wam7", "panda", "ur5", "planar2", "tests/robots/prismatic_standard.toml",
                                  "tests/robots/prismatic_modified.toml"])
def test_the_emitted_forward_dynamics_equals_the_articulated_body_algorithm_and_inverts_tau(name):
    """20 random states: |FD - ABA| <= 1e-10 relative (the ABA on the links' own inertias, the
    emitted path on the regrouped ones), and tau(q, qd, FD(q, qd, tau)) = tau."""
    robot = load(name)
    model = build_model(robot)
    aba = articulated_body.function(robot, grouped=False)
    rng = np.random.default_rng(3)
    for q0, qd0, tau0 in rng.uniform(-2.0, 2.0, (20, 3, robot.ndof)):
        qdd = np.asarray(model.functions["forward_dynamics"](q0, qd0, tau0)).ravel()
        reference = np.asarray(aba(q0, qd0, tau0)).ravel()
        assert np.linalg.norm(qdd - reference) <= 1e-10 * np.linalg.norm(reference)
        again = np.asarray(model.functions["inverse_dynamics"](q0, qd0, qdd)).ravel()
        assert np.linalg.norm(again - tau0) <= 1e-10 * max(np.linalg.norm(tau0), 1.0)


@pytest.mark.parametrize("name", ["wam7", "panda", "ur5"])
def test_the_factorisation_costs_fewer_operations_than_the_articulated_body_algorithm(name):
    """The README's choice: on the 6- and 7-DOF arms the emitted M = L^T D L path takes at most
    70 % of the ABA's multiplications and additions (`python -m gen.articulated_body`)."""
    robot = load(name)
    emitted = count_operations(build_model(robot).functions["forward_dynamics"])
    aba = count_operations(articulated_body.function(robot))
    assert emitted["mul"] + emitted["add"] <= 0.7 * (aba["mul"] + aba["add"])
