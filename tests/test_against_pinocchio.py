"""Our generated dynamics equal Pinocchio's (issue 2's proof).

Reference values come from Pinocchio models built by paths that share no code with gen:
tests/pinocchio_reference.py (DH table -> numpy placements -> pin.Model) and, for the robots we
did not write (Panda, UR5), the vendor URDFs parsed by Pinocchio itself. For each robot and
each of STATES seeded random states (q, qd, qdd) every quantity must agree to RELATIVE:

    M   = crba (upper triangle, symmetrised)       V   = nonLinearEffects - G
    G   = computeGeneralizedGravity                tau = rnea(q, qd, qdd)
    V + G (bias) = nonLinearEffects

with the relative error of one quantity at one state ||ours - reference|| / ||reference||
(Frobenius norm for M). A failing assertion lists the largest error of every quantity.
"Ours" is both the CasADi Functions of gen.model and the C gen.emit generates from them.
The robots include idealised published models (tests/robots/idealised/: point masses, massless
links, slender links, tensors violating the triangle inequality, a prismatic joint, both
conventions), which the generator accepts with warnings.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest

from gen.emit import emit
from gen.model import MATRIX_OUTPUTS, QUANTITIES, SymbolicModel, build_model
from gen.robot import Robot, load
from wamrc.dynamics.compiled import CompiledDynamics

RELATIVE = 1e-12
BACKENDS = ("casadi", "c")
STATES = 100
TEST_ROBOTS = Path(__file__).parent / "robots"
ROBOTS = {
    "wam7": "wam7",
    "panda": "panda",
    "ur5": "ur5",
    "prismatic_standard": TEST_ROBOTS / "prismatic_standard.toml",
    "prismatic_modified": TEST_ROBOTS / "prismatic_modified.toml",
    **{path.stem: path for path in sorted((TEST_ROBOTS / "idealised").glob("*.toml"))},
}


def random_states(robot: Robot, seed: int) -> dict[str, np.ndarray]:
    """STATES rows of q (inside the joint limits where the file gives them), qd and qdd."""
    rng = np.random.default_rng(seed)
    low = np.array([link.limits[0] if link.limits else -np.pi for link in robot.links])
    high = np.array([link.limits[1] if link.limits else np.pi for link in robot.links])
    return {
        "q": rng.uniform(low, high, (STATES, robot.ndof)),
        "qd": rng.uniform(-2.0, 2.0, (STATES, robot.ndof)),
        "qdd": rng.uniform(-5.0, 5.0, (STATES, robot.ndof)),
    }


def pinocchio_values(model: pin.Model, states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    data = model.createData()
    values = {quantity: [] for quantity in QUANTITIES}
    for q, qd, qdd in zip(states["q"], states["qd"], states["qdd"]):
        upper = pin.crba(model, data, q).copy()
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        values["mass_matrix"].append(np.triu(upper) + np.triu(upper, 1).T)
        values["gravity"].append(gravity)
        bias = pin.nonLinearEffects(model, data, q, qd).copy()
        values["bias"].append(bias)
        values["coriolis"].append(bias - gravity)
        values["inverse_dynamics"].append(pin.rnea(model, data, q, qd, qdd).copy())
    return {quantity: np.array(rows) for quantity, rows in values.items()}


def casadi_values(functions: dict[str, ca.Function], states: dict[str, np.ndarray], p=None) -> dict[str, np.ndarray]:
    """Evaluate each of the thesis' CasADi Functions on all states at once (`casadi_evaluate`)."""
    return {quantity: casadi_evaluate(functions[quantity], states, p) for quantity in QUANTITIES}


def casadi_evaluate(function: ca.Function, states: dict[str, np.ndarray], p=None) -> np.ndarray:
    """A Function on all states at once (Function.map): (states, rows, cols) for a matrix
    output (M, C, Y, Yb), (states, rows) otherwise; p (if it takes one) the same for all."""
    count = len(next(iter(states.values())))
    arguments = {name: states[name].T for name in function.name_in() if name != "p"}
    if "p" in function.name_in():
        arguments["p"] = np.tile(np.asarray(p, dtype=float)[:, None], (1, count))
    (output,) = function.name_out()
    result = np.array(function.map(count)(**arguments)[output])
    if output in MATRIX_OUTPUTS:
        rows, cols = function.size_out(0)
        return result.reshape(rows, count, cols).transpose(1, 0, 2)
    return result.T


def compiled_values(dynamics: CompiledDynamics, states: dict[str, np.ndarray], p=None) -> dict[str, np.ndarray]:
    """Call the thesis' compiled C functions on all states at once (`compiled_evaluate`)."""
    return {quantity: compiled_evaluate(dynamics, quantity, states, p) for quantity in QUANTITIES}


def compiled_evaluate(dynamics: CompiledDynamics, quantity: str, states: dict[str, np.ndarray], p=None) -> np.ndarray:
    """One compiled C function on all states at once (a batched call, row-major matrices)."""
    kernel = dynamics.kernels[quantity]
    extra = (np.asarray(p, dtype=float),) if "p" in kernel.inputs else ()
    return kernel(*(states[name] for name in kernel.inputs if name != "p"), *extra)


class Implementations:
    """Our dynamics of each robot, built once per test module: the CasADi Functions of
    gen.model.build_model, and the C that gen.emit generates from them into a temporary folder,
    compiled with the strict flags and loaded by wamrc.dynamics.compiled.CompiledDynamics (the
    libraries in the per-user cache, named by the hash of their source, so that test modules and
    workers share them)."""

    def __init__(self, directory: Path):
        self.directory = directory
        self._models: dict[tuple[str, bool, bool, str], SymbolicModel] = {}
        self._compiled: dict[tuple[str, bool, bool, str], CompiledDynamics] = {}

    def model(self, robot: Robot, runtime_parameters: bool, drives: bool = False,
              derivation: str = "recursive") -> SymbolicModel:
        key = (robot.name, runtime_parameters, drives, derivation)
        if key not in self._models:
            self._models[key] = build_model(robot, runtime_parameters, drives=drives, derivation=derivation)
        return self._models[key]

    def compiled(self, robot: Robot, runtime_parameters: bool, drives: bool = False,
                 derivation: str = "recursive") -> CompiledDynamics:
        key = (robot.name, runtime_parameters, drives, derivation)
        model = self.model(robot, runtime_parameters, drives, derivation)
        if key not in self._compiled:
            self._compiled[key] = CompiledDynamics.load(emit(model, self.directory / "generated"))
        assert self._compiled[key].name == model.name and self._compiled[key].ndof == robot.ndof
        return self._compiled[key]

    def values(self, backend: str, robot: Robot, states, p=None, derivation: str = "recursive") -> dict[str, np.ndarray]:
        return {quantity: self.evaluate(backend, robot, quantity, states, p, derivation=derivation)
                for quantity in QUANTITIES}

    def evaluate(self, backend: str, robot: Robot, quantity: str, states, p=None, drives: bool = False,
                 derivation: str = "recursive") -> np.ndarray:
        """One function of ours on all states (`casadi_evaluate`'s shapes); with p, the
        run-time-parameter variant."""
        variant = (p is not None, drives, derivation)
        if backend == "casadi":
            return casadi_evaluate(self.model(robot, *variant).functions[quantity], states, p)
        return compiled_evaluate(self.compiled(robot, *variant), quantity, states, p)


def relative_errors(ours: np.ndarray, reference: np.ndarray) -> np.ndarray:
    axes = tuple(range(1, reference.ndim))
    scale = np.sqrt((reference ** 2).sum(axis=axes))
    assert np.all(scale > 0.0), "a reference value is exactly zero; relative error undefined"
    return np.sqrt(((ours - reference) ** 2).sum(axis=axes)) / scale


def assert_agree(ours: dict[str, np.ndarray], reference: dict[str, np.ndarray], what: str) -> dict[str, float]:
    worst = {quantity: float(relative_errors(ours[quantity], reference[quantity]).max()) for quantity in QUANTITIES}
    failing = {quantity: error for quantity, error in worst.items() if not error <= RELATIVE}
    assert not failing, f"{what}: max relative error {failing} exceeds {RELATIVE} (all: {worst})"
    return worst


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request) -> Robot:
    return load(ROBOTS[request.param])


@pytest.fixture(scope="module")
def ours(tmp_path_factory) -> Implementations:
    return Implementations(tmp_path_factory.mktemp("pinocchio_crosscheck"))


@pytest.fixture(params=BACKENDS)
def backend(request) -> str:
    return request.param


def test_reference_model_carries_the_dh_frames(robot):
    """The reference itself: Pinocchio's joint frames (times link i's constant DH part, for
    standard DH) are the numpy DH frames."""
    model = ref.model_from_robot(robot)
    data = model.createData()
    for q in random_states(robot, seed=0)["q"][:10]:
        pin.forwardKinematics(model, data, q)
        for i, (link, frame) in enumerate(zip(robot.links, ref.dh_frames(robot, q)), start=1):
            joint = data.oMi[i].homogeneous
            if robot.convention == "standard":
                joint = joint @ ref.dh_constant_part(link, robot.convention)
            np.testing.assert_allclose(joint, frame, rtol=0, atol=1e-14)


def test_reference_dh_frames_of_the_wam_at_zero():
    """wam7.md's forward-kinematics sanity values at q = 0 (d7 = 0.06)."""
    origins = [frame[:3, 3] for frame in ref.dh_frames(load("wam7"), np.zeros(7))]
    expected = {3: (0.045, 0, 0.55), 4: (0, 0, 0.55), 5: (0, 0, 0.85), 6: (0, 0, 0.85), 7: (0, 0, 0.91)}
    for i, origin in expected.items():
        np.testing.assert_allclose(origins[i - 1], origin, rtol=0, atol=1e-15)


def test_constant_model_equals_pinocchio_from_dh(robot, ours, backend):
    states = random_states(robot, seed=1)
    values = ours.values(backend, robot, states)
    assert_agree(values, pinocchio_values(ref.model_from_robot(robot), states), f"{robot.name} {backend}")


def test_parameter_vector_is_pinocchios_dynamic_parameters(robot):
    expected = np.concatenate([ref.link_inertia(link).toDynamicParameters() for link in robot.links])
    np.testing.assert_allclose(robot.standard_parameters(), expected, rtol=1e-15, atol=1e-15)


def test_parameter_model_with_standard_parameters_equals_pinocchio(robot, ours, backend):
    states = random_states(robot, seed=2)
    values = ours.values(backend, robot, states, robot.standard_parameters())
    assert_agree(values, pinocchio_values(ref.model_from_robot(robot), states), f"{robot.name} {backend} p = standard")


def test_parameter_model_with_perturbed_parameters_equals_pinocchio(robot, ours, backend):
    """Other (physical) inertias: mass x U(0.5, 2), COM moved by up to 5 cm, tensor about the COM
    scaled by U(0.8, 1.25) and rotated; p is Pinocchio's toDynamicParameters of them."""
    rng = np.random.default_rng(3)
    perturbed = []
    for link in robot.links:
        rotation = pin.exp3(rng.normal(0.0, 0.5, 3))
        tensor = rotation @ (np.array(link.inertia_tensor()) * rng.uniform(0.8, 1.25)) @ rotation.T
        com = np.array(link.com) + rng.uniform(-0.05, 0.05, 3)
        perturbed.append(pin.Inertia(link.mass * rng.uniform(0.5, 2.0), com, tensor))
    p = np.concatenate([inertia.toDynamicParameters() for inertia in perturbed])
    assert not np.allclose(p, robot.standard_parameters())
    states = random_states(robot, seed=4)
    values = ours.values(backend, robot, states, p)
    reference = pinocchio_values(ref.model_from_robot(robot, perturbed), states)
    assert_agree(values, reference, f"{robot.name} {backend} p = perturbed")


@pytest.mark.parametrize("name, urdf_model", [("panda", ref.panda_arm_urdf_model), ("ur5", ref.ur5_urdf_model)])
def test_vendor_robot_equals_pinocchio_from_urdf(name, urdf_model, ours, backend):
    """Panda: the URDF without panda_hand, panda_hand_tcp and the fingers (removed from the XML
    before parsing, so nothing is merged into link 7; see test_robot_files_match_urdf). UR5:
    the URDF's zero pose is the DH zero pose and its joint angles are q (checked there too),
    so q is passed unchanged; its 12-digit pi/2 in joint origins is read as pi/2
    (gen.urdf_models.ROUNDED_ANGLES)."""
    robot = load(name)
    states = random_states(robot, seed=5)
    values = ours.values(backend, robot, states)
    assert_agree(values, pinocchio_values(urdf_model(), states), f"{name} {backend} vs its URDF")
