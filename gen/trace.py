"""The reference dynamics: the thesis' Euler-Lagrange trace formulas (eqs. 4-22), literally.

tau = M(q) qdd + V(q, qd) + G(q)  (eq. 1), with, for n, j = 1..N (1-based as in the thesis):

- M_nj = sum_{i=max(n,j)..N} Tr(U_ij J_i U_in^T)                                     (eq. 20)
- V_n  = sum_{i=n..N} sum_{j=1..i} sum_{k=1..i} Tr(U_ijk J_i U_in^T) qd_j qd_k        (eq. 21,
  CORRECTED: the printed eq. 21 garbles the indices; this is the form that follows from eq. 17)
- G_n  = -sum_{i=n..N} m_i g^T U_in ^ic_i                                              (eq. 22,
  CORRECTED sign: g is the gravitational acceleration (pointing down, homogeneous
  (gx, gy, gz, 0)), so P = -sum m_i g^T ^0T_i ^ic_i; the thesis' g points up)

J_i is the pseudo-inertia of eq. 5, CORRECTED: second moments about the frame-i origin,
J_i = integral of r r^T dm (see `pseudo_inertia`).

Everything is linear in the 10 standard parameters per link (Robot.standard_parameters()
order), so `p` may hold numbers or symbols (SymPy symbols, CasADi SX). This is O(N^4) and is the
reference the emitted recursive model is tested against, not what is emitted.
"""

from __future__ import annotations

from typing import Any, Sequence

from gen.kinematics import Kinematics
from gen.robot import PARAMETERS_PER_LINK, Robot
from gen.symbolic import Backend


def pseudo_inertia(parameters: Sequence[Any], backend: Backend) -> Any:
    """J_i of eq. 5 (corrected) from one link's 10 standard parameters
    [m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (inertia tensor about the frame origin):

        J = [[Sxx, Sxy, Sxz, m cx], [Sxy, Syy, Syz, m cy], [Sxz, Syz, Szz, m cz], [m cx, m cy, m cz, m]]

    with the second moments Sxx = int x^2 dm = (-Ixx + Iyy + Izz)/2 (and cyclically) and
    Sxy = int x y dm = -Ixy (the tensor's product of inertia is minus the integral)."""
    m, mx, my, mz, ixx, ixy, iyy, ixz, iyz, izz = parameters
    sxx, syy, szz = (-ixx + iyy + izz) / 2, (ixx - iyy + izz) / 2, (ixx + iyy - izz) / 2
    return backend.matrix([
        [sxx, -ixy, -ixz, mx],
        [-ixy, syy, -iyz, my],
        [-ixz, -iyz, szz, mz],
        [mx, my, mz, m],
    ])


def _link_parameters(robot: Robot, p: Any) -> list[list[Any]]:
    """p split per link; p = None means the robot file's own numbers."""
    if p is None:
        p = robot.standard_parameters()
    size = PARAMETERS_PER_LINK * robot.ndof
    if (p.numel() if hasattr(p, "numel") else len(p)) != size:
        raise ValueError(f"{robot.name}: p must hold {size} standard parameters")
    return [[p[PARAMETERS_PER_LINK * i + k] for k in range(PARAMETERS_PER_LINK)] for i in range(robot.ndof)]


def _pseudo_inertias(robot: Robot, p: Any, backend: Backend) -> list[Any]:
    return [pseudo_inertia(link, backend) for link in _link_parameters(robot, p)]


def _trace_product(a: Any, j: Any, b: Any) -> Any:
    """Tr(A J B^T) = sum_rc (A J)_rc B_rc, without forming the full product."""
    aj = a @ j
    return sum(aj[r, c] * b[r, c] for r in range(4) for c in range(4))


def _kinematics(robot: Robot, q: Any, backend: Backend, kinematics: Kinematics | None) -> Kinematics:
    return kinematics if kinematics is not None else Kinematics(robot, q, backend)


def mass_matrix(robot: Robot, q: Any, p: Any, backend: Backend, kinematics: Kinematics | None = None) -> Any:
    """M(q), N x N, eq. 20 (symmetric: the upper triangle is computed and mirrored).
    p = None uses the robot file's own parameters; `kinematics` reuses products already built."""
    kin = _kinematics(robot, q, backend, kinematics)
    inertias = _pseudo_inertias(robot, p, backend)
    n_dof = robot.ndof
    entries = [[None] * n_dof for _ in range(n_dof)]
    for n in range(1, n_dof + 1):
        for j in range(n, n_dof + 1):
            value = sum(_trace_product(kin.U(i, j), inertias[i - 1], kin.U(i, n)) for i in range(j, n_dof + 1))
            entries[n - 1][j - 1] = entries[j - 1][n - 1] = value
    return backend.matrix(entries)


def coriolis(robot: Robot, q: Any, qd: Any, p: Any, backend: Backend,
             kinematics: Kinematics | None = None) -> Any:
    """V(q, qd), N x 1, eq. 21 as corrected in the errata.

    The double sum over j, k is taken inside the trace (the trace is linear):
    V_n = sum_{i>=n} Tr(A_i J_i U_in^T) with A_i = sum_{j,k<=i} U_ijk qd_j qd_k, and U_ijk = U_ikj."""
    kin = _kinematics(robot, q, backend, kinematics)
    inertias = _pseudo_inertias(robot, p, backend)
    n_dof = robot.ndof
    accelerations = []
    for i in range(1, n_dof + 1):
        total = backend.zeros(4, 4)
        for j in range(1, i + 1):
            total = total + kin.U2(i, j, j) * (qd[j - 1] * qd[j - 1])
            for k in range(j + 1, i + 1):
                total = total + kin.U2(i, j, k) * (2 * qd[j - 1] * qd[k - 1])
        accelerations.append(total)
    return backend.matrix([
        [sum(_trace_product(accelerations[i - 1], inertias[i - 1], kin.U(i, n)) for i in range(n, n_dof + 1))]
        for n in range(1, n_dof + 1)
    ])


def gravity(robot: Robot, q: Any, p: Any, backend: Backend, kinematics: Kinematics | None = None) -> Any:
    """G(q), N x 1, eq. 22 with the corrected sign: G_n = -sum_{i>=n} g^T U_in (m_i ^ic_i),
    where m_i ^ic_i = (m cx, m cy, m cz, m) is the last column of J_i and g = (gx, gy, gz, 0) is
    robot.gravity, the gravitational acceleration."""
    kin = _kinematics(robot, q, backend, kinematics)
    moments = [[m_cx, m_cy, m_cz, m] for m, m_cx, m_cy, m_cz, *_ in _link_parameters(robot, p)]
    return backend.matrix([
        [-sum(
            g_r * sum(kin.U(i, n)[r, c] * moments[i - 1][c] for c in range(4))
            for i in range(n, robot.ndof + 1)
            for r, g_r in enumerate(robot.gravity)
        )]
        for n in range(1, robot.ndof + 1)
    ])


def inverse_dynamics(robot: Robot, q: Any, qd: Any, qdd: Any, p: Any, backend: Backend) -> Any:
    """tau = M(q) qdd + V(q, qd) + G(q), N x 1 (eq. 1 / eq. 17)."""
    kin = Kinematics(robot, q, backend)
    m = mass_matrix(robot, q, p, backend, kin)
    acceleration = backend.matrix([[qdd[j]] for j in range(robot.ndof)])
    return m @ acceleration + coriolis(robot, q, qd, p, backend, kin) + gravity(robot, q, p, backend, kin)

