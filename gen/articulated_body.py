"""The articulated-body algorithm (ABA) on CasADi SX: the alternative to the factorisation of M
that gen.forward_dynamics emits, kept to compare their operation counts
(`python -m gen.articulated_body`) and as an independent check of the emitted forward dynamics
(tests/test_forward_dynamics.py).

Featherstone, "Rigid Body Dynamics Algorithms", 2008, Table 7.1, in the link frames of
gen.recursive (spatial vectors angular first; X_i the motion transform from frame i-1 to frame i,
X_i = [[E, 0], [-E [p]x, E]], E = ^iR_{i-1}, p the origin of frame i in frame i-1):

    pass 1 (base to tip): v_i = X_i v_{i-1} + S_i qd_i,  c_i = v_i x S_i qd_i,
                          IA_i = I_i,  pA_i = v_i x* I_i v_i
    pass 2 (tip to base): U_i = IA_i S_i,  D_i = S_i^T U_i (+ I_a,i, the rotor inertia),
                          u_i = tau_i - S_i^T pA_i,
                          Ia = IA_i - U_i U_i^T / D_i,  pa = pA_i + Ia c_i + U_i u_i / D_i,
                          IA_{i-1} += X_i^T Ia X_i,  pA_{i-1} += X_i^T pa
    pass 3 (base to tip): a = X_i a_{i-1} + c_i,  qdd_i = (u_i - U_i^T a) / D_i,  a_i = a + S_i qdd_i
with a_0 = (0, -g) (gravity as a base acceleration) and 6x6 SX matrices: SX folds their exact
zeros, but after the first projection IA is dense.
"""

from __future__ import annotations

import sys
from typing import Sequence

import casadi as ca

from gen import recursive
from gen.recursive import Inertia, JointState
from gen.robot import Robot


def spatial_inertia(body: Inertia) -> ca.SX:
    """The 6x6 spatial inertia about the frame origin: [[I, [h]x], [[h]x^T, m 1]]."""
    h = ca.SX(ca.vertcat(*body.h))
    rotational = ca.SX(ca.vertcat(*[ca.horzcat(*row) for row in body.tensor()]))
    return ca.vertcat(ca.horzcat(rotational, ca.skew(h)), ca.horzcat(ca.skew(h).T, body.m * ca.SX.eye(3)))


def motion_transform(state: JointState) -> ca.SX:
    """X_i: motion vectors of frame i-1 in frame i."""
    columns = [ca.vertcat(*state.to_child(tuple(1.0 if r == c else 0.0 for r in range(3)))) for c in range(3)]
    rotation = ca.horzcat(*columns)  # ^iR_{i-1}
    shift = rotation @ ca.skew(ca.SX(ca.vertcat(*state.p)))
    return ca.vertcat(ca.horzcat(rotation, ca.SX.zeros(3, 3)), ca.horzcat(-shift, rotation))


def motion_cross(v: ca.SX, m: ca.SX) -> ca.SX:
    """v x m for spatial motions."""
    return ca.vertcat(ca.cross(v[:3], m[:3]), ca.cross(v[:3], m[3:]) + ca.cross(v[3:], m[:3]))


def force_cross(v: ca.SX, f: ca.SX) -> ca.SX:
    """v x* f for a spatial motion v and force f."""
    return ca.vertcat(ca.cross(v[:3], f[:3]) + ca.cross(v[3:], f[3:]), ca.cross(v[:3], f[3:]))


def forward_dynamics(states: Sequence[JointState], bodies: Sequence[Inertia], qd: Sequence, tau: Sequence,
                     gravity: Sequence[float], rotor: Sequence | None = None) -> ca.SX:
    """qdd by the articulated-body algorithm (module docstring)."""
    n = len(states)
    axes = [ca.SX(ca.DM([0, 0, 1, 0, 0, 0] if state.joint.revolute else [0, 0, 0, 0, 0, 1])) for state in states]
    transforms = [motion_transform(state) for state in states]
    velocity = ca.SX.zeros(6)
    c, inertias, biases = [], [], []
    for j in range(n):
        velocity = transforms[j] @ velocity + axes[j] * qd[j]
        c.append(motion_cross(velocity, axes[j] * qd[j]))
        inertia = spatial_inertia(bodies[j])
        inertias.append(inertia)
        biases.append(force_cross(velocity, inertia @ velocity))
    u_vectors, d_values, u_values = [None] * n, [None] * n, [None] * n
    for j in reversed(range(n)):
        u_vectors[j] = inertias[j] @ axes[j]
        d_values[j] = (axes[j].T @ u_vectors[j]) + (rotor[j] if rotor is not None else 0.0)
        u_values[j] = tau[j] - axes[j].T @ biases[j]
        if j:
            scaled = u_vectors[j] * (1.0 / d_values[j])  # one reciprocal per joint
            articulated = inertias[j] - scaled @ u_vectors[j].T
            bias = biases[j] + articulated @ c[j] + scaled * u_values[j]
            inertias[j - 1] = inertias[j - 1] + transforms[j].T @ articulated @ transforms[j]
            biases[j - 1] = biases[j - 1] + transforms[j].T @ bias
    acceleration = ca.vertcat(0.0, 0.0, 0.0, *(-float(g) for g in gravity))
    qdd = []
    for j in range(n):
        acceleration = transforms[j] @ acceleration + c[j]
        qdd.append((u_values[j] - u_vectors[j].T @ acceleration) * (1.0 / d_values[j]))
        acceleration = acceleration + axes[j] * qdd[j]
    return ca.vertcat(*qdd)


def function(robot: Robot, grouped: bool = True) -> ca.Function:
    """The ABA of `robot` with the robot file's parameters as a Function (q, qd, tau) -> qdd, no
    drives: on the regrouped inertias the emitted path uses (gen.recursive.base_parameters; the
    fair operation count), or with `grouped=False` on the links' own inertias in the internal
    frames of gen.recursive (the tests' independent check)."""
    n = robot.ndof
    q, qd, tau = (ca.SX.sym(name, n) for name in ("q", "qd", "tau"))
    joints, offsets = recursive.chain(robot)
    states = recursive.joint_states(robot, joints, [q[k] for k in range(n)])
    bodies = recursive.link_inertias(robot, robot.standard_parameters())
    if grouped:
        bodies = recursive.base_parameters(joints, offsets, bodies)
    qdd = forward_dynamics(states, bodies, [qd[k] for k in range(n)], [tau[k] for k in range(n)], robot.gravity)
    return ca.Function(f"{robot.name}_articulated_body", [q, qd, tau], [ca.cse(qdd)], ["q", "qd", "tau"], ["qdd"])


def main(argv: list[str] | None = None) -> int:
    """Print, per shipped robot, the operation counts of the emitted forward dynamics (M = L^T D L
    and the bias) against this ABA's."""
    from gen.model import build_model
    from gen.opcount import count_operations
    from gen.robot import ROBOTS_DIR, load

    names = argv if argv else sorted(path.stem for path in ROBOTS_DIR.glob("*.toml"))
    print(f"{'robot':8} {'LTDL of M: mul/add/div':>24} {'ABA: mul/add/div':>20}")
    for name in names:
        robot = load(name)
        counts = [count_operations(f) for f in (build_model(robot).functions["forward_dynamics"], function(robot))]
        text = [f"{c['mul']}/{c['add']}/{c['div'] + c.get('inv', 0)}" for c in counts]
        print(f"{name:8} {text[0]:>24} {text[1]:>20}")
    print("\nmul/add/div: multiplications, additions and subtractions, divisions and reciprocals after CSE "
          "(gen.opcount); both with the same sines and cosines")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
