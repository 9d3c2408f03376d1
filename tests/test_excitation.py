"""The Fourier excitation (wamrc.identification.excitation): the series against finite
differences and its closed form, periodicity, the optimised design within its bounds and better
conditioned than its random start, the infeasible case, determinism, the EXC.toml format and
the experiment reference that tracks it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from gen.robot import load
from wamrc.__main__ import main as wamrc_main
from wamrc.experiments.runner import resolve
from wamrc.experiments.schema import parse_experiment
from wamrc.identification.excitation import (DEFAULT_ACCELERATION, DEFAULT_MARGIN, DEFAULT_VELOCITY, SCHATTEN,
                                             FourierExcitation, _Condition, coefficients, design, load_excitation,
                                             regressor_of, violations)

PERIOD, HARMONICS = 4.0, 2  # a small design: planar2 in about 2 s


def random_excitation(ndof: int = 2, harmonics: int = 3, period: float = 2.5, seed: int = 1) -> FourierExcitation:
    rng = np.random.default_rng(seed)
    return FourierExcitation("test", period, tuple(rng.uniform(-1, 1, ndof)),
                             tuple(map(tuple, rng.uniform(-1, 1, (ndof, harmonics)))),
                             tuple(map(tuple, rng.uniform(-1, 1, (ndof, harmonics)))))


def limited_planar2():
    """planar2 with position limits (they do not change its generated code)."""
    robot = load("planar2")
    limits = ((-0.6, 0.9), (-1.2, 0.4))
    return dataclasses.replace(robot, links=tuple(dataclasses.replace(link, limits=lim)
                                                  for link, lim in zip(robot.links, limits)))


def test_derivatives_match_central_differences():
    excitation = random_excitation()
    t = np.linspace(0.0, 5.0, 37)
    step = 1e-5
    q, qd, qdd = excitation(t)
    ahead, behind = excitation(t + step), excitation(t - step)
    np.testing.assert_allclose(qd, (ahead.position - behind.position) / (2 * step), atol=1e-8)
    np.testing.assert_allclose(qdd, (ahead.velocity - behind.velocity) / (2 * step), atol=1e-8)


def test_one_harmonic_closed_form():
    w = 2 * math.pi / 3.0
    excitation = FourierExcitation("test", 3.0, (0.4,), ((0.7,),), ((-0.2,),))
    t = np.linspace(0.0, 3.0, 11)
    q, qd, qdd = excitation(t)
    np.testing.assert_allclose(q[:, 0], 0.4 + 0.7 / w * np.sin(w * t) + 0.2 / w * np.cos(w * t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(qd[:, 0], 0.7 * np.cos(w * t) - 0.2 * np.sin(w * t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(qdd[:, 0], -0.7 * w * np.sin(w * t) - 0.2 * w * np.cos(w * t), rtol=0, atol=1e-14)


def test_periodic():
    excitation = random_excitation()
    t = np.linspace(0.0, 2.5, 50)
    for now, later in zip(excitation(t), excitation(t + 2 * excitation.period)):
        np.testing.assert_allclose(now, later, atol=1e-12)


@pytest.fixture(scope="module")
def designed():
    robot = limited_planar2()
    return robot, design(robot, PERIOD, HARMONICS, velocity=(1.0, 0.8), acceleration=(3.0, 2.5), margin=0.05)


def test_design_within_bounds_on_a_fine_grid(designed):
    robot, excitation = designed
    worst = violations(excitation, robot, 200_000)
    assert (worst <= 0.0).all(), worst
    q, qd, qdd = excitation(np.linspace(0.0, PERIOD, 20_001))
    assert q[:, 0].min() >= -0.6 + 0.05 and q[:, 1].max() <= 0.4 - 0.05
    assert (np.abs(qd).max(axis=0) <= [1.0, 0.8]).all() and (np.abs(qdd).max(axis=0) <= [3.0, 2.5]).all()


def test_design_improves_the_condition_number(designed):
    robot, excitation = designed
    assert excitation.condition_number < 0.9 * excitation.start_condition_number
    assert excitation.base_parameters == 6 and not excitation.drives  # planar2: 6 base parameters


def test_condition_number_is_the_svd_of_the_stacked_regressor_from_casadi(designed):
    """cond(W) recomputed independently: CasADi's base regressor (gen.base_parameters), numpy SVD."""
    import casadi as ca

    from gen.base_parameters import base_regressor

    robot, excitation = designed
    q, qd, qdd = (ca.SX.sym(name, 2) for name in ("q", "qd", "qdd"))
    function = ca.Function("Yb", [q, qd, qdd], [base_regressor(robot, False, q, qd, qdd)])
    t = np.arange(excitation.samples) * (PERIOD / excitation.samples)
    states = excitation(t)
    stacked = np.vstack([np.array(function(*(s[k] for s in states))) for k in range(len(t))])
    sigma = np.linalg.svd(stacked, compute_uv=False)
    assert sigma[0] / sigma[-1] == pytest.approx(excitation.condition_number, rel=1e-9)


def test_objective_is_the_schatten_condition_number_with_its_gradient():
    """log10 kappa_q(W) = log10 ((sum sigma^q)(sum sigma^-q))^(1/q) from numpy's SVD of W, between
    log10 cond and log10 cond + (2/q) log10 NBASE; its gradient is its central difference
    (relative 1e-6 of the gradient's size) at a random point of planar2 and of wam7."""
    for name, period, harmonics in (("planar2", PERIOD, HARMONICS), ("wam7", 10.0, 3)):
        robot = load(name)
        samples = 20 * harmonics
        t = np.arange(samples) * (period / samples)
        objective = _Condition(regressor_of(robot, False), t, period, harmonics, robot.ndof)
        x = coefficients(random_excitation(robot.ndof, harmonics, period, seed=3)) * 0.5
        sigma = np.linalg.svd(objective.stacked(x), compute_uv=False)
        kappa = ((sigma ** SCHATTEN).sum() * (sigma ** -SCHATTEN).sum()) ** (1.0 / SCHATTEN)
        value = objective.value(x.ravel())
        assert value == pytest.approx(math.log10(kappa), rel=1e-12)
        cond = math.log10(sigma[0] / sigma[-1])
        assert cond <= value <= cond + 2.0 / SCHATTEN * math.log10(len(sigma))
        gradient = objective.gradient(x.ravel())
        step = 1e-5
        differences = np.array([(objective.value(x.ravel() + step * e) - objective.value(x.ravel() - step * e))
                                / (2 * step) for e in np.eye(x.size)])
        np.testing.assert_allclose(gradient, differences, rtol=0, atol=1e-6 * np.abs(differences).max())


def test_design_is_robust_to_rounding_level_changes(designed):
    """The optimiser converges (to a local minimiser, which a bound one ulp larger does not
    move): the same cond to far better than its stored precision's consequence (measured 4e-10)."""
    robot, excitation = designed
    nudged = design(robot, PERIOD, HARMONICS, velocity=(np.nextafter(1.0, 2.0), 0.8), acceleration=(3.0, 2.5),
                    margin=0.05)
    assert "converged in" in excitation.optimiser and "converged in" in nudged.optimiser
    assert nudged.condition_number == pytest.approx(excitation.condition_number, rel=1e-6)


DEFAULT_EXCITATION = Path(__file__).parent / "data" / "wam7_excitation.toml"
"""`python -m wamrc excite --robot wam7 --out tests/data/wam7_excitation.toml`: the WAM's default
design, which tests/test_estimation.py tracks on arms the model is wrong about."""


def test_the_committed_default_excitation_meets_its_constraints():
    """The committed design is the default command's (wam7, 10 s, 5 harmonics, seed 0, the
    default margin and bounds: the robot file's velocities, DEFAULT_ACCELERATION), and, checked
    here on a 200,000-point grid rather than by the optimiser's samples, within every bound; its
    cond is the stacked compiled regressor's, recomputed by numpy's SVD."""
    robot = load("wam7")
    excitation = load_excitation(DEFAULT_EXCITATION)
    assert (excitation.robot, excitation.period, excitation.harmonics, excitation.seed) == ("wam7", 10.0, 5, 0)
    assert excitation.position_margin == DEFAULT_MARGIN
    assert excitation.velocity_bound == tuple(link.velocity or DEFAULT_VELOCITY for link in robot.links)
    assert excitation.acceleration_bound == (DEFAULT_ACCELERATION,) * 7
    assert (violations(excitation, robot, 200_000) <= 0.0).all()
    assert "converged in" in DEFAULT_EXCITATION.read_text()
    samples = 20 * excitation.harmonics
    objective = _Condition(regressor_of(robot, True), np.arange(samples) * (10.0 / samples), 10.0, 5, 7)
    assert objective.condition(coefficients(excitation)) == pytest.approx(excitation.condition_number, rel=1e-12)


@pytest.mark.slow
def test_the_wams_default_design_is_the_committed_one_and_robust_to_rounding():
    """`excite --robot wam7` converges to the committed design's cond, and so does the design
    with joint 1's velocity bound one ulp larger (measured 2.7e-8 relative)."""
    robot = load("wam7")
    velocity = np.array([link.velocity or DEFAULT_VELOCITY for link in robot.links])
    first = design(robot)
    velocity[0] = np.nextafter(velocity[0], 10.0)
    second = design(robot, velocity=velocity)
    assert "converged in" in first.optimiser and "converged in" in second.optimiser
    committed = load_excitation(DEFAULT_EXCITATION).condition_number
    for excitation in (first, second):
        assert excitation.condition_number == pytest.approx(committed, rel=1e-6)


def test_toml_round_trip(designed, tmp_path):
    _, excitation = designed
    path = tmp_path / "exc.toml"
    path.write_text(excitation.to_toml("test"))
    assert load_excitation(path) == excitation


def test_command_is_deterministic_and_reports_both_condition_numbers(tmp_path, capsys):
    outputs = []
    for name in ("one.toml", "two.toml"):
        assert wamrc_main(["excite", "--robot", "planar2", "--period", str(PERIOD), "--harmonics", str(HARMONICS),
                           "--out", str(tmp_path / name)]) == 0
        outputs.append((tmp_path / name).read_bytes())
    assert outputs[0] == outputs[1]
    printed = capsys.readouterr().out
    excitation = load_excitation(tmp_path / "one.toml")
    assert f"{excitation.condition_number:.6g} optimised" in printed
    assert f"{excitation.start_condition_number:.6g} at the" in printed
    assert "SLSQP on log10 kappa_24: converged in" in printed
    assert outputs[0].decode().startswith("# Fourier excitation")


@pytest.mark.parametrize("arguments, field", [
    (["--position-margin", "1.7"], "link[6].limits"),
    (["--velocity-bound", "1,2,3"], "--velocity-bound"),
    (["--velocity-bound", "0.001", "--acceleration-bound", "50"], "--velocity-bound"),
])
def test_infeasible_bounds_exit_2_with_one_line_and_nothing_written(tmp_path, capsys, arguments, field):
    out = tmp_path / "exc.toml"
    with pytest.raises(SystemExit) as exit_info:
        wamrc_main(["excite", "--robot", "wam7", *arguments, "--out", str(out)])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and field in error
    assert not out.exists()


def test_experiment_tracks_the_excitation(designed, tmp_path):
    robot, excitation = designed
    (tmp_path / "exc.toml").write_text(excitation.to_toml("test"))
    spec = parse_experiment({"robot": "planar2", "duration": 2.0, "reference": {"excitation": "exc.toml"},
                             "controller": {"law": "ct"}}, tmp_path / "experiment.toml")
    resolved = resolve(spec, robot)
    t = np.arange(resolved.nticks) * spec.sample_time
    for ours, theirs in zip(resolved.reference, excitation(t)):
        np.testing.assert_array_equal(ours, theirs)
    assert resolved.task_period == resolved.design_period == PERIOD and resolved.periodic_from == 0.0


def test_experiment_refuses_an_excitation_of_another_joint_count(tmp_path):
    (tmp_path / "exc.toml").write_text(random_excitation(ndof=3).to_toml("test"))
    spec = parse_experiment({"robot": "planar2", "duration": 1.0, "reference": {"excitation": "exc.toml"}},
                            tmp_path / "experiment.toml")
    with pytest.raises(ValueError, match="reference.excitation: .*3 joints, the robot has 2"):
        resolve(spec)
