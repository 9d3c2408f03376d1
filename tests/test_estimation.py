"""The estimation's claims (wamrc.identification: filtering, least_squares, consistent) on a
perturbed WAM nobody tuned the estimation for: wam7_friction with every link's mass and COM
inertia scaled by 1 + U(-0.3, 0.3), its COM moved by U(-2, 2) cm per axis, a 0.25 kg payload
fixed to link 7 off its axis, every rotor inertia and viscous coefficient scaled by
1 + U(-0.2, 0.2) and no Coulomb friction (MuJoCo's dry friction is no tanh: see
test_dry_friction_is_outside_the_model_class). The data are `collect`'s: the arm tracking an
excitation in the closed loop, the torque the controller's held command.

- noise-free collected data (qd logged or not): the identified model's torque is the truth's
  to NOISE_FREE (1e-6) of the RMS torque, per joint, by WLS and by plain least squares (OLS);
- a case where the least-squares estimate is physically inconsistent and the semidefinite
  program's constraint, not its prior, is what makes the estimate consistent;
- the standard deviations: over a Monte Carlo of torque-noise seeds, |error| <= 3 sigma as
  often as for Gaussian errors (99.73 %, to the binomial scatter of the sample: slow, 40 seeds,
  at least 99.35 %; default, 6 seeds, at least 98.66 %);
- the excitation's default margin keeps the arm off its joint limits, with half the margin to
  spare, when the controller's model is 30 % wrong about every mass (this arm, and every link
  30 % heavier or lighter, with the payload).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import tomli_w

from gen.base_parameters import base_parameters
from gen.drives import parameter_values
from gen.robot import PARAMETERS_PER_LINK, load
from wamrc.identification.collect import collect, experiment
from wamrc.identification.consistent import (MARGIN, completed_standard, consistent_estimate, inconsistent_links,
                                             pseudo_inertia)
from wamrc.identification.excitation import DEFAULT_MARGIN, design
from wamrc.identification.filtering import DEFAULT_CUTOFF
from wamrc.identification.identify import Model, identify, regression
from wamrc.identification.least_squares import estimate
from wamrc.identification.log import Log, read_log
from wamrc.identification.robot_file import FILES_DIR, link_inertia

NOMINAL = FILES_DIR / "wam7_friction.toml"
NOISE_FREE = 1e-6
PAYLOAD = (0.25, (0.01, -0.01, 0.03))  # kg, COM in frame 7 [m] (a point mass)


def perturbed_truth(folder: Path, seed: int = 26, masses: float | None = None) -> Path:
    """The module docstring's true arm, written as a robot file (`masses`: every link's mass and
    inertia scaled by that factor instead of a random one)."""
    rng = np.random.default_rng(seed)
    data = tomllib.loads(NOMINAL.read_text())
    data["name"] = "wam7_perturbed"
    for link in data["link"]:
        factor = 1.0 + rng.uniform(-0.3, 0.3) if masses is None else masses
        link["mass"] *= factor
        link["inertia"] = [value * factor for value in link["inertia"]]
        link["com"] = [value + rng.uniform(-0.02, 0.02) for value in link["com"]]
        for key in ("rotor_inertia", "viscous"):
            link[key] *= 1.0 + rng.uniform(-0.2, 0.2)
        link["coulomb"] = 0.0
    # the payload: standard parameters add (m, m c, inertia about the frame origin)
    last = data["link"][-1]
    mass, com = PAYLOAD
    ixx, iyy, izz, ixy, ixz, iyz = last["inertia"]
    c = np.array(last["com"])
    about_origin = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) \
        + last["mass"] * (c @ c * np.eye(3) - np.outer(c, c))
    p = np.array(com)
    about_origin = about_origin + mass * (p @ p * np.eye(3) - np.outer(p, p))
    first = last["mass"] * c + mass * p
    total = last["mass"] + mass
    standard = [total, *first, about_origin[0, 0], about_origin[0, 1], about_origin[1, 1], about_origin[0, 2],
                about_origin[1, 2], about_origin[2, 2]]
    total, com_all, tensor = link_inertia(np.array(standard))
    last["mass"], last["com"], last["inertia"] = float(total), [float(v) for v in com_all], [float(v) for v in tensor]
    path = folder / f"wam7_perturbed_{seed}_{masses}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("estimation")


@pytest.fixture(scope="module")
def truth(folder) -> Path:
    return perturbed_truth(folder)


@pytest.fixture(scope="module")
def model() -> Model:
    return Model.of(load(NOMINAL))


@pytest.fixture(scope="module")
def excitation(folder) -> Path:
    """A short excitation designed by `excite`'s optimiser for the nominal arm (4 s, 3 harmonics)."""
    path = folder / "excitation.toml"
    path.write_text(design(load(NOMINAL), 4.0, 3, seed=0, iterations=8).to_toml("tests/test_estimation.py"))
    return path


def collected(truth: Path, excitation: Path, encoder_counts: int | None = None, periods: int = 4):
    """`collect` of the truth (CT on the rigid nominal model, no noise)."""
    robot = load(truth)
    spec = experiment(robot, excitation, periods, encoder_counts, "D0", 0, NOMINAL, controller_drives=False)
    return collect(robot, spec, np.zeros(robot.ndof), ["tests/test_estimation.py"])


def beta_true(model: Model, truth: Path) -> np.ndarray:
    return model.base.values(np.array(parameter_values(load(truth), True)))


def torque_error(data, beta: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per joint, RMS of A (beta - reference) over the RMS of the rows' torque."""
    difference = data.regressor @ (beta - reference)
    return np.sqrt(np.mean(difference ** 2, axis=0) / np.mean(data.torque ** 2, axis=0))


@pytest.mark.parametrize("velocities", [False, True], ids=["q only", "q and qd"])
def test_noise_free_collected_data_give_the_true_torque(velocities, folder, truth, excitation, model):
    """collect -> identify, noise-free: the identified model's torque (LS by WLS and by OLS, and
    the consistent SDP estimate) is the true arm's to 1e-6 of the RMS torque of every joint."""
    log = read_log(collected(truth, excitation).write(folder / f"clean_{velocities}.csv", velocities))
    reference = beta_true(model, truth)
    identification = identify(model, log)
    assert identification.data.sampling == "held"
    errors = {"wls": torque_error(identification.data, identification.ls.beta, reference),
              "sdp": torque_error(identification.data, identification.beta_sdp, reference),
              "ols": torque_error(identification.data, identify(model, log, weighting="ols").ls.beta, reference),
              "truth residual": identification.relative_residual(reference)}
    for name, error in errors.items():
        print(f"{name}: torque error / RMS torque per joint {np.array2string(error, precision=2)}")
        assert error.max() <= NOISE_FREE, name
    # the held torque read as instantaneous (the old model) is biased by about pi f Ts
    instantaneous = regression(model, log, DEFAULT_CUTOFF, "sampled")
    assert identification.relative_residual(reference, instantaneous).max() > 100 * NOISE_FREE


TORQUE_NOISE = 0.005  # standard deviation, fraction of each joint's continuous torque (effort)


@pytest.fixture(scope="module")
def motion(truth, excitation):
    """The truth tracking the excitation with the WAM's 4096-count encoders (q quantised), the
    torque noise-free: the noisy logs below add seeded torque noise to it."""
    return collected(truth, excitation, encoder_counts=4096)


def noisy_log(motion, truth: Path, seed: int) -> Log:
    effort = np.array([link.effort for link in load(truth).links])
    noise = TORQUE_NOISE * effort * np.random.default_rng(seed).standard_normal(motion.tau.shape)
    return Log(Path(f"noisy_{seed}.csv"), "", motion.rollout.time, motion.q, motion.tau + noise, None)


def coverage(motion, truth: Path, model: Model, seeds: range) -> np.ndarray:
    """(beta_ls - beta_true) / sigma_ls of every base parameter, one row per noise seed."""
    reference = beta_true(model, truth)
    rows = []
    for seed in seeds:
        data = regression(model, noisy_log(motion, truth, seed), DEFAULT_CUTOFF)
        ls = estimate(data.regressor, data.torque)
        rows.append((ls.beta - reference) / ls.sigma)
    return np.array(rows)


GAUSSIAN_OUTSIDE = 2.0 * scipy.stats.norm.sf(3.0)
"""P(|z| > 3) for calibrated deviations: 0.27 %."""


def assert_calibrated(z: np.ndarray) -> None:
    """3 sigma covers the errors as it covers Gaussian ones (>= 99.73 %, which the issue's
    >= 99 % asks less than): no more errors beyond 3 sigma than a calibrated estimate gives with
    probability 0.999 (the binomial quantile: 5 of 372 errors, 16 of 2480), and the sigmas are not
    inflated either: the errors' spread in sigmas is 1 within the sampling scatter and the
    correlation left by the filter."""
    inside, spread = float(np.mean(np.abs(z) <= 3.0)), float(z.std())
    outside = int(np.sum(np.abs(z) > 3.0))
    allowed = int(scipy.stats.binom.ppf(0.999, z.size, GAUSSIAN_OUTSIDE))
    print(f"{z.size} errors: {inside:.2%} within 3 sigma ({outside} beyond, at most {allowed} allowed), largest "
          f"{np.abs(z).max():.2f} sigma, spread {spread:.3f}")
    assert outside <= allowed
    assert 0.8 <= spread <= 1.25


def test_the_standard_deviations_cover_the_truth(motion, truth, model):
    """Six torque-noise seeds on the encoders' quantised motion (the slow test: forty)."""
    assert_calibrated(coverage(motion, truth, model, range(6)))


@pytest.mark.slow
def test_the_standard_deviations_cover_the_truth_over_forty_seeds(motion, truth, model):
    assert_calibrated(coverage(motion, truth, model, range(100, 140)))


def inverse_root(matrix: np.ndarray) -> np.ndarray:
    """matrix^-1/2 of a symmetric positive definite matrix."""
    values, vectors = np.linalg.eigh(matrix)
    return vectors @ np.diag(values ** -0.5) @ vectors.T


def unconstrained_optimum(matrix: np.ndarray, beta: np.ndarray, information: np.ndarray, nominal: np.ndarray,
                          ndof: int, prior_weight: float) -> np.ndarray:
    """The minimiser of the consistent estimate's objective (wamrc.identification.consistent)
    without its constraints, by the normal equations here: the objective is quadratic,
    ||R (K pi - beta)||^2 + lambda sum_i ||J0_i^-1/2 (J_i - J0_i) J0_i^-1/2||_F^2 / 2."""
    count = matrix.shape[1]
    rows, targets = [information @ matrix], [information @ beta]
    basis = [pseudo_inertia(row) for row in np.eye(PARAMETERS_PER_LINK)]
    for i in range(ndof):
        block = slice(PARAMETERS_PER_LINK * i, PARAMETERS_PER_LINK * (i + 1))
        j0 = pseudo_inertia(nominal[block])
        whitening = inverse_root(j0)
        linear = np.zeros((16, count))
        linear[:, block] = np.column_stack([(whitening @ b @ whitening).ravel() for b in basis])
        scale = np.sqrt(prior_weight / 2.0)
        rows.append(scale * linear)
        targets.append(scale * (whitening @ j0 @ whitening).ravel())
    return np.linalg.lstsq(np.vstack(rows), np.concatenate(targets), rcond=None)[0]


def test_the_semidefinite_constraint_is_what_makes_the_estimate_consistent(motion, truth, model):
    """Noisy data and a weak prior (lambda = 1e-4): the least-squares estimate (completed with
    the nominal parameters) and the optimum of the SDP's objective without its constraints are
    both physically inconsistent; the SDP's estimate is consistent, with the constraint active
    (some link's pseudo-inertia at the margin), and its objective is no lower than the
    unconstrained optimum's."""
    data = regression(model, noisy_log(motion, truth, 7), DEFAULT_CUTOFF)
    ls = estimate(data.regressor, data.torque)
    weight = 1e-4
    matrix, nominal = model.base.matrix, model.nominal
    free = unconstrained_optimum(matrix, ls.beta, ls.information, nominal, 7, weight)
    assert inconsistent_links(completed_standard(matrix, ls.beta, nominal), 7)
    assert inconsistent_links(free, 7), "the prior alone keeps this estimate consistent: no test of the constraint"
    pi = consistent_estimate(matrix, ls.beta, ls.information, nominal, 7, weight)
    assert inconsistent_links(pi, 7) == []
    smallest = []
    for i in range(7):
        block = slice(PARAMETERS_PER_LINK * i, PARAMETERS_PER_LINK * (i + 1))
        j0 = pseudo_inertia(nominal[block])
        whitening = inverse_root(j0)
        smallest.append(np.linalg.eigvalsh(whitening @ pseudo_inertia(pi[block]) @ whitening)[0])
    print(f"J0^-1/2 J J0^-1/2 smallest eigenvalue per link: {np.array2string(np.array(smallest), precision=3)}")
    assert min(smallest) == pytest.approx(MARGIN, rel=1e-2, abs=1e-6)  # the constraint J >= MARGIN J0 is active

    def objective(x: np.ndarray) -> float:
        value = float(np.sum((ls.information @ (matrix @ x - ls.beta)) ** 2))
        for i in range(7):
            block = slice(PARAMETERS_PER_LINK * i, PARAMETERS_PER_LINK * (i + 1))
            j0 = pseudo_inertia(nominal[block])
            whitening = inverse_root(j0)
            value += weight * 0.5 * float(np.sum((whitening @ (pseudo_inertia(x[block]) - j0) @ whitening) ** 2))
        return value

    assert objective(pi) >= objective(free) * (1.0 - 1e-9)


DEFAULT_EXCITATION = Path(__file__).parent / "data" / "wam7_excitation.toml"
"""`python -m wamrc excite --robot wam7` (every default: 10 s, 5 harmonics, the default margin);
checked against its constraints on a fine grid in tests/test_excitation.py."""


@pytest.mark.parametrize("masses", [None, 1.3, 0.7], ids=["random masses", "30 % heavier", "30 % lighter"])
def test_the_default_margin_keeps_the_arm_off_its_limits(masses, folder):
    """The default excitation (designed for the nominal WAM) tracked by `collect`'s defaults
    (CT on the nominal model with its drive terms, 4096-count encoders) for one period: the
    true arm (COMs moved, the payload) stays at least half the margin from every joint limit,
    so no limit engages, with masses and inertias random within +/- 30 % or all 30 % off.
    (The former 0.1 rad margin left the heavier arm 0.04 rad from joint 6's limit.)"""
    truth = perturbed_truth(folder, 26, masses)
    robot = load(truth)
    spec = experiment(robot, DEFAULT_EXCITATION, 1, 4096, "D0", 0, NOMINAL)
    rollout = collect(robot, spec, np.zeros(robot.ndof), []).rollout
    low, high = (np.array([link.limits[side] for link in robot.links]) for side in (0, 1))
    distance = np.minimum(rollout.q - low, high - rollout.q).min(axis=0)
    print(f"closest approach to a limit per joint [rad]: {np.array2string(distance, precision=3)}; largest "
          f"tracking error {np.abs(rollout.error).max():.3f} rad")
    assert rollout.info["samples_at_joint_limits"] == 0
    assert distance.min() >= DEFAULT_MARGIN / 2.0
