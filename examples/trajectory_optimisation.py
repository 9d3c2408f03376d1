"""A minimum-torque point-to-point move of the WAM in 1 s, solved by IPOPT through the generated
CasADi functions.

    python examples/trajectory_optimisation.py [--generated generated/wam7] [--coefficients 6]

The arm starts and ends at rest, from trajectory A's held pose to another pose, in T = 1 s,
every joint within the robot file's limits and every torque within its effort. The cost is
int_0^T sum_i (tau_i / effort_i)^2 dt, each joint's torque relative to what its drive delivers
(the plain int |tau|^2 dt is dominated by the shoulder and lets the optimum whip the wrist,
whose drives are 10-60 times weaker, against its limits).

The path is smooth by construction: per joint j,
    q_j(t) = a_j + (b_j - a_j) pol5(t / T) + s^2 (1 - s)^2 sum_m c_jm P_m(2 s - 1),   s = t / T,
pol5 the thesis' quintic blend (eq. 180), P_m the Legendre polynomials, so that every choice
of the coefficients c (the unknowns, 7 x K) is a rest-to-rest move from a to b. The torque is
the generated inverse dynamics of the path, tau = ID(q, qd, qdd) (NAME_inverse_dynamics.casadi),
exact at every instant: the dynamics are not transcribed, so there is no defect between the
planned path and the torque that produces it. The cost and the limits are imposed at the
QUADRATURE Gauss-Legendre nodes of [0, T] (both ends, the start and the goal, are checked
against the limits first; the path is at rest there). IPOPT (shipped with
CasADi) gets exact first and second derivatives, CasADi's algorithmic differentiation of the
generated SX Function.

`solve()` returns the solution; tests/test_trajectory_optimisation.py runs it and checks it
with the compiled C: the generated forward dynamics, driven by the optimal torque, gives the
path's acceleration back at every node, and the optimum costs less than the quintic move.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.polynomial import legendre

from gen.robot import load

START = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)  # rad: trajectory A's held pose (thesis eqs. 181-187)
GOAL = (0.8, 0.3, -0.4, 1.9, 0.3, 0.5, 0.6)  # rad
DURATION = 1.0  # s
COEFFICIENTS = 6  # K: Legendre polynomials per joint on top of the quintic
QUADRATURE = 32  # Gauss-Legendre nodes
TOLERANCE = 1e-10  # IPOPT's, also of the limits' violation


@dataclass(frozen=True)
class PathFamily:
    """A rest-to-rest path family: q(t) = base(t) + c @ basis(t) per joint (module docstring),
    with the values and first two time derivatives of base and basis at given times."""

    base: tuple[np.ndarray, np.ndarray, np.ndarray]  # (times x N) each: q, qd, qdd of the quintic move
    basis: tuple[np.ndarray, np.ndarray, np.ndarray]  # (K x times) each: the perturbations and their rates

    @classmethod
    def at(cls, times: np.ndarray, start, goal, duration: float, coefficients: int) -> "PathFamily":
        s = np.asarray(times, dtype=float) / duration
        blend = (s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2), 30.0 * s ** 2 * (1.0 - s) ** 2 / duration,
                 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / duration ** 2)
        move = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
        base = (np.asarray(start) + np.outer(blend[0], move), np.outer(blend[1], move), np.outer(blend[2], move))
        window = np.polynomial.Polynomial([0.0, 0.0, 1.0, -2.0, 1.0])  # s^2 (1 - s)^2
        rows: list[list[np.ndarray]] = [[], [], []]
        for m in range(coefficients):
            shape = window * np.polynomial.Polynomial(legendre.leg2poly(np.eye(coefficients)[m]))(
                np.polynomial.Polynomial([-1.0, 2.0]))
            for order in range(3):
                rows[order].append(shape.deriv(order)(s) / duration ** order)
        return cls(base, tuple(np.array(row) for row in rows))

    def evaluate(self, c):
        """(q, qd, qdd) at the times, N x times each, for coefficients c (N x K, numbers or SX/MX)."""
        return tuple(base.T + c @ basis for base, basis in zip(self.base, self.basis))


@dataclass(frozen=True)
class Solution:
    """The optimal move at the quadrature nodes `time`: q, qd, qdd and tau (nodes x N_DOF); the
    coefficients c (N_DOF x K); the cost int sum_i (tau_i / effort_i)^2 dt [s] and that of the
    quintic move (c = 0) by the same quadrature; IPOPT's return status and iteration count."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    coefficients: np.ndarray
    cost: float
    quintic_cost: float
    status: str
    iterations: int


def solve(folder: Path, start=START, goal=GOAL, duration: float = DURATION, coefficients: int = COEFFICIENTS,
          verbose: bool = False) -> Solution:
    """The minimum-torque move of the robot whose generated folder is `folder` (module docstring)."""
    folder = Path(folder)
    inverse_dynamics = ca.Function.load(str(folder / f"{folder.name}_inverse_dynamics.casadi"))
    robot = load(folder.name.split("_")[0])
    n = robot.ndof
    low, high = (np.array([link.limits[k] for link in robot.links])[:, None] for k in (0, 1))
    effort = np.array([link.effort for link in robot.links])[:, None]
    nodes, weights = legendre.leggauss(QUADRATURE)
    times, weights = duration * (nodes + 1.0) / 2.0, duration * weights / 2.0
    path = PathFamily.at(times, start, goal, duration, coefficients)
    for name, pose in (("start", start), ("goal", goal)):
        if not np.all((low[:, 0] <= pose) & (np.asarray(pose) <= high[:, 0])):
            raise ValueError(f"{name}: {list(pose)} is outside the joint limits of {robot.source.name}")
    torque = inverse_dynamics.map(QUADRATURE)

    def cost_of(c):
        return ca.sum2(ca.sum1((torque(*path.evaluate(c)) / effort) ** 2) * weights[None, :])

    opti = ca.Opti()
    c = opti.variable(n, coefficients)
    q, qd, qdd = path.evaluate(c)
    tau = torque(q, qd, qdd)
    cost = cost_of(c)
    opti.minimize(cost)
    opti.subject_to(opti.bounded(low, q, high))
    opti.subject_to(opti.bounded(-effort, tau, effort))
    opti.solver("ipopt", {"print_time": verbose}, {"print_level": 5 if verbose else 0, "tol": TOLERANCE,
                                                   "constr_viol_tol": TOLERANCE})
    solution = opti.solve()
    stats = solution.stats()
    values = [np.asarray(solution.value(x)).reshape(n, QUADRATURE).T for x in (q, qd, qdd, tau)]
    quintic = float(ca.evalf(cost_of(ca.DM.zeros(n, coefficients))))
    return Solution(times, *values, np.asarray(solution.value(c)).reshape(n, coefficients),
                    float(solution.value(cost)), quintic, stats["return_status"], int(stats["iter_count"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generated", type=Path, default=Path("generated/wam7"),
                        help="the robot's generated folder (default %(default)s)")
    parser.add_argument("--coefficients", type=int, default=COEFFICIENTS,
                        help="Legendre polynomials per joint (default %(default)s)")
    args = parser.parse_args(argv)
    solution = solve(args.generated, coefficients=args.coefficients, verbose=True)
    print(f"\n{solution.status} after {solution.iterations} iterations: int sum (tau_i / effort_i)^2 dt = "
          f"{solution.cost:.6g} s (the quintic move: {solution.quintic_cost:.6g} s)")
    print("peak |tau| per joint [N m]: " + ", ".join(f"{value:.3g}" for value in np.abs(solution.tau).max(axis=0)))
    return 0 if solution.status == "Solve_Succeeded" else 1


if __name__ == "__main__":
    raise SystemExit(main())
