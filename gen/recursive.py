"""Recursive (Newton-Euler) dynamics on CasADi SX: the fast evaluation that gets emitted.

The thesis derives M, V and G with the U_ij trace formulas (eqs. 4-22, see gen.trace); the
same quantities follow, with far fewer operations, from the recursive Newton-Euler algorithm
in link frames (Khalil & Kleinfinger's customised form). tests/test_recursive_equals_trace.py
proves the two equal.

Everything is written on 3-vectors of scalars (CasADi SX or Python floats). SX folds 0*x, 1*x,
-1*x and x+0, so the exact zeros and ones of the DH rotations (alpha in {0, +-pi/2}) never
become arithmetic; numeric inertial parameters are combined in Python floats before they touch
SX.

Internal form of the chain: every joint in Craig's (modified DH) form,
    ^{j-1}T_j = Rx(alpha) Tx(a) Rz(theta) Tz(d),
joint j turning (or sliding) about z_j, link j's parameters in frame j. A standard-DH robot is
re-expressed in this form: frame j' = frame_{j-1} Rz(theta_j) Tz(d_j) carries link j, so joint j
takes (alpha, a) of row j-1 and link j's parameters move from the distal frame j to j' by the
constant transform Tx(a_j) Rx(alpha_j).

Inertial parameters are the standard ones about the frame origin (m, first moment h = m c,
inertia I about the origin), so no COM shifts appear. `base_parameters` regroups them
(Khalil's grouping rules) so that most of them become exact zeros, and `with_rotor_inertia`
joins the rotor inertias that act like a link's I_zz to it. `coriolis_matrix` gives the
Christoffel-form C(q, qd) from the same recursions (Echeandia and Wensing's O(N^2) algorithm).

Sources: W. Khalil and J.-F. Kleinfinger, "Minimum operations and minimum parameters of the
dynamic models of tree structure robots", IEEE J. Robotics and Automation 3(6), 1987 (customised
Newton-Euler, the matrix U = [wd]x + [w]x^2, the grouping rules); W. Khalil and E. Dombre,
"Modeling, Identification and Control of Robots", 2002, ch. 9; R. Featherstone, "Rigid Body
Dynamics Algorithms", 2008, sec. 6.2 (composite-rigid-body algorithm); S. Echeandia and P. M.
Wensing, "Numerical methods to compute the Coriolis matrix and Christoffel symbols for rigid-body
systems", J. Comput. Nonlinear Dynam. 16(9), 2021.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import sympy as sp

from gen.geometry import exact_cos_sin, joint_cos_sin
from gen.robot import PARAMETERS_PER_LINK, Robot
from gen.symbolic import CASADI, Backend

Scalar = Any  # ca.SX scalar or float
Vec = tuple[Scalar, Scalar, Scalar]
Force = tuple[Vec, Vec]  # (moment, force) of a spatial force, in one frame
Motion = tuple[Vec, Vec]  # (angular, linear) of a spatial motion, in one frame
ZERO: Vec = (0.0, 0.0, 0.0)


# --- 3-vector helpers --------------------------------------------------------------------

def add(u: Vec, v: Vec) -> Vec:
    """u + v."""
    return (u[0] + v[0], u[1] + v[1], u[2] + v[2])


def scale(k: Scalar, v: Vec) -> Vec:
    """k v."""
    return (k * v[0], k * v[1], k * v[2])


def subtract(u: Vec, v: Vec) -> Vec:
    """u - v."""
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def z_cross(v: Vec) -> Vec:
    """z x v for the unit z axis (no arithmetic)."""
    return (-v[1], v[0], 0.0)


def cross_z(v: Vec) -> Vec:
    """v x z for the unit z axis (no arithmetic)."""
    return (v[1], -v[0], 0.0)


def cross(u: Vec, v: Vec) -> Vec:
    """u x v."""
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def dot(u: Vec, v: Vec) -> Scalar:
    """u . v."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def rotation_x(c: float, s: float) -> tuple[Vec, Vec, Vec]:
    """Rx(alpha) from c = cos(alpha), s = sin(alpha)."""
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def mat_vec(m: Sequence[Sequence[Scalar]], v: Vec) -> Vec:
    """m v for a 3x3 m given as rows."""
    return tuple(m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] for r in range(3))  # type: ignore[return-value]


# --- inertial parameters -----------------------------------------------------------------

@dataclass(frozen=True)
class Inertia:
    """Standard parameters of one body in one frame: mass m, first moment h = m c, and the
    inertia tensor about the frame ORIGIN (xx, xy, xz, yy, yz, zz)."""

    m: Scalar
    h: Vec
    xx: Scalar
    xy: Scalar
    xz: Scalar
    yy: Scalar
    yz: Scalar
    zz: Scalar

    @classmethod
    def from_standard(cls, p: Sequence[Scalar]) -> "Inertia":
        """From Pinocchio's order [m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]."""
        return cls(p[0], (p[1], p[2], p[3]), p[4], p[5], p[7], p[6], p[8], p[9])

    def tensor(self) -> tuple[Vec, Vec, Vec]:
        """The 3x3 inertia tensor about the frame origin, as rows."""
        return ((self.xx, self.xy, self.xz), (self.xy, self.yy, self.yz), (self.xz, self.yz, self.zz))

    def times(self, v: Vec) -> Vec:
        """I v."""
        return mat_vec(self.tensor(), v)

    def scaled(self, k: float) -> "Inertia":
        """k times every parameter."""
        return Inertia(k * self.m, scale(k, self.h), k * self.xx, k * self.xy, k * self.xz, k * self.yy,
                       k * self.yz, k * self.zz)

    def times_motion(self, w: Vec, u: Vec) -> tuple[Vec, Vec]:
        """The spatial inertia times the spatial motion (w, u): (I w + h x u, m u - h x w)."""
        return add(self.times(w), cross(self.h, u)), subtract(scale(self.m, u), cross(self.h, w))

    def rotation_rate(self, rate: Scalar) -> "Inertia":
        """The time derivative of the body turning about z at `rate` (d/dt of rotated_z at
        theta = 0): h' = rate z x h, I' = rate ([z]x I - I [z]x); the mass does not change."""
        product = self.xy * rate
        twice = product + product
        return Inertia(0.0, scale(rate, z_cross(self.h)), -twice, (self.xx - self.yy) * rate, -self.yz * rate, twice,
                       self.xz * rate, 0.0)

    def translation_rate(self, rate: Scalar) -> "Inertia":
        """The time derivative of the body sliding along z at `rate` (d/dt of translated by
        (0, 0, rate t) at t = 0): h' = rate m z, I' = -rate ([z]x [h]x + [h]x [z]x)."""
        h = self.h
        return Inertia(0.0, (0.0, 0.0, self.m * rate), 2.0 * h[2] * rate, 0.0, -h[0] * rate, 2.0 * h[2] * rate,
                       -h[1] * rate, 0.0)

    def __add__(self, other: "Inertia") -> "Inertia":
        """The two bodies rigidly joined (both in the same frame)."""
        return Inertia(
            self.m + other.m, add(self.h, other.h), self.xx + other.xx, self.xy + other.xy,
            self.xz + other.xz, self.yy + other.yy, self.yz + other.yz, self.zz + other.zz,
        )

    def rotated(self, r: Sequence[Sequence[Scalar]]) -> "Inertia":
        """The same body in a frame rotated by r (x_new = r x_old): h -> r h, I -> r I r^T."""
        t = self.tensor()
        rt = [mat_vec(t, (r[k][0], r[k][1], r[k][2])) for k in range(3)]  # rows of r I (as I r_k)
        full = [[dot((r[a][0], r[a][1], r[a][2]), rt[b]) for b in range(3)] for a in range(3)]
        return Inertia(self.m, mat_vec(r, self.h), full[0][0], full[0][1], full[0][2],
                       full[1][1], full[1][2], full[2][2])

    def rotated_z(self, c: Scalar, s: Scalar, ss: Scalar, cs: Scalar) -> "Inertia":
        """Rotated by Rz(theta), given cos, sin, sin^2 and cos sin of theta: the in-plane block
        turns by 2 theta, I'xx = Ixx - (Ixx - Iyy) s^2 - Ixy sin 2theta, etc. (8 multiplications
        instead of the 27 of a general rotation)."""
        difference, s2, c2 = self.xx - self.yy, cs + cs, 1.0 - (ss + ss)
        change = difference * ss + self.xy * s2
        return Inertia(
            self.m, (c * self.h[0] - s * self.h[1], s * self.h[0] + c * self.h[1], self.h[2]),
            self.xx - change, difference * cs + self.xy * c2, c * self.xz - s * self.yz,
            self.yy + change, s * self.xz + c * self.yz, self.zz,
        )

    def translated(self, r: Vec) -> "Inertia":
        """The same body about an origin moved by -r (x_new = x_old + r): h -> h + m r,
        I -> I - m [r]x^2 - ([r]x [h]x + [h]x [r]x) (the parallel-axis theorem for an origin
        that is not the COM)."""
        h, m = self.h, self.m
        rh = dot(r, h)
        mr = scale(m, r)
        # -m [r]^2 = m (|r|^2 1 - r r^T); -([r][h]+[h][r]) = 2 (r.h) 1 - r h^T - h r^T
        rr = (r[0] * mr[0], r[1] * mr[1], r[2] * mr[2])
        diag = (rr[1] + rr[2] + 2.0 * (rh - r[0] * h[0]), rr[0] + rr[2] + 2.0 * (rh - r[1] * h[1]),
                rr[0] + rr[1] + 2.0 * (rh - r[2] * h[2]))
        off = lambda a, b: -(r[a] * mr[b]) - (r[a] * h[b] + h[a] * r[b])  # noqa: E731
        return Inertia(
            m, add(h, mr), self.xx + diag[0], self.xy + off(0, 1), self.xz + off(0, 2),
            self.yy + diag[1], self.yz + off(1, 2), self.zz + diag[2],
        )


# --- the chain in internal (Craig) form -----------------------------------------------------

@dataclass(frozen=True)
class Joint:
    """^{j-1}T_j = Rx(alpha) Tx(a) Rz(theta) Tz(d); for a prismatic joint d = d + q."""

    revolute: bool
    cos_alpha: float
    sin_alpha: float
    a: float
    d: float

    def alpha_rotation(self) -> tuple[Vec, Vec, Vec]:
        """Rx(alpha), the constant rotation of ^{j-1}R_j = Rx(alpha) Rz(theta)."""
        return rotation_x(self.cos_alpha, self.sin_alpha)

    def origin(self, d: Scalar) -> Vec:
        """p_j, the origin of frame j in frame j-1, for the joint's current d: Rx(alpha) (a, 0, d)."""
        return (self.a, -self.sin_alpha * d, self.cos_alpha * d)


@dataclass(frozen=True)
class JointState:
    """A joint's transform at the current q: cos/sin of theta and the origin p_j in frame j-1."""

    joint: Joint
    c: Scalar
    s: Scalar
    p: Vec

    def to_child(self, v: Vec) -> Vec:
        """^jR_{j-1} v = Rz(-theta) Rx(-alpha) v."""
        ca_, sa = self.joint.cos_alpha, self.joint.sin_alpha
        u = (v[0], ca_ * v[1] + sa * v[2], ca_ * v[2] - sa * v[1])
        return (self.c * u[0] + self.s * u[1], self.c * u[1] - self.s * u[0], u[2])

    def to_parent(self, v: Vec) -> Vec:
        """^{j-1}R_j v = Rx(alpha) Rz(theta) v."""
        ca_, sa = self.joint.cos_alpha, self.joint.sin_alpha
        u = (self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1], v[2])
        return (u[0], ca_ * u[1] - sa * u[2], sa * u[1] + ca_ * u[2])


def _cos_sin(angle: sp.Expr) -> tuple[float, float]:
    c, s = exact_cos_sin(angle)
    return float(c), float(s)


def chain(robot: Robot) -> tuple[list[Joint], list[tuple[float, float]]]:
    """The joints in internal Craig form and each joint's constant (cos, sin) of theta_0.
    (theta_0 of a revolute joint is applied through gen.geometry.joint_cos_sin.)"""
    joints, offsets = [], []
    for j, link in enumerate(robot.links):
        if robot.convention == "modified":
            alpha, a = link.alpha, link.a
        else:
            previous = robot.links[j - 1] if j else None
            alpha, a = (previous.alpha, previous.a) if previous else (0, 0.0)
        ca_, sa = _cos_sin(alpha)
        joints.append(Joint(link.revolute, ca_, sa, float(a), float(link.d)))
        offsets.append(_cos_sin(link.theta))
    return joints, offsets


def link_inertias(robot: Robot, p: Sequence[Scalar]) -> list[Inertia]:
    """Each link's standard parameters (slice of p) expressed in its internal frame."""
    bodies = [Inertia.from_standard(p[PARAMETERS_PER_LINK * j:PARAMETERS_PER_LINK * (j + 1)])
              for j in range(robot.ndof)]
    if robot.convention == "modified":
        return bodies
    # frame j (distal) seen from frame j': Tx(a_j) Rx(alpha_j)
    return [body.rotated(rotation_x(*_cos_sin(link.alpha))).translated((float(link.a), 0.0, 0.0))
            for link, body in zip(robot.links, bodies)]


def joint_states(robot: Robot, joints: Sequence[Joint], q: Sequence[Scalar],
                 backend: Backend = CASADI) -> list[JointState]:
    """Each joint's cos/sin of theta and origin p_j at joint vector q (CasADi SX, or the
    symbols of another back-end)."""
    states = []
    for link, joint, qj in zip(robot.links, joints, q):
        c, s = joint_cos_sin(link, qj, backend)
        states.append(JointState(joint, c, s, joint.origin(joint.d if joint.revolute else joint.d + qj)))
    return states


# --- algorithms ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Spin:
    """Khalil's matrix U = [wd]x + [w]x [w]x of one link, so that wd x v + w x (w x v) = U v
    costs 3 multiplications per non-zero entry of v once the 6 products w_a w_b are formed.
    `diagonal` holds minus U's diagonal (sums of squares), `upper`/`lower` the off-diagonal."""

    diagonal: Vec
    upper: Vec  # U01, U02, U12
    lower: Vec  # U10, U20, U21

    @classmethod
    def of(cls, w: Vec, wd: Vec) -> "Spin":
        """U of a link with angular velocity w and angular acceleration wd."""
        xx, yy, zz = w[0] * w[0], w[1] * w[1], w[2] * w[2]
        xy, xz, yz = w[0] * w[1], w[0] * w[2], w[1] * w[2]
        return cls((yy + zz, xx + zz, xx + yy), (xy - wd[2], xz + wd[1], yz - wd[0]),
                   (xy + wd[2], xz - wd[1], yz + wd[0]))

    def times(self, v: Vec) -> Vec:
        """U v = wd x v + w x (w x v)."""
        (u01, u02, u12), (u10, u20, u21), d = self.upper, self.lower, self.diagonal
        return (u01 * v[1] + u02 * v[2] - d[0] * v[0],
                u10 * v[0] + u12 * v[2] - d[1] * v[1],
                u20 * v[0] + u21 * v[1] - d[2] * v[2])


def inverse_dynamics(states: Sequence[JointState], bodies: Sequence[Inertia], qd: Sequence[Scalar],
                     qdd: Sequence[Scalar], gravity: Vec, rotor: Sequence[Scalar] | None = None) -> list[Scalar]:
    """Recursive Newton-Euler in link frames (Khalil & Kleinfinger's customised form);
    tau = M qdd + V + G (+ I_a qdd with the rotor inertias `rotor`, see `with_rotor_inertia`).
    Gravity enters as the base acceleration -g (g is the gravitational acceleration), so no
    link needs a separate gravity term."""
    n = len(states)
    moments, forces = zip(*link_wrenches(states, bodies, qd, qdd, gravity))
    tau: list[Scalar] = [0.0] * n
    f, nm = ZERO, ZERO
    for j in reversed(range(n)):
        if j + 1 < n:
            child = states[j + 1]
            rf = child.to_parent(f)
            nm = add(moments[j], add(child.to_parent(nm), cross(child.p, rf)))
            f = add(forces[j], rf)
        else:
            f, nm = forces[j], moments[j]
        tau[j] = nm[2] if states[j].joint.revolute else f[2]
        if rotor is not None and not (_is_zero(rotor[j]) or _is_zero(qdd[j])):
            tau[j] = tau[j] + rotor[j] * qdd[j]
    return tau


def link_wrenches(states: Sequence[JointState], bodies: Sequence[Inertia], qd: Sequence[Scalar],
                  qdd: Sequence[Scalar], gravity: Vec) -> list[Force]:
    """The forward pass of `inverse_dynamics`: each body's Newton-Euler wrench (N_j, F_j), about
    the origin of frame j in frame j, gravity included as the base acceleration -g."""
    w, wd, vd = ZERO, ZERO, scale(-1.0, gravity)
    spin = Spin.of(w, wd)
    wrenches = []
    for j, (state, body) in enumerate(zip(states, bodies)):
        # origin j: vd_j = R^T (vd_{j-1} + U_{j-1} p_j) (+ 2 w x qd z + qdd z if prismatic)
        vd = state.to_child(add(vd, spin.times(state.p)))
        w_parent = state.to_child(w)
        wd_parent = state.to_child(wd)
        if state.joint.revolute:
            w = (w_parent[0], w_parent[1], w_parent[2] + qd[j])
            wd = (wd_parent[0] + w_parent[1] * qd[j], wd_parent[1] - w_parent[0] * qd[j], wd_parent[2] + qdd[j])
        else:
            w, wd = w_parent, wd_parent
            vd = add(vd, (2.0 * (w[1] * qd[j]), -2.0 * (w[0] * qd[j]), qdd[j]))
        spin = Spin.of(w, wd)
        # F_j = m vd + U h,  N_j = I wd + w x (I w) + h x vd
        wrenches.append((add(add(body.times(wd), cross(w, body.times(w))), cross(body.h, vd)),
                         add(scale(body.m, vd), spin.times(body.h))))
    return wrenches


def _is_zero(value: Scalar) -> bool:
    """True for an exact numeric zero (which the recursions never multiply)."""
    return isinstance(value, (int, float)) and value == 0


def with_rotor_inertia(joints: Sequence[Joint], bodies: Sequence[Inertia],
                       rotor: Sequence[Scalar]) -> tuple[list[Inertia], list[Scalar]]:
    """The bodies and the rotor inertias I_a (added as I_a to M_jj and I_a qdd_j to tau_j), with
    those that act exactly like a body's I_zz folded into it (Khalil's grouping of the rotor
    inertias): joint 1's when it is revolute (body 1 turns about the fixed z_1, so its I_zz enters
    tau only as I_zz qdd_1), and joint 2's when joints 1 and 2 are revolute with perpendicular
    axes (body 2's I_zz then enters tau only as I_zz qdd_2: z_1 has no z_2 component and the
    gyroscopic term qd_2 (w x z_2) has none along z_1). Every other I_a stays a separate term."""
    bodies, rotor = list(bodies), list(rotor)
    foldable = [0] if joints and joints[0].revolute else []
    if len(joints) > 1 and joints[0].revolute and joints[1].revolute and joints[1].cos_alpha == 0.0:
        foldable.append(1)
    for j in foldable:
        if not _is_zero(rotor[j]):
            body = bodies[j]
            bodies[j] = Inertia(body.m, body.h, body.xx, body.xy, body.xz, body.yy, body.yz, body.zz + rotor[j])
            rotor[j] = 0.0
    return bodies, rotor


def composite_inertias(states: Sequence[JointState], bodies: Sequence[Inertia]) -> list[Inertia]:
    """The composite inertia of bodies j..N in frame j, for every j."""
    composite: list[Inertia] = list(bodies)
    for j in reversed(range(1, len(states))):
        composite[j - 1] = composite[j - 1] + child_in_parent(composite[j], states[j])
    return composite


def child_in_parent(body: Inertia, state: JointState) -> Inertia:
    """A body given in frame j seen from frame j-1: rotated by Rx(alpha) Rz(theta), origin
    moved to p_j."""
    turned = body.rotated_z(state.c, state.s, state.s * state.s, state.c * state.s)
    return turned.rotated(state.joint.alpha_rotation()).translated(state.p)


def mass_matrix(states: Sequence[JointState], bodies: Sequence[Inertia],
                rotor: Sequence[Scalar] | None = None) -> list[list[Scalar]]:
    """Composite-rigid-body algorithm, composite inertias kept in link frames: column j is the
    spatial force the composite body j needs for a unit qdd_j, carried down to the base; the
    rotor inertias `rotor` (see `with_rotor_inertia`) are added to the diagonal."""
    n = len(states)
    composite = composite_inertias(states, bodies)
    m: list[list[Scalar]] = [[0.0] * n for _ in range(n)]
    for j in range(n):
        nm, f = _axis_force(states[j], composite[j])
        for k in range(j, -1, -1):
            if k < j:
                child = states[k + 1]
                f_parent = child.to_parent(f)
                nm = add(child.to_parent(nm), cross(child.p, f_parent))
                f = f_parent
            m[k][j] = m[j][k] = nm[2] if states[k].joint.revolute else f[2]
        if rotor is not None and not _is_zero(rotor[j]):
            m[j][j] = m[j][j] + rotor[j]
    return m


def gravity_torques(states: Sequence[JointState], bodies: Sequence[Inertia], gravity: Vec) -> list[Scalar]:
    """G from composite masses and first moments: G_j = -z_j . (h^c_j x g_j) (revolute) or
    -m^c_j z_j . g_j (prismatic), g_j the gravitational acceleration in frame j."""
    n = len(states)
    g_frames, g = [], gravity
    for state in states:
        g = state.to_child(g)
        g_frames.append(g)
    out: list[Scalar] = [0.0] * n
    mass, h = 0.0, ZERO
    for j in reversed(range(n)):
        if j + 1 < n:
            child = states[j + 1]
            h = add(child.to_parent(h), scale(mass, child.p))
        mass, h = bodies[j].m + mass, add(bodies[j].h, h)
        g = g_frames[j]
        out[j] = h[1] * g[0] - h[0] * g[1] if states[j].joint.revolute else -(mass * g[2])
    return out


def base_parameters(joints: Sequence[Joint], offsets: Sequence[tuple[float, float]],
                    bodies: Sequence[Inertia]) -> list[Inertia]:
    """Regroup the inertial parameters (Khalil & Kleinfinger's grouping rules) without changing
    tau(q, qd, qdd) for any state or gravity, hence without changing M, V or G.

    A part of body j that joint j's motion leaves invariant moves exactly like body j-1, so it
    can be added to body j-1 (expressed in frame j-1 by the joint's constant transform):
    revolute joint: mass m, first moment (0, 0, h_z) and inertia diag(I_yy, I_yy, 0) are
    invariant under Rz(q); prismatic joint: the inertia (with zero mass and first moment) is
    invariant under Tz(q). What moves off body 1 moves onto the fixed base and vanishes. The
    removed entries become exact zeros, which the recursions then never multiply.
    """
    grouped = list(bodies)
    for j in reversed(range(len(grouped))):
        joint, body = joints[j], grouped[j]
        if joint.revolute:
            # invariant under every Rz, so Rz(theta_0) need not be applied to reach frame j-1
            in_parent = Inertia(body.m, (0.0, 0.0, body.h[2]), body.yy, 0.0, 0.0, body.yy, 0.0, 0.0)
            grouped[j] = Inertia(0.0, (body.h[0], body.h[1], 0.0), body.xx - body.yy, body.xy, body.xz,
                                 0.0, body.yz, body.zz)
        else:
            moving = Inertia(0.0, ZERO, body.xx, body.xy, body.xz, body.yy, body.yz, body.zz)
            grouped[j] = Inertia(body.m, body.h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            c0, s0 = offsets[j]
            in_parent = moving.rotated(((c0, -s0, 0.0), (s0, c0, 0.0), (0.0, 0.0, 1.0)))
        if j > 0:
            in_parent = in_parent.rotated(joint.alpha_rotation()).translated(joint.origin(joint.d))
            grouped[j - 1] = grouped[j - 1] + in_parent
    return grouped


def coriolis_matrix(states: Sequence[JointState], bodies: Sequence[Inertia], qd: Sequence[Scalar]) -> list[list[Scalar]]:
    """The Coriolis matrix of the first kind (Christoffel symbols):
    C_kj = sum_i c_ijk qd_i, c_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2, so that
    C qd = V and dM/dt = C + C^T (dM/dt - 2C skew-symmetric) hold exactly. O(N^2).

    Spatial vectors (angular part first), each joint's in its own frame: S_j the joint's motion
    axis, v_j link j's velocity, Sdot_j = v_j x S_j the axis' rate, IC_j the composite inertia of
    links j..N, F_j = IC_j S_j (the column force of the CRBA), h_j = sum_{b>=j} I_b v_b their
    momentum. With BC_j = sum_{b>=j} B_b, B_b = [(v_b x*) I_b - I_b (v_b x) + (I_b v_b) xbar] / 2
    the body-level Coriolis matrices of Echeandia and Wensing ((f xbar) m = m x* f):

        C_kj = S_k . T_j,                  T_j = BC_j S_j + IC_j Sdot_j    (k <= j)
        C_jk = Sdot_k . F_j + S_k . W_j,   W_j = BC_j^T S_j                (k <  j)

    each force of column j carried down to frame k like the CRBA's F_j. BC_j is never formed:
    T_j = (Q_j + g_j) / 2 and W_j = (Q_j - g_j) / 2, with Q_j = dF_j/dt (dIC_j/dt = BC_j +
    BC_j^T) and g_j = S_j x* h_j + IC_j Sdot_j (BC_j - BC_j^T = (h_j) xbar); the halves are taken
    by evaluating Q, g (and F) with half the inertial parameters, which costs nothing for numbers.
    dIC_j/dt follows from the recursion of IC_j: the child's composite rate plus its rotation
    (revolute) or translation (prismatic) at qd_{j+1}, carried into frame j like IC itself.

    Sources: S. Echeandia and P. M. Wensing, "Numerical methods to compute the Coriolis matrix
    and Christoffel symbols for rigid-body systems", J. Comput. Nonlinear Dynam. 16(9), 2021;
    R. Featherstone, "Rigid Body Dynamics Algorithms", 2008, ch. 2 (spatial cross products) and
    sec. 6.2 (CRBA)."""
    n = len(states)
    forces, axis_rates = coriolis_forces(states, bodies, qd)
    c: list[list[Scalar]] = [[0.0] * n for _ in range(n)]
    for j in range(n):
        column, q_force, g_force = forces[j]
        c[j][j] = _along_axis(states[j], *q_force) + _along_axis(states[j], *g_force)  # S_j . T_j
        for k in range(j - 1, -1, -1):  # Q and g carried down separately: T = Q + g, W = Q - g (halved)
            child = states[k + 1]
            q_force, g_force, column = (_force_to_parent(child, *force) for force in (q_force, g_force, column))
            along_q, along_g = _along_axis(states[k], *q_force), _along_axis(states[k], *g_force)
            c[k][j] = along_q + along_g
            doubled = dot(axis_rates[k][0], column[0]) + dot(axis_rates[k][1], column[1])
            c[j][k] = (doubled + doubled) + (along_q - along_g)
    return c


def coriolis_forces(states: Sequence[JointState], bodies: Sequence[Inertia],
                    qd: Sequence[Scalar]) -> tuple[list[tuple[Force, Force, Force]], list[Motion]]:
    """What `coriolis_matrix` combines: per joint j, in frame j, the halved spatial forces F_j / 2,
    Q_j / 2 and g_j / 2 (T_j = (Q_j + g_j) / 2, W_j = (Q_j - g_j) / 2); and each joint's axis
    rate Sdot_k = v_k x S_k in frame k."""
    n = len(states)
    half = [body.scaled(0.5) for body in bodies]
    velocities = link_velocities(states, qd)
    composite, rates = list(half), [_ZERO_INERTIA] * n
    momenta = [body.times_motion(*velocity) for body, velocity in zip(half, velocities)]
    for j in reversed(range(1, n)):
        state, child = states[j], composite[j]
        change = child.rotation_rate(qd[j]) if state.joint.revolute else child.translation_rate(qd[j])
        rates[j - 1] = child_in_parent(rates[j] + change, state)
        composite[j - 1] = composite[j - 1] + child_in_parent(child, state)
        momenta[j - 1] = _sum_forces(momenta[j - 1], _force_to_parent(state, *momenta[j]))
    axis_rates = [_axis_rate(state, *velocity) for state, velocity in zip(states, velocities)]
    forces = []
    for j in range(n):
        state, (w, u) = states[j], velocities[j]
        column = _axis_force(state, composite[j])  # F_j / 2
        rate = _axis_force(state, rates[j])  # dF_j/dt / 2 as seen from frame j; Q_j / 2 adds v_j x* F_j / 2
        q_force = _sum_forces(rate, (add(cross(w, column[0]), cross(u, column[1])), cross(w, column[1])))
        g_force = _sum_forces(_axis_cross_force(state, *momenta[j]), composite[j].times_motion(*axis_rates[j]))
        forces.append((column, q_force, g_force))
    return forces, axis_rates


def link_velocities(states: Sequence[JointState], qd: Sequence[Scalar]) -> list[Motion]:
    """Each link's spatial velocity (w_j, u_j) in frame j (u_j: the velocity of its origin)."""
    w, u, result = ZERO, ZERO, []
    for j, state in enumerate(states):
        u, w = state.to_child(add(u, cross(w, state.p))), state.to_child(w)
        if state.joint.revolute:
            w = (w[0], w[1], w[2] + qd[j])
        else:
            u = (u[0], u[1], u[2] + qd[j])
        result.append((w, u))
    return result


def _sum_forces(a: Force, b: Force) -> Force:
    return add(a[0], b[0]), add(a[1], b[1])


def _force_to_parent(state: JointState, moment: Vec, force: Vec) -> Force:
    """A spatial force in frame j seen from frame j-1 (about its origin)."""
    rotated = state.to_parent(force)
    return add(state.to_parent(moment), cross(state.p, rotated)), rotated


def _axis_force(state: JointState, body: Inertia) -> Force:
    """I S_j: the force an inertia needs for a unit motion along joint j's axis."""
    if state.joint.revolute:
        return (body.xz, body.yz, body.zz), (-body.h[1], body.h[0], 0.0)
    return (body.h[1], -body.h[0], 0.0), (0.0, 0.0, body.m)


def _axis_rate(state: JointState, w: Vec, u: Vec) -> Motion:
    """Sdot_j = v_j x S_j in frame j."""
    return (cross_z(w), cross_z(u)) if state.joint.revolute else (ZERO, cross_z(w))


def _axis_cross_force(state: JointState, moment: Vec, force: Vec) -> Force:
    """S_j x* f in frame j."""
    return (z_cross(moment), z_cross(force)) if state.joint.revolute else (z_cross(force), ZERO)


def _along_axis(state: JointState, moment: Vec, force: Vec) -> Scalar:
    """S_j . f: the joint's component of a spatial force in frame j."""
    return moment[2] if state.joint.revolute else force[2]


_ZERO_INERTIA = Inertia(0.0, ZERO, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
