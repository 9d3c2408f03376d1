"""Geometry and kinematics (gen.geometry, gen.kinematics) against independent constructions:
the WAM's published zero-pose frame origins, DH transforms rebuilt from elementary numpy
rotations/translations, U_ij and U_ijk (eqs. 6, 15) against SymPy differentiation and CasADi
jacobians of ^0T_i, and the corrected eq. 21 against the Christoffel form of V.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from gen import trace
from gen.geometry import link_transform
from gen.kinematics import Kinematics
from gen.robot import Link, Robot, load
from gen.symbolic import CASADI, SYMPY


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "z": (0, 1)}[axis]
    t = np.eye(4)
    t[i, i], t[i, j], t[j, i], t[j, j] = c, -s, s, c
    return t


def trans(axis: str, length: float) -> np.ndarray:
    t = np.eye(4)
    t["xyz".index(axis), 3] = length
    return t


def evaluate(expression) -> np.ndarray:
    return np.array(ca.evalf(expression), dtype=float)


def numeric_link(joint: str, a: float, alpha: float, d: float, theta: float) -> Link:
    return Link(joint=joint, a=a, alpha=sp.Float(alpha, 17), d=d, theta=sp.Float(theta, 17), mass=1.0,
                com=(0.0, 0.0, 0.0), inertia=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("i, origin", [
    (3, (0.045, 0, 0.55)), (4, (0, 0, 0.55)), (5, (0, 0, 0.85)), (6, (0, 0, 0.85)), (7, (0, 0, 0.91)),
])
def test_wam_zero_pose_origins(i, origin):
    """wam7.md: frame origins at q = 0 (arm straight up), with d7 = 0.06."""
    kinematics = Kinematics(load("wam7"), [0.0] * 7, CASADI)
    np.testing.assert_allclose(evaluate(kinematics.forward(i)[:3, 3]).ravel(), origin, rtol=0, atol=1e-15)


@pytest.mark.parametrize("joint", ["revolute", "prismatic"])
@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_link_transform_is_the_dh_product(convention, joint):
    """Standard: Rz(theta) Tz(d) Tx(a) Rx(alpha) (eq. 10); modified: Rx(alpha) Tx(a) Rz(theta) Tz(d).
    The joint value adds to theta (revolute) or d (prismatic)."""
    a, alpha, d, theta, q = 0.31, 0.7, -0.12, 0.25, 1.1
    link = numeric_link(joint, a, alpha, d, theta)
    theta_q, d_q = (theta + q, d) if joint == "revolute" else (theta, d + q)
    if convention == "standard":
        expected = rot("z", theta_q) @ trans("z", d_q) @ trans("x", a) @ rot("x", alpha)
    else:
        expected = rot("x", alpha) @ trans("x", a) @ rot("z", theta_q) @ trans("z", d_q)
    np.testing.assert_allclose(evaluate(link_transform(link, convention, q, CASADI)), expected, rtol=0, atol=1e-15)
    exact = np.array(link_transform(link, convention, sp.Float(q), SYMPY), dtype=float)
    np.testing.assert_allclose(exact, expected, rtol=0, atol=1e-15)


def test_exact_angle_strings_give_exact_entries(tmp_path):
    """alpha = "-pi/2" and theta = "pi/2" give exact 0 and +-1 (no 6e-17) in SX and SymPy;
    a float alpha such as 1.5707963267948966 is kept as the float it is (not snapped)."""
    path = tmp_path / "exact.toml"
    path.write_text(
        'name = "exact"\nconvention = "standard"\ngravity = [0, 0, -9.81]\n'
        '[[link]]\njoint = "revolute"\na = 0.1\nalpha = "-pi/2"\nd = 0.2\ntheta = "pi/2"\nmass = 1.0\n'
        'com = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n'
        '[[link]]\njoint = "revolute"\na = 0\nalpha = 1.5707963267948966\nd = 0\ntheta = 0\nmass = 1.0\n'
        'com = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n'
    )
    robot = load(path)
    q = ca.SX.sym("q")
    sx = link_transform(robot.links[0], "standard", q, CASADI)
    # Rx(-pi/2): rows 3 = (0, sin(alpha), cos(alpha)) = (0, -1, 0); theta = pi/2 + q: cos -> -sin(q).
    assert [str(sx[2, c]) for c in range(4)] == ["0", "-1", "0", "0.2"]
    assert str(sx[0, 0]) == str(-ca.sin(q))
    symbolic = link_transform(robot.links[0], "standard", sp.Symbol("q"), SYMPY)
    assert list(symbolic[2, :]) == [0, -1, 0, sp.Float(0.2)]
    assert symbolic[0, 0] == -sp.sin(sp.Symbol("q"))
    rounded = link_transform(robot.links[1], "standard", 0.0, CASADI)
    assert 0 < abs(float(rounded[1, 1])) < 1e-16  # cos(1.5707963267948966) = 6.1e-17, kept


def mixed_robot(convention: str) -> Robot:
    """Three joints, one prismatic, generic constants: every derivative rule is exercised."""
    links = (
        numeric_link("revolute", 0.3, 0.4, 0.2, 0.1),
        numeric_link("prismatic", -0.2, -1.1, 0.5, 0.7),
        numeric_link("revolute", 0.15, 0.9, -0.3, -0.4),
    )
    return Robot(f"mixed_{convention}", convention, (0.0, 0.0, -9.81), links, Path("<test>"), "")


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_u_matrices_are_sympy_derivatives(convention):
    """U_ij = d ^0T_i/dq_j (eq. 6) and U_ijk = d^2 ^0T_i/dq_j dq_k (eq. 15), zero above i."""
    robot = mixed_robot(convention)
    q = sp.Matrix(sp.symbols("q1:4", real=True))
    kinematics = Kinematics(robot, q, SYMPY)
    point = {symbol: value for symbol, value in zip(q, (0.3, -0.6, 1.2))}

    def close(a: sp.Matrix, b: sp.Matrix) -> None:
        np.testing.assert_allclose(np.array(a.subs(point), dtype=float), np.array(b.subs(point), dtype=float),
                                   rtol=0, atol=1e-13)

    for i in range(1, 4):
        pose = kinematics.forward(i)
        for j in range(1, 4):
            close(kinematics.U(i, j), pose.diff(q[j - 1]))
            for k in range(1, 4):
                close(kinematics.U2(i, j, k), pose.diff(q[j - 1], q[k - 1]))


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_u_matrices_are_casadi_jacobians_on_wam(convention):
    """The same identities on the 7-DOF WAM table (read as both conventions), CasADi SX."""
    wam = load("wam7")
    robot = Robot("wam_" + convention, convention, wam.gravity, wam.links, wam.source, wam.sha256)
    q = ca.SX.sym("q", 7)
    kinematics = Kinematics(robot, q, CASADI)
    value = np.random.default_rng(1).uniform(-2, 2, 7)
    for i in (2, 5, 7):
        pose = ca.vec(kinematics.forward(i))
        first = ca.jacobian(pose, q)
        for j in range(1, 8):
            np.testing.assert_allclose(
                evaluate(ca.substitute(ca.vec(kinematics.U(i, j)), q, value)).ravel(),
                evaluate(ca.substitute(first[:, j - 1], q, value)).ravel(), rtol=0, atol=1e-14)
            second = ca.jacobian(first[:, j - 1], q)
            for k in range(1, 8):
                np.testing.assert_allclose(
                    evaluate(ca.substitute(ca.vec(kinematics.U2(i, j, k)), q, value)).ravel(),
                    evaluate(ca.substitute(second[:, k - 1], q, value)).ravel(), rtol=0, atol=1e-14)


def test_coriolis_is_the_christoffel_form_on_wam():
    """Eq. 21 (corrected) equals V = Mdot qd - 1/2 d/dq (qd^T M qd), M from eq. 20, with the
    derivatives taken by CasADi; to 1e-10 relative at random states."""
    robot = load("wam7")
    q, qd = ca.SX.sym("q", 7), ca.SX.sym("qd", 7)
    kinematics = Kinematics(robot, q, CASADI)
    mass = trace.mass_matrix(robot, q, None, CASADI, kinematics)
    coriolis = trace.coriolis(robot, q, qd, None, CASADI, kinematics)
    christoffel = ca.jtimes(mass, q, qd) @ qd - 0.5 * ca.gradient(ca.bilin(mass, qd, qd), q)
    function = ca.Function("v", [q, qd], [coriolis, christoffel])
    rng = np.random.default_rng(2)
    for _ in range(5):
        v, reference = (np.array(x).ravel() for x in function(rng.uniform(-3, 3, 7), rng.uniform(-3, 3, 7)))
        assert np.linalg.norm(v - reference) <= 1e-10 * np.linalg.norm(reference)


def test_symbolic_parameters_match_numbers():
    """The trace formulas are linear in p: an SX parameter vector evaluated at the file's numbers
    gives the numeric result."""
    robot = load("wam7")
    q, qd, qdd, p = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("qdd", 7), ca.SX.sym("p", 70)
    symbolic = ca.Function("s", [q, qd, qdd, p], [trace.inverse_dynamics(robot, q, qd, qdd, p, CASADI)])
    numeric = ca.Function("n", [q, qd, qdd], [trace.inverse_dynamics(robot, q, qd, qdd, None, CASADI)])
    rng = np.random.default_rng(3)
    state = [rng.uniform(-2, 2, 7) for _ in range(3)]
    expected = np.array(numeric(*state)).ravel()
    np.testing.assert_allclose(np.array(symbolic(*state, robot.standard_parameters())).ravel(), expected,
                               rtol=1e-12, atol=1e-12)
