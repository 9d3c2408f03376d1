"""The forward dynamics, the derivatives of the dynamics and the frame kinematics equal
Pinocchio's (issue 25's proof), and the derivatives equal central differences of our own tau
and qdd.

Reference values come from Pinocchio models built without gen's geometry or dynamics
(tests/pinocchio_reference.py: DH table -> numpy placements -> pin.Model, the tool frame from
numpy rotations of the file's rpy), on every shipped robot, the prismatic test robots, the
idealised published models whose M is regular, and seeded random standard- and modified-DH
robots with prismatic joints and a random tool (gen.random_robots). For each of STATES
random states every output agrees to RELATIVE, ||ours - reference|| / ||reference|| (Frobenius
for matrices), through the CasADi Functions and through the generated C:

    forward_dynamics             aba                    mass_matrix_inverse    computeMinverse
    inverse_dynamics_derivatives rnea, computeRNEADerivatives (dtau_dq, dtau_dv)
    forward_dynamics_derivatives computeABADerivatives (ddq, ddq_dq, ddq_dv, Minv)
    link_poses, tool_pose        forwardKinematics + updateFramePlacements (oMf of DH/tool frames)
    tool_jacobian(_local)        computeFrameJacobian, LOCAL_WORLD_ALIGNED (LOCAL)
    tool_jacobian_dot_qd         getFrameClassicalAcceleration at qdd = 0, LOCAL_WORLD_ALIGNED

The drive model (rotor inertias as Pinocchio's armature) and the run-time-parameter variant
(the file's and perturbed parameters) are checked on a subset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest
from test_against_pinocchio import Implementations

from gen.model import FORWARD_DYNAMICS, MATRIX_OUTPUTS
from gen.random_robots import write_random_robot
from gen.robot import Robot, load

RELATIVE = 1e-10
DIFFERENCE_RELATIVE = 1e-7  # fourth-order central differences: truncation ~ h^4, rounding ~ eps / h
STEP = 1e-3
STATES = 100
BACKENDS = ("casadi", "c")
TEST_ROBOTS = Path(__file__).parent / "robots"
RANDOM = [(seed, convention, ndof) for seed, (convention, ndof) in
          enumerate([("standard", 7), ("modified", 7), ("standard", 4), ("modified", 5)], start=11)]
ROBOTS = {
    **{name: name for name in ("wam7", "panda", "ur5", "planar1", "planar2")},
    "prismatic_standard": TEST_ROBOTS / "prismatic_standard.toml",
    "prismatic_modified": TEST_ROBOTS / "prismatic_modified.toml",
    **{name: TEST_ROBOTS / "idealised" / f"{name}.toml" for name in ("puma560", "stanford", "scara_idealised")},
    **{f"random_{convention}_{seed}": (seed, convention, ndof) for seed, convention, ndof in RANDOM},
}
KINEMATICS_OUTPUTS = ("link_poses", "tool_pose", "tool_jacobian", "tool_jacobian_local", "tool_jacobian_dot_qd")


def states_of(robot: Robot, seed: int) -> dict[str, np.ndarray]:
    """STATES rows of q (inside the file's limits, or [-pi, pi]), qd, qdd and tau."""
    rng = np.random.default_rng(seed)
    low = np.array([link.limits[0] if link.limits else -np.pi for link in robot.links])
    high = np.array([link.limits[1] if link.limits else np.pi for link in robot.links])
    shape = (STATES, robot.ndof)
    return {"q": rng.uniform(low, high, shape), "qd": rng.uniform(-2.0, 2.0, shape),
            "qdd": rng.uniform(-5.0, 5.0, shape), "tau": rng.uniform(-10.0, 10.0, shape)}


def symmetric(upper: np.ndarray) -> np.ndarray:
    return np.triu(upper) + np.triu(upper, 1).T


def pinocchio_values(robot: Robot, states: dict[str, np.ndarray], inertias=None, armature=None) -> dict[str, tuple]:
    """Per function, per output: Pinocchio's values on every state."""
    model = ref.model_from_robot(robot, inertias)
    if armature is not None:
        model.armature = np.asarray(armature, dtype=float)
    links, tool = ref.add_frames(model, robot)
    data = model.createData()
    rows: dict[str, list] = {}
    for q, qd, qdd, tau in zip(states["q"], states["qd"], states["qdd"], states["tau"]):
        values = {"forward_dynamics": (pin.aba(model, data, q, qd, tau).copy(),),
                  "mass_matrix_inverse": (symmetric(pin.computeMinverse(model, data, q)),)}
        pin.computeABADerivatives(model, data, q, qd, tau)
        values["forward_dynamics_derivatives"] = (data.ddq.copy(), data.ddq_dq.copy(), data.ddq_dv.copy(),
                                                  symmetric(data.Minv))
        torque = pin.rnea(model, data, q, qd, qdd).copy()
        pin.computeRNEADerivatives(model, data, q, qd, qdd)
        values["inverse_dynamics_derivatives"] = (torque, data.dtau_dq.copy(), data.dtau_dv.copy())
        pin.forwardKinematics(model, data, q, qd, np.zeros(robot.ndof))
        pin.updateFramePlacements(model, data)
        pose = data.oMf[tool].homogeneous.copy()
        values["link_poses"] = (np.array([data.oMf[frame].homogeneous for frame in links]),)
        values["tool_pose"] = (pose,)
        n = robot.ndof  # eigenpy returns an N x 1 matrix as a vector: reshape
        values["tool_jacobian"] = (pose, pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)
                                   .reshape(6, n))
        values["tool_jacobian_local"] = (pose, pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL).reshape(6, n))
        pin.forwardKinematics(model, data, q, qd, np.zeros(robot.ndof))
        values["tool_jacobian_dot_qd"] = (pin.getFrameClassicalAcceleration(
            model, data, tool, pin.LOCAL_WORLD_ALIGNED).vector.copy(),)
        for quantity, outputs in values.items():
            rows.setdefault(quantity, []).append(outputs)
    return {quantity: tuple(np.array(column) for column in zip(*outputs)) for quantity, outputs in rows.items()}


def evaluate(ours: Implementations, backend: str, robot: Robot, quantity: str, states, p=None,
             drives: bool = False) -> tuple[np.ndarray, ...]:
    """Our outputs of `quantity` on all states, in the kernels' shapes."""
    variant = (p is not None, drives)
    if backend == "c":
        result = ours.evaluate("c", robot, quantity, states, p, drives=drives)
        return result if isinstance(result, tuple) else (result,)
    function = ours.model(robot, *variant).functions[quantity]
    count = len(states["q"])
    arguments = {name: states[name].T for name in function.name_in() if name != "p"}
    if "p" in function.name_in():
        arguments["p"] = np.tile(np.asarray(p, dtype=float)[:, None], (1, count))
    results = function.map(count)(**arguments)
    outputs = []
    for k, name in enumerate(function.name_out()):
        rows, cols = function.size_out(k)
        value = np.array(results[name]).reshape(rows, count, cols).transpose(1, 0, 2)
        if name == "T_links":
            value = value.reshape(count, -1, 4, 4)
        outputs.append(value if name in MATRIX_OUTPUTS else value[..., 0])
    return tuple(outputs)


def relative_errors(ours: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per state ||ours - reference|| / ||reference||, or ||ours|| where the reference is exactly
    zero (a 1-DOF arm's dtau/dqd = 2 C = 0)."""
    axes = tuple(range(1, reference.ndim))
    scale = np.sqrt((reference ** 2).sum(axis=axes))
    difference = np.sqrt(((ours - reference) ** 2).sum(axis=axes))
    return np.where(scale > 0.0, difference / np.where(scale > 0.0, scale, 1.0), difference)


def assert_agree(ours: Implementations, backend: str, robot: Robot, reference: dict[str, tuple], states, what: str,
                 p=None, drives: bool = False) -> dict[str, float]:
    worst = {}
    for quantity in ours.model(robot, p is not None, drives).functions:
        if quantity not in reference:
            continue
        values = evaluate(ours, backend, robot, quantity, states, p, drives)
        assert len(values) == len(reference[quantity]), quantity
        for k, (value, expected) in enumerate(zip(values, reference[quantity])):
            worst[f"{quantity}[{k}]"] = float(relative_errors(value, expected).max())
    failing = {name: error for name, error in worst.items() if not error <= RELATIVE}
    assert not failing, f"{what}: max relative error {failing} exceeds {RELATIVE}"
    assert len(worst) == 16 - (6 if FORWARD_DYNAMICS[0] not in reference else 0)  # every output compared
    return worst


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> dict[str, Robot]:
    folder = tmp_path_factory.mktemp("random_robots")
    return {name: load(write_random_robot(folder, *source) if isinstance(source, tuple) else source)
            for name, source in ROBOTS.items()}


@pytest.fixture(scope="module")
def ours(tmp_path_factory) -> Implementations:
    return Implementations(tmp_path_factory.mktemp("extensions_crosscheck"))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_extensions_equal_pinocchio(name, backend, robots, ours):
    robot = robots[name]
    states = states_of(robot, seed=21)
    assert_agree(ours, backend, robot, pinocchio_values(robot, states), states, f"{name} {backend}")


@pytest.mark.parametrize("name", ["wam7", "prismatic_modified", "random_standard_11"])
def test_runtime_parameter_extensions_equal_pinocchio(name, robots, ours):
    """The file's parameters, then other physical inertias (mass x U(0.5, 2), COM moved by up to
    5 cm, the COM tensor scaled and rotated), through the compiled C."""
    robot = robots[name]
    states = states_of(robot, seed=22)
    assert_agree(ours, "c", robot, pinocchio_values(robot, states), states, f"{name} p = file",
                 p=robot.standard_parameters())
    rng = np.random.default_rng(23)
    perturbed = []
    for link in robot.links:
        rotation = pin.exp3(rng.normal(0.0, 0.5, 3))
        tensor = rotation @ (np.array(link.inertia_tensor()) * rng.uniform(0.8, 1.25)) @ rotation.T
        perturbed.append(pin.Inertia(link.mass * rng.uniform(0.5, 2.0), np.array(link.com) + rng.uniform(-0.05, 0.05, 3),
                                     tensor))
    p = np.concatenate([inertia.toDynamicParameters() for inertia in perturbed])
    assert_agree(ours, "c", robot, pinocchio_values(robot, states, perturbed), states, f"{name} p = perturbed", p=p)


@pytest.mark.parametrize("name", ["wam7", "prismatic_standard"])
def test_drive_model_extensions_equal_pinocchio_with_armature(name, robots, ours):
    robot = robots[name]
    states = states_of(robot, seed=24)
    armature = [link.rotor_inertia or 0.0 for link in robot.links]
    assert any(armature)
    reference = pinocchio_values(robot, states, armature=armature)
    for backend in BACKENDS:
        assert_agree(ours, backend, robot, reference, states, f"{name}_drives {backend}", drives=True)


def central_difference(function, x: np.ndarray, step: float) -> np.ndarray:
    """d function / d x by the fourth-order central difference (f(x - 2h) - 8 f(x - h) +
    8 f(x + h) - f(x + 2h)) / 12h, column j along e_j (batched calls): truncation O(h^4),
    rounding O(eps / h)."""
    shifts = np.eye(x.shape[-1]) * step
    values = [function(x[None, :] + k * shifts) for k in (-2, -1, 1, 2)]
    return ((values[0] - 8.0 * values[1] + 8.0 * values[2] - values[3]) / (12.0 * step)).T


@pytest.mark.parametrize("name", ["wam7", "panda", "prismatic_modified", "random_modified_12"])
def test_derivatives_equal_central_differences_of_our_own_tau_and_qdd(name, robots, ours):
    """d tau/dq, d tau/dqd from the compiled inverse dynamics and d qdd/dq, d qdd/dqd, d qdd/dtau
    from the compiled forward dynamics, each to DIFFERENCE_RELATIVE (step STEP, 20 states)."""
    robot = robots[name]
    dynamics = ours.compiled(robot, False)
    worst = {}
    for k, (q, qd, qdd, tau) in enumerate(zip(*(values[:20] for values in states_of(robot, seed=25).values()))):
        _, dtau_dq, dtau_dqd = dynamics.inverse_dynamics_derivatives(q, qd, qdd)
        qdd_value, dqdd_dq, dqdd_dqd, minv = dynamics.forward_dynamics_derivatives(q, qd, tau)
        expected = {
            "dtau_dq": (dtau_dq, central_difference(lambda x: dynamics.inverse_dynamics(x, qd, qdd), q, STEP)),
            "dtau_dqd": (dtau_dqd, central_difference(lambda x: dynamics.inverse_dynamics(q, x, qdd), qd, STEP)),
            "dqdd_dq": (dqdd_dq, central_difference(lambda x: dynamics.forward_dynamics(x, qd, tau), q, STEP)),
            "dqdd_dqd": (dqdd_dqd, central_difference(lambda x: dynamics.forward_dynamics(q, x, tau), qd, STEP)),
            "Minv": (minv, central_difference(lambda x: dynamics.forward_dynamics(q, qd, x), tau, STEP)),
        }
        np.testing.assert_array_equal(qdd_value, dynamics.forward_dynamics(q, qd, tau))
        for key, (value, difference) in expected.items():
            scale = np.linalg.norm(difference)
            error = np.linalg.norm(value - difference) / scale if scale > 0.0 else np.linalg.norm(value)
            worst[key] = max(worst.get(key, 0.0), error)
    assert all(error <= DIFFERENCE_RELATIVE for error in worst.values()), worst


def test_a_robot_with_a_singular_mass_matrix_has_everything_but_the_forward_dynamics(ours):
    """ur5_point_masses: joint 6 moves nothing; its kinematics and inverse-dynamics
    derivatives still equal Pinocchio's."""
    robot = load(TEST_ROBOTS / "idealised" / "ur5_point_masses.toml")
    functions = ours.model(robot, False).functions
    assert not set(FORWARD_DYNAMICS) & set(functions)
    states = states_of(robot, seed=26)
    reference = pinocchio_values(robot, states)
    for quantity in FORWARD_DYNAMICS:
        reference.pop(quantity)
    for backend in BACKENDS:
        assert_agree(ours, backend, robot, reference, states, f"ur5_point_masses {backend}")
