"""Derivatives of the dynamics on CasADi SX: d tau/dq and d tau/dqd of the inverse dynamics
(d tau/dqdd = M), and d qdd/dq, d qdd/dqd of the forward dynamics (d qdd/dtau = M^-1).

Inverse dynamics. d tau/dq is the forward-mode algorithmic derivative of the customised
Newton-Euler graph of gen.recursive, one direction per joint (the SX graph is differentiated
symbolically, so the exact zeros of the DH frames stay folded and the result is exact, not a
difference quotient). d tau/dqd = 2 C(q, qd), the Christoffel-form Coriolis matrix of
gen.recursive.coriolis_matrix: V_k = sum_ij c_ijk qd_i qd_j with c_ijk = c_jik, so
dV_k/dqd_m = 2 sum_i c_imk qd_i = 2 C_km, and neither M qdd nor G (nor the drives' I_a qdd)
depends on qd (Spong, Hutchinson & Vidyasagar, "Robot Modeling and Control", 2006, sec. 7.3:
the Christoffel symbols' symmetry; C is O(N^2) by Echeandia and Wensing's algorithm, half
the operations of the forward-mode derivative along qd).

Forward dynamics (Carpentier & Mansard, "Analytical derivatives of rigid body dynamics
algorithms", RSS 2018, sec. IV-C): qdd = FD(q, qd, tau) solves ID(q, qd, qdd) = tau, so
differentiating the identity ID(q, qd, FD(q, qd, tau)) = tau gives
    d qdd/dq = -M^-1 d tau/dq,   d qdd/dqd = -M^-1 d tau/dqd,   d qdd/dtau = M^-1,
with d tau/dq, d tau/dqd the inverse dynamics' derivatives at qdd = FD(q, qd, tau). The SX
graph evaluates FD once and feeds its qdd into the differentiated Newton-Euler graph, so the
value and the derivatives share every common subexpression.
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

from gen import recursive

Scalar = Any


def inverse_dynamics_derivatives(states: Sequence[recursive.JointState], bodies: Sequence[recursive.Inertia],
                                 q: ca.SX, qd: Sequence[Scalar], qdd: Sequence[Scalar], gravity: recursive.Vec,
                                 rotor: Sequence[Scalar] | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(tau, d tau/dq, d tau/dqd) of the customised Newton-Euler algorithm (module docstring);
    `states` are of the joint symbols q."""
    torque = ca.vertcat(*recursive.inverse_dynamics(states, bodies, qd, qdd, gravity, rotor))
    twice = recursive.coriolis_matrix(states, [body.scaled(2.0) for body in bodies], qd)  # 2 C, exact for numbers
    return torque, forward_mode_jacobian(torque, q), ca.vertcat(*[ca.horzcat(*row) for row in twice])


def forward_dynamics_derivatives(acceleration: Sequence[Scalar], inverse: ca.SX, qdd: ca.SX, dtau_dq: ca.SX,
                                 dtau_dqd: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(d qdd/dq, d qdd/dqd) = -M^-1 (d tau/dq, d tau/dqd) at qdd = `acceleration` (the forward
    dynamics' value; `dtau_dq` is a graph of the symbols `qdd`, substituted by it)."""
    at_acceleration = ca.substitute(dtau_dq, qdd, ca.vertcat(*acceleration))
    negative = -inverse  # negated once, not per product
    return negative @ at_acceleration, negative @ dtau_dqd


def forward_mode_jacobian(outputs: ca.SX, inputs: ca.SX) -> ca.SX:
    """d outputs / d inputs, one forward-mode directional derivative (ca.jtimes) per input."""
    n = inputs.numel()
    seeds = ca.DM.eye(n)
    return ca.horzcat(*[ca.jtimes(outputs, inputs, seeds[:, j]) for j in range(n)])
