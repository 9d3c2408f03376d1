"""Kinematics: forward kinematics ^0T_i (thesis eq. 9) and its first and second joint
derivatives U_ij (eq. 6) and U_ijk (eq. 15), built from the link transforms of gen.geometry.

Derivatives come from the operator Lambda of the joint (eq. 7 revolute, eq. 8 prismatic)
placed at the frame whose z axis the joint moves along, its *axis frame*:
- standard DH (thesis, Spong): joint j moves along z_{j-1}, so U_ij = ^0T_{j-1} Lambda_j ^{j-1}T_i;
- modified DH (Craig, ^{j-1}T_j = Rx Tx Rz(theta_j) Tz(d_j)): joint j moves along z_j of frame j
  itself, so U_ij = ^0T_j Lambda_j ^jT_i.
Second derivatives follow the same rule for each of the two joints (eq. 15).

Indices are the thesis' 1-based link/joint numbers; frame 0 is the base. Everything is generic
over gen.symbolic back-ends (SymPy matrices and CasADi SX both support `@`).
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

from gen.geometry import link_transforms
from gen.robot import Robot
from gen.symbolic import Backend

REVOLUTE_LAMBDA = ((0, -1, 0, 0), (1, 0, 0, 0), (0, 0, 0, 0), (0, 0, 0, 0))  # eq. 7
PRISMATIC_LAMBDA = ((0, 0, 0, 0), (0, 0, 0, 0), (0, 0, 0, 1), (0, 0, 0, 0))  # eq. 8


def axis_frame(convention: str, j: int) -> int:
    """The frame whose z axis joint j (1-based) turns about or slides along."""
    return j - 1 if convention == "standard" else j


class Kinematics:
    """Transforms and their joint derivatives of one robot at one joint vector q, each
    product computed once and cached (the trace formulas of gen.trace reuse them O(N^4) times).
    """

    def __init__(self, robot: Robot, q: Any, backend: Backend):
        self.robot, self.q, self.backend = robot, q, backend
        self.ndof = robot.ndof
        self.link_transforms = link_transforms(robot, q, backend)  # ^{i-1}T_i, i = 1..N
        self._transforms: dict[tuple[int, int], Any] = {}
        self._left: dict[int, Any] = {}
        self._left2: dict[tuple[int, int], Any] = {}
        self._u: dict[tuple[int, int], Any] = {}
        self._u2: dict[tuple[int, int, int], Any] = {}

    @cached_property
    def _identity(self) -> Any:
        return self.backend.matrix([[self.backend.constant(float(r == c)) for c in range(4)] for r in range(4)])

    @cached_property
    def _lambdas(self) -> tuple[Any, ...]:
        """Lambda_j for j = 1..N (eq. 7 or 8), at index j - 1."""
        constant = self.backend.constant
        revolute, prismatic = (
            self.backend.matrix([[constant(float(v)) for v in row] for row in rows])
            for rows in (REVOLUTE_LAMBDA, PRISMATIC_LAMBDA)
        )
        return tuple(revolute if link.revolute else prismatic for link in self.robot.links)

    def transform(self, i: int, k: int) -> Any:
        """^iT_k for 0 <= i <= k <= N (eq. 9 when i = 0); ^iT_i is the identity."""
        if not 0 <= i <= k <= self.ndof:
            raise IndexError(f"transform({i}, {k}) needs 0 <= i <= k <= {self.ndof}")
        if i == k:
            return self._identity
        if k == i + 1:
            return self.link_transforms[i]
        key = (i, k)
        if key not in self._transforms:
            self._transforms[key] = self.transform(i, k - 1) @ self.link_transforms[k - 1]
        return self._transforms[key]

    def forward(self, i: int) -> Any:
        """^0T_i, the pose of link frame i in the base frame (eq. 9)."""
        return self.transform(0, i)

    def _axis(self, j: int) -> int:
        return axis_frame(self.robot.convention, j)

    def _left_factor(self, j: int) -> Any:
        """^0T_{a(j)} Lambda_j, the part of U_ij that does not depend on i."""
        if j not in self._left:
            self._left[j] = self.forward(self._axis(j)) @ self._lambdas[j - 1]
        return self._left[j]

    def _left_factor2(self, j: int, k: int) -> Any:
        """^0T_{a(j)} Lambda_j ^{a(j)}T_{a(k)} Lambda_k for j <= k."""
        key = (j, k)
        if key not in self._left2:
            self._left2[key] = self._left_factor(j) @ self.transform(self._axis(j), self._axis(k)) @ self._lambdas[k - 1]
        return self._left2[key]

    def U(self, i: int, j: int) -> Any:
        """U_ij = d ^0T_i / d q_j (eq. 6); zero for j > i."""
        if j > i:
            return self.backend.zeros(4, 4)
        key = (i, j)
        if key not in self._u:
            self._u[key] = self._left_factor(j) @ self.transform(self._axis(j), i)
        return self._u[key]

    def U2(self, i: int, j: int, k: int) -> Any:
        """U_ijk = d^2 ^0T_i / (d q_j d q_k) (eq. 15), symmetric in j and k; zero if j or k > i."""
        if j > i or k > i:
            return self.backend.zeros(4, 4)
        j, k = min(j, k), max(j, k)
        key = (i, j, k)
        if key not in self._u2:
            self._u2[key] = self._left_factor2(j, k) @ self.transform(self._axis(k), i)
        return self._u2[key]


def forward_kinematics(robot: Robot, q: Any, backend: Backend) -> list[Any]:
    """[^0T_1, ..., ^0T_N] at joint vector q (eq. 9)."""
    kinematics = Kinematics(robot, q, backend)
    return [kinematics.forward(i) for i in range(1, robot.ndof + 1)]
