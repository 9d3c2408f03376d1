"""Geometry: the DH link transforms, standard (Spong, thesis eq. 10) and modified (Craig).

A revolute joint adds q to theta, a prismatic joint adds q to d. Constant angles are exact
SymPy numbers, so cos/sin of multiples of pi/2 are exact 0 and +-1; the joint angle is
expanded with the angle-sum identity so that, e.g., theta = pi/2 + q gives -sin(q), not
cos(q + 1.5707963267948966).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from gen.robot import Link, Robot
from gen.symbolic import SYMPY, Backend


def exact_cos_sin(angle: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """cos and sin of a constant angle, exact where SymPy knows the value."""
    return sp.cos(angle), sp.sin(angle)


def joint_cos_sin(link: Link, q: Any, backend: Backend) -> tuple[Any, Any]:
    """cos(theta) and sin(theta) of link i at joint value q (theta = theta_0 + q if revolute)."""
    c0, s0 = (backend.constant(v) for v in exact_cos_sin(link.theta))
    if not link.revolute:
        return c0, s0
    cq, sq = backend.cos(q), backend.sin(q)
    return _fold(cq * c0 - sq * s0, c0, s0, cq, -sq), _fold(sq * c0 + cq * s0, c0, s0, sq, cq)


def _fold(general: Any, c0: Any, s0: Any, when_zero: Any, when_quarter: Any) -> Any:
    """Keep the angle-sum expansion free of 0*x terms on back-ends that do not fold them."""
    if c0 == 1 and s0 == 0:
        return when_zero
    if c0 == 0 and s0 == 1:
        return when_quarter
    return general


def _length(value: float | sp.Expr) -> sp.Expr:
    """A DH length as a SymPy number: exact 0, a Float, or a symbol as given (a Link built
    directly with symbolic lengths, e.g. l1, l2 for a closed-form derivation)."""
    if isinstance(value, sp.Basic):
        return value
    return sp.Integer(0) if value == 0 else sp.Float(value)


def link_transform(link: Link, convention: str, q: Any, backend: Backend) -> Any:
    """The homogeneous transform ^{i-1}T_i of one DH row at joint value q (4x4)."""
    ct, st = joint_cos_sin(link, q, backend)
    ca_, sa = (backend.constant(v) for v in exact_cos_sin(link.alpha))
    a, d = backend.constant(_length(link.a)), backend.constant(_length(link.d))
    if not link.revolute:
        d = d + q
    if convention == "modified":
        # Craig (Introduction to Robotics, eq. 3.6): T = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
        return backend.matrix([
            [ct, -st, 0, a],
            [st * ca_, ct * ca_, -sa, -sa * d],
            [st * sa, ct * sa, ca_, ca_ * d],
            [0, 0, 0, 1],
        ])
    # Spong, eq. 10: T = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    return backend.matrix([
        [ct, -ca_ * st, sa * st, a * ct],
        [st, ca_ * ct, -sa * ct, a * st],
        [0, sa, ca_, d],
        [0, 0, 0, 1],
    ])


def link_transforms(robot: Robot, q: Any, backend: Backend) -> list[Any]:
    """[^0T_1, ^1T_2, ..., ^{N-1}T_N] at joint vector q."""
    return [link_transform(link, robot.convention, q[i], backend) for i, link in enumerate(robot.links)]


def constant_transform(link: Link, convention: str) -> np.ndarray:
    """^{i-1}T_i at q = 0 as floats: the DH row without its joint motion Rz(q) / Tz(q)."""
    return np.array(link_transform(link, convention, sp.Integer(0), SYMPY).evalf(17), dtype=float)
