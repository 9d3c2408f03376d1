"""The linearised joint from the generated derivatives (wamrc.control.linearised_joint), and that
the LMI design and Case 1, which now take their plant from it, are unchanged to rounding.

With the exact description the WAM's feedback-linearised closed loop is, at every state, N
decoupled double integrators: d qdd/dq and d qdd/dqd vanish and d qdd/dnu is the identity to
rounding. With a wrong description d qdd/dnu = M^-1 M^ (checked against numpy's solve of the
two mass matrices) and the Jacobians equal central differences of the closed loop's qdd.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gen.robot import load
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.gains import THESIS_GAINS
from wamrc.control.linearised_joint import CASE1_JOINT, JointPlant, linearise, wam_joint_plant
from wamrc.control.linearization import description_parameters, load_dynamics
from wamrc.control.repetitive import RepetitiveController
from wamrc.design.lmi import DesignSpec, design_gains
from wamrc.design.stability import LoopSpec, StabilityCheckError, rightmost_roots, sampled_check
from wamrc.experiments.case1 import ROWS, simulate_continuous, simulate_sampled


@pytest.fixture(scope="module")
def wam():
    robot = load("wam7")
    return robot, load_dynamics(robot), np.array(robot.standard_parameters())


def random_states(count: int, seed: int):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-2.0, 2.0, (3, 7)) for _ in range(count)]


def test_the_exact_description_makes_every_joint_a_decoupled_double_integrator(wam):
    """50 random states: |d qdd/dq| <= 1e-11 (its terms are ~1e3), |d qdd/dqd| <= 1e-12,
    |d qdd/dnu - I| <= 1e-13; Case 1's plant (0, 0, 1) to 1e-15."""
    _, dynamics, p = wam
    for q, qd, nu in random_states(50, seed=1):
        linearised = linearise(dynamics, q, qd, nu, p)
        assert np.abs(linearised.position).max() <= 1e-11
        assert np.abs(linearised.velocity).max() <= 1e-12
        assert np.abs(linearised.input - np.eye(7)).max() <= 1e-13
    plant = wam_joint_plant()
    assert abs(plant.stiffness) <= 1e-15 and abs(plant.damping) <= 1e-15 and abs(plant.gain - 1.0) <= 1e-15


def test_a_wrong_description_gives_m_inverse_m_hat_and_the_jacobians_of_the_closed_loop(wam):
    """D3: d qdd/dnu = M^-1 M^ (numpy's solve) to 1e-12; d qdd/dq and d qdd/dqd equal central
    differences (step 1e-6) of qdd = FD(q, qd, ID(q, qd, nu, p^), p) to 1e-6 relative."""
    robot, dynamics, p = wam
    p_hat = description_parameters(robot, "D3")

    def closed_loop(q, qd, nu):
        return dynamics.forward_dynamics(q, qd, dynamics.inverse_dynamics(q, qd, nu, p_hat), p)

    step = 1e-6
    for q, qd, nu in random_states(5, seed=2):
        linearised = linearise(dynamics, q, qd, nu, p, p_hat)
        expected = np.linalg.solve(dynamics.mass_matrix(q, p), dynamics.mass_matrix(q, p_hat))
        np.testing.assert_allclose(linearised.input, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        for jacobian, wrt in ((linearised.position, 0), (linearised.velocity, 1)):
            difference = np.empty((7, 7))
            for j in range(7):
                shift = np.zeros((3, 7))
                shift[wrt, j] = step
                difference[:, j] = (closed_loop(*(np.array([q, qd, nu]) + shift))
                                    - closed_loop(*(np.array([q, qd, nu]) - shift))) / (2 * step)
            assert np.linalg.norm(jacobian - difference) <= 1e-6 * np.linalg.norm(difference)
        assert abs(linearised.joint(CASE1_JOINT).gain - 1.0) > 1e-3


def test_the_design_is_unchanged_to_rounding_by_the_derived_plant():
    """The guaranteed-cost gains with the plant from the generated derivatives against the
    exact double integrator: equal to 1e-12 relative (the design moves by ~1e-13 for input
    perturbations of 1e-13, wamrc.design.lmi)."""
    derived = design_gains(DesignSpec())
    spec = DesignSpec()
    exact = design_gains(dataclasses.replace(spec, loop=dataclasses.replace(spec.loop,
                                                                              plant=JointPlant.double_integrator())))
    np.testing.assert_allclose(derived.gains.kbar, exact.gains.kbar, rtol=1e-12, atol=0)


def test_case_1_is_unchanged_to_rounding_by_the_derived_plant():
    """Table 1's two simulations (RC by forward Euler, CT by RK4), 20 s of all seven friction
    rows: the logs of the derived plant's runs equal the exact double integrator's to 1e-12 of
    their scale, and so do the integrals Table 1 prints; another plant moves the joint otherwise."""
    exact = JointPlant.double_integrator()
    for simulate, controller in ((simulate_sampled, lambda: RepetitiveController(THESIS_GAINS, len(ROWS))),
                                 (simulate_continuous, ComputedTorque)):
        derived_run = simulate(controller(), horizon=20.0)
        exact_run = simulate(controller(), horizon=20.0, plant=exact)
        for field in ("q", "e", "u"):
            derived, reference = getattr(derived_run, field), getattr(exact_run, field)
            assert np.abs(derived - reference).max() <= 1e-12 * max(np.abs(reference).max(), 1.0), field
        for key, value in exact_run.integrals.items():
            np.testing.assert_allclose(derived_run.integrals[key], value, rtol=1e-12, atol=1e-13)
        other = simulate(controller(), horizon=20.0, plant=JointPlant(-0.5, -0.1, 1.5))  # the plant is used
        assert np.abs(other.q - exact_run.q).max() > 1e-4


def test_the_checks_use_the_plants_gain_and_refuse_a_plant_that_is_not_a_double_integrator():
    """A plant of input gain 2 is, for every check, the double integrator with the gains
    doubled (continuous rightmost roots and the sampled spectral radius); a plant with
    stiffness is refused by the sampled check, which discretises a double integrator."""
    loop = LoopSpec.from_period()
    doubled = dataclasses.replace(loop, plant=JointPlant(0.0, 0.0, 2.0))
    exact = dataclasses.replace(loop, plant=JointPlant.double_integrator())
    assert sampled_check(THESIS_GAINS, doubled).radius == pytest.approx(
        sampled_check(THESIS_GAINS.scaled(2.0), exact).radius, rel=1e-12)
    np.testing.assert_allclose(rightmost_roots(THESIS_GAINS, doubled, count=2)[0],
                               rightmost_roots(THESIS_GAINS.scaled(2.0), exact, count=2)[0], rtol=1e-9)
    with pytest.raises(StabilityCheckError, match="is not a double integrator"):
        sampled_check(THESIS_GAINS, dataclasses.replace(loop, plant=JointPlant(1.0, 0.0, 1.0)))
