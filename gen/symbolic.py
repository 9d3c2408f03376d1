"""The two symbolic back-ends the derivation runs on: SymPy (exact closed forms for small
robots) and CasADi SX (large expression graphs, code generation).

Geometry, kinematics and dynamics are written once against :class:`Backend`; constants arrive
as exact SymPy numbers and are converted by `constant`, so multiples of pi/2 give exact 0 and 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import casadi as ca
import sympy as sp


@dataclass(frozen=True)
class Backend:
    """The operations the derivation needs: matrices from rows, zeros, sin/cos, a constant from
    an exact SymPy number, a column of symbols `prefix1..prefixN`, and the trace."""

    name: str
    matrix: Callable[[Sequence[Sequence[Any]]], Any]
    zeros: Callable[[int, int], Any]
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    constant: Callable[[sp.Expr | float], Any]
    symbols: Callable[[str, int], Any]
    trace: Callable[[Any], Any]


def _sx_matrix(rows: Sequence[Sequence[Any]]) -> ca.SX:
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def _sympy_constant(value: sp.Expr | float) -> sp.Expr:
    return sp.nsimplify(value) if isinstance(value, float) and value in (0.0, 1.0, -1.0) else sp.sympify(value)


SYMPY = Backend(
    name="sympy",
    matrix=lambda rows: sp.Matrix(rows),
    zeros=lambda n, m: sp.zeros(n, m),
    sin=sp.sin,
    cos=sp.cos,
    constant=_sympy_constant,
    symbols=lambda prefix, n: sp.Matrix(sp.symbols(f"{prefix}1:{n + 1}", real=True)),
    trace=lambda a: a.trace(),
)

CASADI = Backend(
    name="casadi",
    matrix=_sx_matrix,
    zeros=lambda n, m: ca.SX.zeros(n, m),
    sin=ca.sin,
    cos=ca.cos,
    constant=lambda value: float(value),
    symbols=lambda prefix, n: ca.SX.sym(prefix, n),
    trace=ca.trace,
)
