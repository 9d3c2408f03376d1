"""examples/trajectory_optimisation.py: the WAM's minimum-torque point-to-point move in 1 s,
solved by IPOPT through the generated CasADi inverse dynamics, is a rest-to-rest move from the
start to the goal within the joint limits and the efforts; checked with the compiled C: its
torque is the C inverse dynamics of the path, the C forward dynamics driven by it gives the
path's acceleration back, and it costs less than the quintic move it started from."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from gen.robot import load
from wamrc.dynamics.compiled import CompiledDynamics

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "trajectory_optimisation.py"
GENERATED = ROOT / "generated" / "wam7"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("trajectory_optimisation", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


@pytest.fixture(scope="module")
def solution(example):
    return example.solve(GENERATED)


def test_ipopt_finds_a_rest_to_rest_move_within_the_limits(example, solution):
    robot = load("wam7")
    assert solution.status == "Solve_Succeeded"
    low, high = (np.array([link.limits[k] for link in robot.links]) for k in (0, 1))
    effort = np.array([link.effort for link in robot.links])
    assert np.all(solution.q >= low - 1e-9) and np.all(solution.q <= high + 1e-9)
    assert np.all(np.abs(solution.tau) <= effort + 1e-9)
    ends = example.PathFamily.at(np.array([0.0, example.DURATION]), example.START, example.GOAL, example.DURATION,
                                 example.COEFFICIENTS)
    q, qd, qdd = ends.evaluate(solution.coefficients)
    np.testing.assert_allclose(q.T, [example.START, example.GOAL], rtol=0, atol=1e-14)
    np.testing.assert_allclose(qd, 0.0, atol=1e-13)
    assert solution.cost < 0.5 * solution.quintic_cost


def test_the_move_is_dynamically_exact_in_the_compiled_c(solution):
    """tau = the C inverse dynamics of the path at every node (the CasADi Function it was
    optimised with is the same computation), and FD(q, qd, tau) = qdd to 1e-12 relative."""
    dynamics = CompiledDynamics.load(GENERATED)
    np.testing.assert_allclose(dynamics.inverse_dynamics(solution.q, solution.qd, solution.qdd), solution.tau,
                               rtol=0, atol=1e-12 * np.abs(solution.tau).max())
    acceleration = dynamics.forward_dynamics(solution.q, solution.qd, solution.tau)
    assert np.abs(acceleration - solution.qdd).max() <= 1e-12 * np.abs(solution.qdd).max()


def test_the_command_reports_the_optimum(example, capsys):
    assert example.main(["--generated", str(GENERATED)]) == 0
    out = capsys.readouterr().out
    assert "Solve_Succeeded after" in out and "peak |tau| per joint [N m]" in out
