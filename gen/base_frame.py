"""Large chains: the O(N^2) model terms M, C and Y as dot products of base-frame spatial vectors.

The recursive algorithms of gen.recursive carry each column's spatial force down the chain frame
by frame, which exploits every zero of the DH geometry but makes O(N^2) straight-line code: at
48 DOF M alone is tens of thousands of instructions, more than an instruction cache holds. Here
every joint's quantities are instead expressed once in the base frame (O(N) work: the joint axes
S_k and the per-joint forces), and the O(N^2) entries are dot products of them, which the emitted
C computes in a loop (gen.emit.loops) whose code does not grow with N:

- M_kj = S_k . F_j (k <= j), F_j = IC_j S_j the composite body's force for a unit qdd_j
  (Featherstone, "Rigid Body Dynamics Algorithms", 2008, sec. 6.2, in base coordinates), plus
  the rotor inertias on the diagonal;
- C_kj = S_k . T_j (k <= j) and C_jk = Sdot_k . F_j + S_k . W_j (k < j), the Christoffel form
  of gen.recursive.coriolis_matrix (Echeandia and Wensing, 2021) with T_j, W_j, F_j and the axis
  rates Sdot_k in the base frame;
- Y_j,(i,c) = S_j . W_ic (j <= i, zero for j > i), W_ic the wrench of body i per unit of its
  c-th standard parameter (the Jacobian of its Newton-Euler wrench in its parameters), and the
  drive parameters' columns as they are.

S_k = (z_k, o_k x z_k) for a revolute joint, (0, z_k) for a prismatic one (angular part first),
z_k and o_k joint k's axis and frame origin in the base frame; a dot product of a motion and a
force is angular . moment + linear . force. `factors` builds, for one of these terms, the
CasADi expressions of its factors (6 x N or 6 x 10N arrays, row-major, one column per joint),
which gen.emit translates like any Function and follows with the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca

from gen.recursive import (ZERO, Force, Inertia, JointState, Motion, Vec, _axis_force, add, composite_inertias,
                           coriolis_forces, cross, link_wrenches)

LOOP_FROM = {"mass_matrix": 20, "coriolis_matrix": 16, "regressor": 10}
"""The smallest DOF at which each term is emitted in its base-frame form, by measurement
(`python -m gen.bench --crossover`, README Performance): below it the straight-line recursive
form executes fewer instructions."""


def looped(quantity: str, ndof: int) -> bool:
    """True if `quantity` of an `ndof`-DOF chain is emitted in its base-frame form."""
    return ndof >= LOOP_FROM.get(quantity, ndof + 1)


@dataclass(frozen=True)
class Frame:
    """A frame in the base frame: its rotation (columns: its axes) and its origin."""

    axes: tuple[Vec, Vec, Vec]
    origin: Vec

    def rotate(self, v: Vec) -> Vec:
        """R v."""
        x, y, z = self.axes
        return tuple(x[r] * v[0] + y[r] * v[1] + z[r] * v[2] for r in range(3))  # type: ignore[return-value]

    def force(self, moment: Vec, force: Vec) -> Force:
        """A spatial force given in this frame (about its origin), in the base frame (about its origin)."""
        rotated = self.rotate(force)
        return add(self.rotate(moment), cross(self.origin, rotated)), rotated

    def motion(self, angular: Vec, linear: Vec) -> Motion:
        """A spatial motion given in this frame (at its origin), in the base frame (at its origin)."""
        rotated = self.rotate(angular)
        return rotated, add(self.rotate(linear), cross(self.origin, rotated))


def frames(states: Sequence[JointState]) -> list[Frame]:
    """Every joint frame in the base frame: ^0R_k = ^0R_{k-1} Rx(alpha_k) Rz(theta_k),
    o_k = o_{k-1} + ^0R_{k-1} p_k."""
    result = []
    axes: tuple[Vec, Vec, Vec] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    origin: Vec = ZERO
    for state in states:
        parent = Frame(axes, origin)
        origin = add(origin, parent.rotate(state.p))
        axes = tuple(parent.rotate(state.to_parent(unit)) for unit in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                                        (0.0, 0.0, 1.0)))  # type: ignore[assignment]
        result.append(Frame(axes, origin))
    return result


def axis(state: JointState, frame: Frame) -> Motion:
    """S_k in the base frame."""
    z = frame.axes[2]
    return (z, cross(frame.origin, z)) if state.joint.revolute else (ZERO, z)


def columns(vectors: Sequence[tuple[Vec, Vec]]) -> ca.SX:
    """6 x len(vectors): column k the spatial vector k, angular (or moment) part first."""
    return ca.horzcat(*[ca.vertcat(*vector[0], *vector[1]) for vector in vectors])


def mass_matrix_factors(states: Sequence[JointState], bodies: Sequence[Inertia],
                        rotor: Sequence[Any] | None) -> dict[str, ca.SX]:
    """S (6 x N), F (6 x N) and, with rotor inertias (not all folded into the bodies), the
    diagonal addition D (N) of M_kj = S_k . F_j + [k = j] D_j."""
    composite = composite_inertias(states, bodies)
    placed = frames(states)
    forces = [frame.force(*_axis_force(state, body)) for state, frame, body in zip(states, placed, composite)]
    factors = {"S": columns([axis(state, frame) for state, frame in zip(states, placed)]), "F": columns(forces)}
    if rotor is not None and not all(isinstance(value, float) and value == 0.0 for value in rotor):
        factors["D"] = ca.vertcat(*rotor)
    return factors


def coriolis_matrix_factors(states: Sequence[JointState], bodies: Sequence[Inertia],
                            qd: Sequence[Any]) -> dict[str, ca.SX]:
    """S, Sdot (the axis rates), F (F_j / 2), Q (Q_j / 2) and G (g_j / 2), each 6 x N in the base
    frame, of C_kj = S_k . (Q_j + G_j) (k <= j), C_jk = 2 Sdot_k . F_j + S_k . (Q_j - G_j) (k < j)."""
    forces, rates = coriolis_forces(states, bodies, qd)
    placed = frames(states)
    return {"S": columns([axis(state, frame) for state, frame in zip(states, placed)]),
            "Sdot": columns([frame.motion(*rate) for frame, rate in zip(placed, rates)]),
            "F": columns([frame.force(*force[0]) for frame, force in zip(placed, forces)]),
            "Q": columns([frame.force(*force[1]) for frame, force in zip(placed, forces)]),
            "G": columns([frame.force(*force[2]) for frame, force in zip(placed, forces)])}


def regressor_factors(states: Sequence[JointState], parameters: ca.SX, bodies: Sequence[Inertia],
                      qd: Sequence[Any], qdd: Sequence[Any], gravity: Vec, drive_columns: ca.SX) -> dict[str, ca.SX]:
    """S (6 x N), W (6 x 10N: column 10 i + c the base-frame wrench of body i per unit of its c-th
    standard parameter) and Yd (N x the drive parameters: Y's last columns), of
    Y_j,(i,c) = S_j . W_ic for j <= i, 0 for j > i. `bodies` are the links' (ungrouped) inertias
    in the internal frames as linear functions of the symbols `parameters` (10 per link)."""
    placed = frames(states)
    wrenches = [frame.force(*wrench) for frame, wrench in zip(placed, link_wrenches(states, bodies, qd, qdd, gravity))]
    blocks = [ca.jacobian(ca.vertcat(*moment, *force), parameters[10 * i:10 * (i + 1)])
              for i, (moment, force) in enumerate(wrenches)]
    return {"S": columns([axis(state, frame) for state, frame in zip(states, placed)]), "W": ca.horzcat(*blocks),
            "Yd": drive_columns}
