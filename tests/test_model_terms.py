"""The model terms a controller and an identification need (issue 11's proof), against Pinocchio
models built by tests/pinocchio_reference.py (no gen code), at STATES seeded random states, to
RELATIVE, with both our CasADi Functions and the C emitted from them:

    C  (coriolis_matrix)  = computeCoriolisMatrix
    Y  (regressor)        = computeJointTorqueRegressor, its columns mapped from Pinocchio's joint
                            frames to the DH frames (PINOCCHIO_FRAMES); the drive columns are
                            qdd_j, qd_j and tanh(qd_j / w) on row j
    Y pi                  = rnea (+ armature qdd + friction) for random physically valid pi
    Yb (K pi)             = Y pi = tau, rank of Y stacked = NBASE = rank of Yb stacked
    M, tau with drives    = crba, rnea with model.armature = the rotor inertias

and the properties that define C: dM/dt (CasADi's exact derivative of our M, and central
differences of the compiled M) = C + C^T, qd^T (dM/dt - 2C) qd = 0. The thesis' own
derivation (`--derivation trace`: M, V, G, tau from the U_ij trace formulas) equals Pinocchio
as well.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
import pytest
from test_against_pinocchio import ROBOTS, STATES, Implementations, assert_agree, pinocchio_values, random_states, relative_errors

from gen.drives import drive_kinds, parameter_names
from gen.robot import PARAMETERS_PER_LINK, Robot, load

RELATIVE = 1e-12
BACKENDS = ("casadi", "c")
DRIVES = ("wam7", "prismatic_standard", "prismatic_modified")  # robot files with drive data


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request) -> Robot:
    return load(ROBOTS[request.param])


@pytest.fixture(scope="module", params=DRIVES)
def driven(request) -> Robot:
    return load(ROBOTS[request.param])


@pytest.fixture(scope="module")
def ours(tmp_path_factory) -> Implementations:
    return Implementations(tmp_path_factory.mktemp("model_terms"))


@pytest.fixture(params=BACKENDS)
def backend(request) -> str:
    return request.param


def assert_relative(ours: np.ndarray, reference: np.ndarray, what: str, tolerance: float = RELATIVE) -> None:
    worst = float(relative_errors(ours, reference).max())
    assert worst <= tolerance, f"{what}: max relative error {worst:.2e} exceeds {tolerance}"


def random_inertia(rng: np.random.Generator) -> pin.Inertia:
    """A physically valid inertia: mass in [0.2, 5] kg, COM within 0.2 m of the origin,
    principal moments (b + c, a + c, a + b) with a, b, c > 0 (so the triangle inequality holds),
    principal axes at random."""
    a, b, c = rng.uniform(0.001, 0.05, 3)
    rotation = pin.exp3(rng.normal(0.0, 1.0, 3))
    tensor = rotation @ np.diag([b + c, a + c, a + b]) @ rotation.T
    return pin.Inertia(rng.uniform(0.2, 5.0), rng.uniform(-0.2, 0.2, 3), tensor)


def random_inertias(robot: Robot, seed: int) -> list[pin.Inertia]:
    """One random_inertia per link (in DH frame i)."""
    rng = np.random.default_rng(seed)
    return [random_inertia(rng) for _ in robot.links]


def drive_values(robot: Robot, seed: int) -> dict[str, np.ndarray]:
    """Random positive drive parameters per joint for the kinds the file gives (zero otherwise)."""
    rng = np.random.default_rng(seed)
    return {kind: rng.uniform(0.01, 1.0, robot.ndof) for kind in drive_kinds(robot)}


def pinocchio_model(robot: Robot, inertias=None, armature=None) -> pin.Model:
    model = ref.model_from_robot(robot, inertias)
    if armature is not None:
        model.armature = np.asarray(armature, dtype=float)
    return model


def pinocchio_frames(robot: Robot) -> np.ndarray:
    """The 10N x 10N map from our parameters (DH frame i) to those of Pinocchio's model of the
    robot (its joint frame i): block diagonal, each block the linear map of a link's 10
    parameters under the placement of DH frame i in joint frame i, found through Pinocchio's
    own SE3.act from 10 random inertias (the map is linear, and their parameters a basis)."""
    size = PARAMETERS_PER_LINK * robot.ndof
    blocks = np.zeros((size, size))
    rng = np.random.default_rng(7)
    basis = [random_inertia(rng) for _ in range(PARAMETERS_PER_LINK)]
    dh = np.column_stack([inertia.toDynamicParameters() for inertia in basis])
    for i in range(robot.ndof):
        placement = ref.dh_frame_in_joint_frame(robot, i)
        joint = np.column_stack([placement.act(inertia).toDynamicParameters() for inertia in basis])
        window = slice(PARAMETERS_PER_LINK * i, PARAMETERS_PER_LINK * (i + 1))
        blocks[window, window] = joint @ np.linalg.inv(dh)
    return blocks


def pinocchio_each(model: pin.Model, states: dict[str, np.ndarray], algorithm) -> np.ndarray:
    """algorithm(model, data, q, qd, qdd) at every state, stacked."""
    data = model.createData()
    return np.array([np.array(algorithm(model, data, q, qd, qdd)) for q, qd, qdd in
                     zip(states["q"], states["qd"], states["qdd"])])


def coriolis_matrices(model, data, q, qd, qdd):
    return pin.computeCoriolisMatrix(model, data, q, qd).copy()


def regressors(model, data, q, qd, qdd):
    return pin.computeJointTorqueRegressor(model, data, q, qd, qdd).copy()


def rnea(model, data, q, qd, qdd):
    return pin.rnea(model, data, q, qd, qdd).copy()


def mass_matrices(model, data, q, qd, qdd):
    upper = pin.crba(model, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


def friction(robot: Robot, drives: dict[str, np.ndarray], qd: np.ndarray) -> np.ndarray:
    """F_v qd + F_c tanh(qd / w), written out (gen.drives' model)."""
    zero = np.zeros(robot.ndof)
    return drives.get("viscous", zero) * qd + drives.get("coulomb", zero) * np.tanh(qd / (robot.coulomb_width or 1.0))


def with_drives(robot: Robot, pi: np.ndarray, drives: dict[str, np.ndarray]) -> np.ndarray:
    """The full parameter vector: standard parameters pi, then the drive kinds in file order."""
    return np.concatenate([pi, *drives.values()])


def test_coriolis_matrix_equals_pinocchio(robot, ours, backend):
    states = random_states(robot, seed=11)
    reference = pinocchio_each(pinocchio_model(robot), states, coriolis_matrices)
    assert_relative(ours.evaluate(backend, robot, "coriolis_matrix", states), reference, f"{robot.name} {backend} C")


def test_coriolis_matrix_of_run_time_parameters_equals_pinocchio(robot, ours, backend):
    inertias = random_inertias(robot, seed=12)
    p = np.concatenate([inertia.toDynamicParameters() for inertia in inertias])
    states = random_states(robot, seed=13)
    reference = pinocchio_each(pinocchio_model(robot, inertias), states, coriolis_matrices)
    assert_relative(ours.evaluate(backend, robot, "coriolis_matrix", states, p), reference, f"{robot.name} {backend} C(p)")


def test_coriolis_matrix_gives_dM_dt_and_skew_symmetry(robot, ours, backend):
    """dM/dt = C + C^T to 1e-9 and qd^T (dM/dt - 2C) qd = 0 to rounding. dM/dt: CasADi's exact
    directional derivative of our M along qd (casadi), or fourth-order central differences of
    the compiled M along qd (c)."""
    states = random_states(robot, seed=14)
    c = ours.evaluate(backend, robot, "coriolis_matrix", states)
    if backend == "casadi":
        mass = ours.model(robot, False).functions["mass_matrix"]
        q, qd = ca.SX.sym("q", robot.ndof), ca.SX.sym("qd", robot.ndof)
        rate = ca.Function("rate", [q, qd], [ca.jtimes(mass(q), q, qd)], ["q", "qd"], ["M"])
        m_dot = np.array([np.array(rate(x, v)) for x, v in zip(states["q"], states["qd"])])
    else:
        dynamics = ours.compiled(robot, False)

        def central(step: float) -> np.ndarray:
            return (dynamics.mass_matrix(states["q"] + step * states["qd"])
                    - dynamics.mass_matrix(states["q"] - step * states["qd"])) / (2.0 * step)

        m_dot = (4.0 * central(5e-4) - central(1e-3)) / 3.0  # Richardson: O(h^4)
    assert_relative(c + c.transpose(0, 2, 1), m_dot, f"{robot.name} {backend} dM/dt = C + C^T", 1e-9)
    qd = states["qd"]
    power = np.einsum("ki,kij,kj->k", qd, m_dot - 2.0 * c, qd)
    scale = np.einsum("ki,ki->k", qd, qd) * (np.abs(m_dot).max(axis=(1, 2)) + 2.0 * np.abs(c).max(axis=(1, 2)))
    assert np.abs(power / scale).max() <= (1e-13 if backend == "casadi" else 1e-9)


def test_regressor_equals_pinocchio(robot, ours, backend):
    states = random_states(robot, seed=15)
    reference = pinocchio_each(pinocchio_model(robot), states, regressors) @ pinocchio_frames(robot)
    assert_relative(ours.evaluate(backend, robot, "regressor", states), reference, f"{robot.name} {backend} Y")


def test_regressor_and_base_regressor_times_parameters_are_rnea(robot, ours, backend):
    """Y pi = Yb beta = rnea for random physically valid parameters pi, beta = K pi."""
    inertias = random_inertias(robot, seed=16)
    pi = np.concatenate([inertia.toDynamicParameters() for inertia in inertias])
    states = random_states(robot, seed=17)
    reference = pinocchio_each(pinocchio_model(robot, inertias), states, rnea)
    base = ours.model(robot, False).base
    assert_relative(ours.evaluate(backend, robot, "regressor", states) @ pi, reference, f"{robot.name} {backend} Y pi")
    assert_relative(ours.evaluate(backend, robot, "base_regressor", states) @ base.values(pi), reference,
                    f"{robot.name} {backend} Yb beta")


def test_the_base_parameters_are_the_rank_of_the_regressor(robot, ours, backend):
    """rank(Y stacked over the states) = NBASE = rank(Yb stacked) (full column rank), and
    Yb K = Y at every state."""
    states = random_states(robot, seed=18)
    base = ours.model(robot, False).base
    y, yb = (ours.evaluate(backend, robot, quantity, states) for quantity in ("regressor", "base_regressor"))
    assert yb.shape[2] == base.count
    assert np.linalg.matrix_rank(y.reshape(-1, y.shape[2])) == base.count
    assert np.linalg.matrix_rank(yb.reshape(-1, base.count)) == base.count
    assert_relative(yb @ base.matrix, y, f"{robot.name} {backend} Yb K = Y")


def test_drive_model_equals_pinocchio_with_armature(driven, ours, backend):
    """M and tau with the rotor inertias: Pinocchio's crba and rnea with model.armature; the
    baked robot file's values, and random run-time parameters (random physical inertias,
    random drive parameters)."""
    states = random_states(driven, seed=19)
    armature = [link.rotor_inertia or 0.0 for link in driven.links]
    model = pinocchio_model(driven, armature=armature)
    for quantity, algorithm in (("mass_matrix", mass_matrices), ("inverse_dynamics", rnea)):
        assert_relative(ours.evaluate(backend, driven, quantity, states, drives=True),
                        pinocchio_each(model, states, algorithm), f"{driven.name} {backend} drives {quantity}")
    inertias, drives = random_inertias(driven, seed=20), drive_values(driven, seed=21)
    p = with_drives(driven, np.concatenate([inertia.toDynamicParameters() for inertia in inertias]), drives)
    model = pinocchio_model(driven, inertias, drives["rotor_inertia"])
    for quantity, algorithm in (("mass_matrix", mass_matrices), ("inverse_dynamics", rnea)):
        assert_relative(ours.evaluate(backend, driven, quantity, states, p, drives=True),
                        pinocchio_each(model, states, algorithm), f"{driven.name} {backend} drives {quantity}(p)")


def test_drive_regressor_has_the_rotor_and_friction_columns(driven, ours, backend):
    """Y of the drive model: the rigid-body columns (Pinocchio's regressor), then per kind the
    columns qdd_j, qd_j, tanh(qd_j / w) on row j; Y pi = rnea + armature qdd + friction and
    Yb beta the same, for random physical pi and drive parameters."""
    states = random_states(driven, seed=22)
    y = ours.evaluate(backend, driven, "regressor", states, drives=True)
    rigid = PARAMETERS_PER_LINK * driven.ndof
    assert_relative(y[:, :, :rigid], pinocchio_each(pinocchio_model(driven), states, regressors) @ pinocchio_frames(driven),
                    f"{driven.name} {backend} Y rigid columns")
    columns = {"rotor_inertia": states["qdd"], "viscous": states["qd"],
               "coulomb": np.tanh(states["qd"] / (driven.coulomb_width or 1.0))}
    names = parameter_names(driven, drives=True)
    for k, name in enumerate(names[rigid:], start=rigid):
        link, kind = name.split(".")
        j = int(link.removeprefix("link")) - 1
        expected = np.zeros((STATES, driven.ndof))
        expected[:, j] = columns[kind][:, j]
        np.testing.assert_allclose(y[:, :, k], expected, rtol=1e-15, atol=0.0)  # tanh: the C library's or numpy's
    inertias, drives = random_inertias(driven, seed=23), drive_values(driven, seed=24)
    pi = with_drives(driven, np.concatenate([inertia.toDynamicParameters() for inertia in inertias]), drives)
    reference = (pinocchio_each(pinocchio_model(driven, inertias, drives["rotor_inertia"]), states, rnea)
                 + friction(driven, drives, states["qd"]))
    assert_relative(y @ pi, reference, f"{driven.name} {backend} Y pi (drives)")
    base = ours.model(driven, False, drives=True).base
    assert_relative(ours.evaluate(backend, driven, "base_regressor", states, drives=True) @ base.values(pi), reference,
                    f"{driven.name} {backend} Yb beta (drives)")
    assert np.linalg.matrix_rank(y.reshape(-1, len(names))) == base.count


@pytest.mark.parametrize("name", [name for name in DRIVES if name != "wam7"])  # wam7.toml gives no friction
def test_friction_is_the_smooth_sign_model(name, ours, backend):
    """tau_f = F_v qd + F_c tanh(qd / w): the file's values, and random ones through p; speeds
    down to a hundredth of the width, where the sign is smoothed."""
    driven = load(ROBOTS[name])
    rng = np.random.default_rng(25)
    states = {"qd": rng.uniform(-2.0, 2.0, (STATES, driven.ndof)) * 10.0 ** rng.uniform(-4, 0, (STATES, driven.ndof))}
    baked = {kind: np.array([getattr(link, kind) or 0.0 for link in driven.links]) for kind in drive_kinds(driven)}
    np.testing.assert_allclose(ours.evaluate(backend, driven, "friction", states, drives=True),
                               friction(driven, baked, states["qd"]), rtol=1e-14, atol=1e-15)
    drives = drive_values(driven, seed=26)
    p = with_drives(driven, np.array(driven.standard_parameters()), drives)
    np.testing.assert_allclose(ours.evaluate(backend, driven, "friction", states, p, drives=True),
                               friction(driven, drives, states["qd"]), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("name", DRIVES)
def test_trace_derivation_equals_pinocchio(name, ours, backend):
    """python -m gen NAME --derivation trace: M, V, G, tau straight from eqs. 17-22 (both DH
    conventions, prismatic joints); with the drives as well."""
    robot = load(ROBOTS[name])
    states = random_states(robot, seed=27)
    assert_agree(ours.values(backend, robot, states, derivation="trace"), pinocchio_values(pinocchio_model(robot), states),
                 f"{name} {backend} trace")
    armature = [link.rotor_inertia or 0.0 for link in robot.links]
    model = pinocchio_model(robot, armature=armature)
    for quantity, algorithm in (("mass_matrix", mass_matrices), ("inverse_dynamics", rnea)):
        assert_relative(ours.evaluate(backend, robot, quantity, states, drives=True, derivation="trace"),
                        pinocchio_each(model, states, algorithm), f"{name} {backend} trace drives {quantity}")
