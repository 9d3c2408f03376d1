"""Forward dynamics on CasADi SX: qdd = M(q)^-1 (tau - V(q, qd) - G(q)) and M^-1, from the
generated M factorised as M = L^T D L (Featherstone's LTDL).

Why a factorisation of M rather than an emitted articulated-body algorithm (ABA): the
generator already emits M with the customised composite-rigid-body algorithm and the bias
V + G with the customised Newton-Euler algorithm (gen.recursive), both in link frames where
the DH structure makes most products exact zeros and ones; the factorisation and the two
triangular solves add n^3/6 + n^2 multiplications and n reciprocals. An ABA carries 6x6
articulated inertias from the tip to the base, each a dense symmetric matrix after its first
projection, whose exact zeros the DH frames cannot keep. The op counts of both on every
shipped robot are printed by `python -m gen.forward_dynamics` (README, Model terms).

LTDL (Featherstone, "Efficient factorization of the joint-space inertia matrix for branched
kinematic trees", IJRR 24(6), 2005, and "Rigid Body Dynamics Algorithms", 2008, sec. 6.5): for
a tree with parent array lambda, the factorisation fills no entry outside the nonzero pattern
of M, which is the pattern of the ancestors of each joint; a serial chain's lambda(i) = i - 1
makes that the whole lower triangle. On SX, entries of M that are exact zeros (a planar arm's,
a SCARA's) stay zeros through the elimination: SX folds 0 * x and x - 0, so the structure of
the robot at hand is exploited without a symbolic analysis.

Everything is written on lists of SX scalars (or floats), like gen.recursive.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

Scalar = Any  # ca.SX scalar or float


@dataclass(frozen=True)
class Factorisation:
    """M = L^T D L: `lower[i][j]` (j < i) the strictly lower entries of the unit lower-triangular
    L, `inverse_diagonal[i]` = 1 / D_i."""

    lower: tuple[tuple[Scalar, ...], ...]
    inverse_diagonal: tuple[Scalar, ...]

    @property
    def size(self) -> int:
        """n, the order of M."""
        return len(self.inverse_diagonal)


def ltdl(mass_matrix: Sequence[Sequence[Scalar]]) -> Factorisation:
    """Featherstone's LTDL factorisation of the symmetric positive-definite M of a serial chain
    (RBDA, Table 6.3, lambda(i) = i - 1): eliminate from the tip, k = n-1 .. 0, each row of L
    scaled by the reciprocal of D_k (n reciprocals in all, no division elsewhere)."""
    n = len(mass_matrix)
    h = [[mass_matrix[i][j] for j in range(i + 1)] for i in range(n)]  # lower triangle
    inverse = [0.0] * n
    for k in reversed(range(n)):
        inverse[k] = 1.0 / h[k][k]
        for i in reversed(range(k)):
            a = h[k][i] * inverse[k]
            for j in range(i + 1):
                h[i][j] = h[i][j] - a * h[k][j]
            h[k][i] = a
    return Factorisation(tuple(tuple(row[:i]) for i, row in enumerate(h)), tuple(inverse))


def solve(factors: Factorisation, b: Sequence[Scalar]) -> list[Scalar]:
    """x = M^-1 b from M = L^T D L: L^T y = b (tip to base), z = D^-1 y, L x = z (base to tip)
    (Featherstone 2005, Table 2)."""
    x = list(b)
    for i in reversed(range(factors.size)):
        for j in range(i):
            x[j] = x[j] - factors.lower[i][j] * x[i]
    x = [value * inverse for value, inverse in zip(x, factors.inverse_diagonal)]
    for i in range(factors.size):
        for j in range(i):
            x[i] = x[i] - factors.lower[i][j] * x[j]
    return x


def inverse(factors: Factorisation) -> list[list[Scalar]]:
    """M^-1 = L^-1 D^-1 L^-T, symmetric: L^-1 by forward substitution (unit lower triangular,
    column by column), then the upper triangle of L^-1 D^-1 L^-T mirrored; n^3/3 + O(n^2)
    multiplications."""
    n = factors.size
    lower = factors.lower
    l_inverse: list[list[Scalar]] = [[0.0] * n for _ in range(n)]  # row i, column c <= i
    for c in range(n):
        l_inverse[c][c] = 1.0
        for i in range(c + 1, n):
            total: Scalar = -lower[i][c]
            for j in range(c + 1, i):
                total = total - lower[i][j] * l_inverse[j][c]
            l_inverse[i][c] = total
    scaled = [[l_inverse[i][k] * factors.inverse_diagonal[k] for k in range(i + 1)] for i in range(n)]
    result: list[list[Scalar]] = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            total = scaled[i][0] * l_inverse[j][0]
            for k in range(1, i + 1):
                total = total + scaled[i][k] * l_inverse[j][k]
            result[i][j] = result[j][i] = total
    return result


def forward_dynamics(mass_matrix: Sequence[Sequence[Scalar]], bias: Sequence[Scalar],
                     tau: Sequence[Scalar]) -> tuple[list[Scalar], Factorisation]:
    """qdd = M^-1 (tau - bias), bias = V + G (the inverse dynamics at qdd = 0), and the
    factorisation of M it used."""
    factors = ltdl(mass_matrix)
    return solve(factors, [t - b for t, b in zip(tau, bias)]), factors
