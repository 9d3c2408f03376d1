"""The linearised joint the controllers are designed for, from the emitted derivatives of the
dynamics instead of assumed.

The thesis designs its controllers for the feedback-linearised joint (section 4.3: eq. 27 makes
each joint the double integrator q'' = nu), which is Case 1's plant (eq. 173 without friction)
and the LMI design's (eq. 146). Here that plant is computed: the arm qdd = FD(q, qd, tau, p)
under the linearising torque tau_c = ID(q, qd, nu, p^) (eq. 27, description p^) has, at a state,
the Jacobians (chain rule on the generated functions, gen.derivatives)

    d qdd/dq  = dFD/dq  + M^-1 dID^/dq      (forward_dynamics_derivatives at tau = tau_c,
    d qdd/dqd = dFD/dqd + M^-1 dID^/dqd      inverse_dynamics_derivatives at qdd = nu)
    d qdd/dnu = M^-1 M^                      (dFD/dtau = M^-1, dID^/dnu = M^)

With the exact description (p^ = p) the first two vanish and the third is the identity, up to
rounding, at every state: N decoupled double integrators, joint j's x' = A x + B nu_j with
A = [[0, 1], [stiffness, damping]], B = (0, gain) and (stiffness, damping, gain) = (0, 0, 1)
to within a few 1e-16 (tests/test_linearised_joint.py). With a wrong description the gain is
(M^-1 M^)_jj and the joints couple.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from wamrc.dynamics.compiled import CompiledDynamics


@dataclass(frozen=True)
class JointPlant:
    """One linearised joint j, x = (q_j, q_j'), input nu_j: x' = A x + B nu_j with
    A = [[0, 1], [stiffness, damping]], B = (0, gain)."""

    stiffness: float  # d qdd_j / d q_j  [1/s^2]
    damping: float  # d qdd_j / d qd_j  [1/s]
    gain: float  # d qdd_j / d nu_j

    @classmethod
    def double_integrator(cls) -> "JointPlant":
        """The thesis' idealisation, q'' = nu exactly (what the emitted derivatives give to rounding)."""
        return cls(0.0, 0.0, 1.0)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B): 2 x 2 and 2 x 1."""
        return (np.array([[0.0, 1.0], [self.stiffness, self.damping]]), np.array([[0.0], [self.gain]]))

    def acceleration(self, position, velocity, nu):
        """q'' = stiffness q + damping q' + gain nu (elementwise over arrays)."""
        return self.stiffness * position + self.damping * velocity + self.gain * nu


@dataclass(frozen=True)
class Linearisation:
    """The closed loop's Jacobians at one state, N x N each: d qdd/dq, d qdd/dqd, d qdd/dnu."""

    position: np.ndarray
    velocity: np.ndarray
    input: np.ndarray

    def joint(self, j: int) -> JointPlant:
        """Joint j's own plant (the diagonal entries; the off-diagonal ones couple the joints)."""
        return JointPlant(float(self.position[j, j]), float(self.velocity[j, j]), float(self.input[j, j]))


def linearise(dynamics: CompiledDynamics, q: np.ndarray, qd: np.ndarray, nu: np.ndarray, parameters: np.ndarray,
              model_parameters: np.ndarray | None = None) -> Linearisation:
    """The Jacobians of qdd = FD(q, qd, tau_c, parameters) with tau_c = ID(q, qd, nu,
    model_parameters) (default: the same parameters, a perfect linearisation), from the
    run-time-parameter folder's generated derivatives (module docstring)."""
    if not dynamics.runtime_parameters:
        raise ValueError(f"{dynamics.name}: the linearisation needs the run-time-parameter variant")
    model_parameters = parameters if model_parameters is None else model_parameters
    tau, dtau_dq, dtau_dqd = dynamics.inverse_dynamics_derivatives(q, qd, nu, model_parameters)
    _, dqdd_dq, dqdd_dqd, inverse = dynamics.forward_dynamics_derivatives(q, qd, tau, parameters)
    mass = dynamics.mass_matrix(q, model_parameters)
    return Linearisation(dqdd_dq + inverse @ dtau_dq, dqdd_dqd + inverse @ dtau_dqd, inverse @ mass)


CASE1_JOINT = 1
"""Case 1's joint: joint 2 of the WAM (section 5.4)."""


@functools.lru_cache(maxsize=None)
def wam_joint_plant(joint: int = CASE1_JOINT) -> JointPlant:
    """The WAM's joint `joint` linearised with the exact description (D0) at the start of Case
    1's reference (eq. 179: position, velocity and acceleration at t = 0 on that joint, the other
    joints at rest at 0): the plant of Case 1 and of the LMI design. Compiles (once, cached)
    the WAM's run-time-parameter folder (wamrc.control.linearization.load_dynamics)."""
    from gen.robot import load
    from wamrc.control.linearization import load_dynamics
    from wamrc.trajectories import case1_reference

    robot = load("wam7")
    reference = case1_reference()(np.zeros(1))
    q, qd, nu = (np.zeros(robot.ndof) for _ in range(3))
    q[joint], qd[joint], nu[joint] = (float(value[0]) for value in reference)
    parameters = np.array(robot.standard_parameters())
    return linearise(load_dynamics(robot), q, qd, nu, parameters).joint(joint)
