"""`python -m wamrc identify` (wamrc.identification) on data that MuJoCo makes, not our regressor:

- a WAM with rotor inertias and friction (the shipped wamrc/identification/files/wam7_friction.toml
  is the nominal robot file; the data come from a TRUE robot, the same arm with every link's mass, COM and inertia and
  every drive parameter perturbed), a periodic Fourier trajectory per joint at 1 kHz
  (wamrc.identification.synthetic), the torque from mujoco.mj_inverse (armature = rotor inertia,
  damping = viscous) plus the Coulomb term in closed form;
- noise-free with exact q, qd: the LS base parameters equal K pi_true to NOISE_FREE relative,
  relative to max(|beta_k|, NEGLIGIBLE ||tau|| / ||Yb_k||), i.e. to |beta_k| itself except for
  the base parameters whose whole torque is below NEGLIGIBLE (1e-5) of the measured torque (the
  wrist's smallest products of inertia), which are compared with the value that would make
  that much torque;
- quantised encoders (step 2 pi / (4096 transmission_j)), no qd, Gaussian torque noise: most LS
  errors within 3 sigma, the torque of a held-out trajectory predicted to HELDOUT of its RMS on
  joints 1-4, the LS estimate mapped to standard parameters physically inconsistent on some links
  and the SDP estimate on none;
- the identified file regenerates (`python -m gen FILE`, no warnings) and its tau (compiled
  inverse dynamics + friction) is the data's;
- bad input: one line naming the file and the problem, exit 2, nothing written.
"""

from __future__ import annotations

import csv
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from figure_check import Drawn, bars, curves

from gen.base_parameters import base_parameters
from gen.drives import parameter_values
from gen.robot import load
from wamrc.__main__ import main as wamrc_main
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.identification.consistent import consistent_estimate, inconsistent_links, pseudo_inertia
from wamrc.identification.filtering import DEFAULT_CUTOFF
from wamrc.identification import report as report_module
from wamrc.identification.identify import Model, identify, regression
from wamrc.identification.least_squares import estimate
from wamrc.identification.log import log_text, read_log
from wamrc.identification.robot_file import FILES_DIR, identified_text, link_inertia
from wamrc.identification.synthetic import fourier_trajectory, mujoco_torque

ROBOTS = Path(__file__).parent / "robots"
NOMINAL = FILES_DIR / "wam7_friction.toml"
RATE = 1000.0  # Hz
DURATION = 15.0  # s
NOISE_FREE = 1e-6
NEGLIGIBLE = 1e-5
HELDOUT = 0.05
TORQUE_NOISE = 0.005  # standard deviation, fraction of each joint's continuous torque (effort)
ENCODER_COUNTS = 4096  # per motor revolution


def true_robot_file(folder: Path, seed: int = 11) -> Path:
    """The nominal file with every link's mass and COM inertia scaled by 1 + U(-0.15, 0.15), its
    COM moved by U(-5, 5) mm per axis, and every drive parameter scaled by 1 + U(-0.2, 0.2)."""
    rng = np.random.default_rng(seed)
    data = tomllib.loads(NOMINAL.read_text())
    data["name"] = "wam7_true"
    for link in data["link"]:
        factor = 1.0 + rng.uniform(-0.15, 0.15)
        link["mass"] *= factor
        link["inertia"] = [value * factor for value in link["inertia"]]
        link["com"] = [value + rng.uniform(-0.005, 0.005) for value in link["com"]]
        for key in ("rotor_inertia", "viscous", "coulomb"):
            link[key] *= 1.0 + rng.uniform(-0.2, 0.2)
    path = folder / "wam7_true.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def noisy(robot, seed: int, duration: float = DURATION) -> tuple[np.ndarray, ...]:
    """(t, q, tau, qd = None) of the Fourier trajectory `seed` as the arm's sensors give it: q
    quantised by the encoders, tau with Gaussian noise, no qd."""
    t, q, qd, qdd = fourier_trajectory(robot, duration, RATE, seed)
    tau = mujoco_torque(robot, q, qd, qdd)
    rng = np.random.default_rng(seed + 1000)
    step = 2.0 * np.pi / (ENCODER_COUNTS * np.array([link.transmission for link in robot.links]))
    effort = np.array([link.effort for link in robot.links])
    return t, np.round(q / step) * step, tau + rng.normal(size=tau.shape) * TORQUE_NOISE * effort, None


def write_log(path: Path, t, q, tau, qd) -> Path:
    path.write_text(log_text(t, q, tau, qd, comments=("synthetic: MuJoCo inverse dynamics",)))
    return path


def run_identify(capsys, *arguments: str) -> tuple[int, str, str]:
    """`python -m wamrc identify ARGUMENTS --torque sampled` (the synthetic torque is MuJoCo's
    inverse dynamics at the samples, not a held command) in this process: (status, stdout, stderr)."""
    try:
        status = wamrc_main(["identify", *map(str, arguments), "--torque", "sampled"])
    except SystemExit as exit_:
        status = exit_.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def read_parameters(path: Path) -> dict[str, np.ndarray]:
    with path.open() as file:
        rows = list(csv.DictReader(file))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0] if key not in ("index", "expression")}


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("identification")


@pytest.fixture(scope="module")
def truth(folder) -> Path:
    return true_robot_file(folder)


@pytest.fixture(scope="module")
def model() -> Model:
    """The nominal model, compiled once (so no command below prints the cache's first-use line)."""
    return Model.of(load(NOMINAL))


def beta_true(truth_path: Path) -> np.ndarray:
    return base_parameters(load(NOMINAL), True).values(parameter_values(load(truth_path), True))


@pytest.fixture(scope="module")
def clean(folder, truth) -> dict:
    """The noise-free log (exact q, qd) of trajectory 1 and its exact states and torque."""
    t, q, qd, qdd = fourier_trajectory(load(truth), DURATION, RATE, 1)
    tau = mujoco_torque(load(truth), q, qd, qdd)
    return {"path": write_log(folder / "clean.csv", t, q, tau, qd), "q": q, "qd": qd, "qdd": qdd, "tau": tau}


def test_noise_free_data_give_the_base_parameters_and_a_file_that_regenerates(folder, truth, model, clean, capsys):
    data, q, qd, qdd, tau = (clean[key] for key in ("path", "q", "qd", "qdd", "tau"))
    out, report = folder / "clean_id.toml", folder / "clean_report"
    status, stdout, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out,
                                          "--report", report, "--truth", truth)
    assert status == 0 and stderr == "", stderr
    assert "warning" not in stdout
    beta = read_parameters(report / "parameters.csv")["beta_ls"]
    expected = beta_true(truth)
    full = model.dynamics.base_regressor(q, qd, qdd).reshape(-1, len(expected))
    torque_scale = NEGLIGIBLE * np.linalg.norm(tau) / np.linalg.norm(full, axis=0)
    errors = np.abs(beta - expected) / np.maximum(np.abs(expected), torque_scale)
    print(f"noise-free: max relative error {errors.max():.2e}; {np.sum(torque_scale > np.abs(expected))} of "
          f"{len(expected)} base parameters make less than {NEGLIGIBLE:g} of the torque")
    assert errors.max() <= NOISE_FREE

    # the identified file: no warnings from the robot-file validator or the generator, and its tau
    written = load(out)
    assert written.warnings == ()
    assert "clean.csv" in out.read_text() and read_log(data).sha256 in out.read_text()
    generated = folder / "generated"
    for options in ((), ("--drives",)):
        result = subprocess.run([sys.executable, "-m", "gen", str(out), "--out", str(generated), *options],
                                capture_output=True, text=True)
        assert result.returncode == 0 and "warning" not in result.stderr, result.stderr
    dynamics = CompiledDynamics.load(generated / "wam7_friction_id_drives")
    predicted = dynamics.inverse_dynamics(q, qd, qdd) + dynamics.friction(qd)
    relative = np.sqrt(np.mean((predicted - tau) ** 2, axis=0) / np.mean(tau ** 2, axis=0))
    print(f"noise-free: identified file's tau, RMS error relative to RMS torque per joint {relative}")
    assert relative.max() <= 1e-6


def test_noisy_data_estimates_within_their_deviations_and_predict_held_out_torque(folder, truth, model, capsys,
                                                                                monkeypatch):
    """Noisy data: most LS errors within 3 sigma, the held-out torque predicted to HELDOUT on
    joints 1-4, LS inconsistent and the SDP consistent; and the report's figures draw what they say: the held-out measured and predicted
    torque of every joint (the identified file's prediction, computed here), and every base
    parameter's LS error in sigmas against the truth with the 3-sigma lines."""
    drawn = Drawn(monkeypatch, report_module)
    true = load(truth)
    data = write_log(folder / "noisy.csv", *noisy(true, seed=2))
    heldout = write_log(folder / "heldout.csv", *noisy(true, seed=3))
    out, report = folder / "noisy_id.toml", folder / "noisy_report"
    status, stdout, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out,
                                          "--report", report, "--truth", truth, "--validate", heldout)
    assert status == 0 and stderr == "", stderr
    parameters = read_parameters(report / "parameters.csv")
    z = (parameters["beta_ls"] - beta_true(truth)) / parameters["sigma_ls"]
    print(f"noisy: |error| / sigma per base parameter {np.round(np.abs(z), 2)}")
    assert np.mean(np.abs(z) <= 3.0) >= 0.9 and np.abs(z).max() <= 6.0

    # the held-out prediction of the written file, computed here from its own parameters
    written = load(out)
    assert written.warnings == ()
    identification = identify(model, read_log(data), torque="sampled")
    held = read_log(heldout)
    validation = regression(model, held, DEFAULT_CUTOFF, "sampled")
    beta_file = model.base.values(parameter_values(written, True))
    residual = validation.torque - validation.regressor @ beta_file
    relative = np.sqrt(np.mean(residual ** 2, axis=0) / np.mean(validation.torque ** 2, axis=0))
    print(f"noisy: held-out torque RMS error per joint [% of RMS torque] {np.round(100 * relative, 2)}")
    assert relative[:4].max() <= HELDOUT
    heldout_figure = drawn["torque_heldout.png"]
    kept = validation.log.t[validation.filtering.kept(validation.log.samples)]
    predicted = validation.regressor @ identification.beta_sdp
    for j, axes in enumerate(heldout_figure.axes[:7]):
        lines = curves(axes)
        np.testing.assert_array_equal(lines["measured (filtered)"][0], kept)
        np.testing.assert_array_equal(lines["measured (filtered)"][1], validation.torque[:, j])
        np.testing.assert_allclose(lines["identified file"][1], predicted[:, j], rtol=0,
                                   atol=1e-12 * np.abs(predicted[:, j]).max())
        np.testing.assert_allclose(lines["identified file"][1], (validation.regressor @ beta_file)[:, j], rtol=0,
                                   atol=1e-9 * np.abs(predicted[:, j]).max())  # the file's parameters, repr-rounded
    errors = drawn["parameter_errors.png"].axes[0]
    np.testing.assert_allclose(bars(errors), z, rtol=1e-12, atol=1e-12)
    assert sorted(line.get_ydata()[0] for line in errors.get_lines()) == [-3.0, 3.0]

    inconsistent = inconsistent_links(identification.pi_ls, 7)
    print(f"noisy: links inconsistent, LS (nominal-completed): {inconsistent}; SDP: "
          f"{inconsistent_links(identification.pi, 7)}")
    assert inconsistent and not inconsistent_links(identification.pi, 7)
    assert f"LS estimate (nominal-completed) {', '.join(map(str, inconsistent))}; SDP estimate none" in \
        (report / "report.md").read_text()


def test_pseudo_inertia_is_the_second_moment_of_a_point_cloud():
    """J = sum_i m_i [x_i; 1] [x_i; 1]^T for point masses (Wensing et al. 2018), against the
    standard parameters of the same points computed from the definitions."""
    rng = np.random.default_rng(4)
    points, masses = rng.normal(0.1, 0.2, (6, 3)), rng.uniform(0.1, 2.0, 6)
    homogeneous = np.column_stack([points, np.ones(6)])
    expected = (homogeneous * masses[:, None]).T @ homogeneous
    inertia = sum(m * (x @ x * np.eye(3) - np.outer(x, x)) for m, x in zip(masses, points))
    first = masses @ points
    standard = [masses.sum(), *first, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2],
                inertia[2, 2]]
    np.testing.assert_allclose(pseudo_inertia(np.array(standard)), expected, rtol=1e-13, atol=1e-15)
    mass, com, tensor = link_inertia(np.array(standard))  # back to the robot file's quantities
    np.testing.assert_allclose(com, first / masses.sum(), rtol=1e-13)
    centred = points - com
    about_com = sum(m * (x @ x * np.eye(3) - np.outer(x, x)) for m, x in zip(masses, centred))
    np.testing.assert_allclose(tensor, [about_com[0, 0], about_com[1, 1], about_com[2, 2], about_com[0, 1],
                                        about_com[0, 2], about_com[1, 2]], rtol=1e-12, atol=1e-14)


def test_a_tensor_violating_the_triangle_inequality_is_inconsistent():
    """Principal moments (1, 1, 3): positive definite, but no mass distribution has them."""
    standard = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 3.0])
    assert inconsistent_links(standard, 1) == [1]
    assert inconsistent_links(np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 2.0]), 1) == []


def test_the_robot_file_writer_gives_back_the_robot(folder):
    """The nominal parameters written and read back: the same standard parameters (to rounding)
    and the same kinematics, limits, transmissions and efforts."""
    robot = load(NOMINAL)
    path = folder / "round_trip.toml"
    path.write_text(identified_text(robot, np.array(parameter_values(robot, True)), "round_trip", ("header",)))
    again = load(path)
    assert again.warnings == () and again.name == "round_trip"
    np.testing.assert_allclose(parameter_values(again, True), parameter_values(robot, True), rtol=1e-13, atol=1e-18)
    for before, after in zip(robot.links, again.links):
        assert (before.joint, before.a, before.alpha, before.d, before.theta, before.limits, before.transmission,
                before.effort) == (after.joint, after.a, after.alpha, after.d, after.theta, after.limits,
                                   after.transmission, after.effort)
    assert (robot.gravity, robot.convention, robot.coulomb_width) == (again.gravity, again.convention,
                                                                     again.coulomb_width)


def test_the_log_round_trips_in_any_column_order(folder):
    rng = np.random.default_rng(5)
    t = np.arange(50) / 100.0
    q, tau, qd = rng.normal(size=(3, 50, 2))
    text = log_text(t, q, tau, qd, comments=("provenance",))
    header, *rows = [line for line in text.splitlines() if not line.startswith("#")]
    order = [5, 0, 2, 1, 4, 3, 6]  # tau2, t, q2, q1, tau1, qd1... shuffled
    names = header.split(",")
    shuffled = [",".join(names[k] for k in order)] + [",".join(row.split(",")[k] for k in order) for row in rows]
    path = folder / "shuffled.csv"
    path.write_text("# a comment\n" + "\n".join(shuffled) + "\n")
    log = read_log(path)
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.tau, tau)
    np.testing.assert_array_equal(log.qd, qd)


def test_the_estimate_does_not_depend_on_rounding(model, clean):
    """A relative perturbation of 1e-15 of the torque (rounding level) moves the LS estimate by
    rounding-level amounts only, and the SDP estimate stays consistent: the result does not
    depend on BLAS's summation order."""
    data = regression(model, read_log(clean["path"]), DEFAULT_CUTOFF, "sampled")
    rng = np.random.default_rng(6)
    first = estimate(data.regressor, data.torque)
    second = estimate(data.regressor, data.torque * (1.0 + 1e-15 * rng.normal(size=data.torque.shape)))
    relative = np.abs(first.beta - second.beta) / np.maximum(np.abs(first.beta), first.sigma)
    assert relative.max() <= 1e-6
    pi = consistent_estimate(model.base.matrix, second.beta, second.information, model.nominal, 7)
    assert inconsistent_links(pi, 7) == []


GOOD_HEADER = "t,q1,q2,q3,q4,q5,q6,q7,tau1,tau2,tau3,tau4,tau5,tau6,tau7"


def log_lines(rows: int = 10, header: str = GOOD_HEADER) -> list[str]:
    width = len(header.split(","))
    return [header] + [",".join([repr(k / 1000.0)] + ["0.1"] * (width - 1)) for k in range(rows)]


def bad_log(case: str) -> tuple[list[str], str, str]:
    """The lines of a bad log, the field named and a phrase of the reason."""
    lines = log_lines()
    if case == "missing column":
        return log_lines(header=GOOD_HEADER.replace(",tau3", "")), "header", "missing column tau3"
    if case == "unknown column":
        return log_lines(header=GOOD_HEADER + ",current1"), "header", "unknown column 'current1'"
    if case == "duplicate column":
        return log_lines(header=GOOD_HEADER + ",q1"), "header", "column 'q1' appears twice"
    if case == "partial qd":
        return log_lines(header=GOOD_HEADER + ",qd1"), "header", "missing column qd2"
    if case == "non-monotonic time":
        lines[5] = lines[5].replace("0.004,", "0.002,", 1)
        return lines, "line 7", "does not increase"
    if case == "non-uniform time":
        lines[5] = lines[5].replace("0.004,", "0.0045,", 1)
        return lines, "line 7", "the samples must be uniform"
    if case == "NaN":
        lines[3] = lines[3][:-3] + "nan"
        return lines, "line 5", "not finite"
    if case == "not a number":
        lines[3] = lines[3][:-3] + "abc"
        return lines, "line 5", "'abc' is not a number"
    if case == "short row":
        lines[3] = lines[3].rsplit(",", 1)[0]
        return lines, "line 5", "14 values, but the header has 15 columns"
    if case == "no header":
        return ["# only comments"], "header", "missing"
    raise ValueError(case)


BAD_LOGS = ["missing column", "unknown column", "duplicate column", "partial qd", "non-monotonic time",
            "non-uniform time", "NaN", "not a number", "short row", "no header"]


def assert_refused(status: int, stderr: str, named: Path, field: str, phrase: str, written: list[Path]) -> None:
    lines = stderr.splitlines()
    assert status == 2 and len(lines) == 1, stderr
    assert lines[0].startswith(f"python -m wamrc identify: error: {named}: {field}: "), lines[0]
    assert phrase in lines[0], lines[0]
    assert not any(path.exists() for path in written)


@pytest.mark.parametrize("case", BAD_LOGS)
def test_a_bad_log_is_one_line_and_writes_nothing(case, folder, capsys):
    lines, field, phrase = bad_log(case)
    data = folder / f"bad_{case.replace(' ', '_')}.csv"
    data.write_text("# provenance\n" + "\n".join(lines) + "\n")
    out, report = folder / "never.toml", folder / "never_report"
    status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out, "--report", report)
    assert_refused(status, stderr, data, field, phrase, [out, report])


def test_too_few_samples_for_the_base_parameters(folder, model, clean, capsys):
    log = read_log(clean["path"])
    data = write_log(folder / "short.csv", log.t[:4000], log.q[:4000], log.tau[:4000], log.qd[:4000])
    out = folder / "never.toml"
    status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out)
    assert_refused(status, stderr, data, "t", "4000 samples (4 s) are too few for 62 base parameters", [out])


def test_a_motion_that_does_not_excite_the_parameters(folder, model, capsys):
    """Only joint 1 moves: most base parameters have no effect on the torques."""
    t = np.arange(8000) / RATE
    q = np.zeros((t.size, 7))
    q[:, 0] = 0.5 * np.sin(2.0 * np.pi * 0.2 * t)
    qd = np.zeros_like(q)
    qd[:, 0] = 0.5 * 2.0 * np.pi * 0.2 * np.cos(2.0 * np.pi * 0.2 * t)
    data = write_log(folder / "joint1.csv", t, q, np.zeros_like(q) + 0.1, qd)
    out = folder / "never.toml"
    status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out)
    assert_refused(status, stderr, data, "q", "does not excite", [out])


def test_a_robot_with_other_joints_than_the_log(folder, capsys):
    lines = log_lines(header="t,q1,q2,tau1,tau2")
    data = folder / "two_joints.csv"
    data.write_text("\n".join(lines) + "\n")
    out = folder / "never.toml"
    status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out)
    assert_refused(status, stderr, data, "header", "the log has 2 joints (q1..q2), but wam7_friction.toml has 7", [out])


def test_a_missing_log_and_a_bad_robot_file(folder, capsys):
    out = folder / "never.toml"
    missing = folder / "absent.csv"
    status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", missing, "--out", out)
    assert_refused(status, stderr, missing, "file", "No such file", [out])
    result = subprocess.run([sys.executable, "-m", "wamrc", "identify", "--robot", str(NOMINAL), "--data", str(missing),
                             "--out", str(out)], capture_output=True, text=True)  # the command as a process
    assert_refused(result.returncode, result.stderr, missing, "file", "No such file", [out])
    bad_robot = ROBOTS / "bad" / "negative_mass.toml"
    data = folder / "any.csv"
    data.write_text("\n".join(log_lines()) + "\n")
    status, _, stderr = run_identify(capsys, "--robot", bad_robot, "--data", data, "--out", out)
    assert_refused(status, stderr, bad_robot, "link[1].mass", "must not be negative", [out])


@pytest.mark.slow
def test_sixty_seconds_of_noisy_data(folder, truth, model):
    """The benchmark's case (60 s at 1 kHz, quantised q, torque noise): the same accuracy."""
    data = write_log(folder / "sixty.csv", *noisy(load(truth), seed=7, duration=60.0))
    identification = identify(model, read_log(data), torque="sampled")
    z = (identification.ls.beta - beta_true(truth)) / identification.ls.sigma
    assert np.mean(np.abs(z) <= 3.0) >= 0.9
    assert inconsistent_links(identification.pi, 7) == []


def test_the_benchmark_runs(capsys):
    """The benchmark's code path on 8 s of data (its timings are reported, never tested)."""
    from wamrc.identification.bench import main as bench_main
    assert bench_main(["--duration", "8", "--repeat", "1", "--robot", str(NOMINAL)]) == 0
    output = capsys.readouterr().out
    assert "8000 samples x 7 joints x 62 base parameters" in output and "consistent estimate (SDP)" in output


def test_an_output_that_cannot_be_written(folder, capsys):
    data = folder / "any_out.csv"
    data.write_text("\n".join(log_lines()) + "\n")
    for out, phrase in ((folder / "absent" / "x.toml", "does not exist"), (folder, "is a folder")):
        status, _, stderr = run_identify(capsys, "--robot", NOMINAL, "--data", data, "--out", out)
        assert_refused(status, stderr, out, "--out", phrase, [folder / "absent"])
