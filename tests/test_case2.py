"""Case 2's closed loop: the WAM in MuJoCo, linearised through the compiled generated C.

Short rollouts (<= 10 s simulated) on a reference that is periodic from t = 0 and starts at
the robot's initial state, so the steady state is reached without the thesis' 17 s lead-in.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gen.emit import emit
from gen.model import build_model
from gen.robot import load
from wamrc.control.linearization import (
    DESCRIPTIONS,
    FeedbackLinearization,
    description_parameters,
    perturbed_robot,
)
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.experiments.case2 import Experiment, run, simulate
from wamrc.plant.simulator import Plant
from wamrc.trajectories import JointTrajectory, PeriodicReference


@pytest.fixture(scope="module")
def wam():
    return load("wam7")


@pytest.fixture(scope="module")
def generated(wam, tmp_path_factory):
    """wam7_params emitted fresh (the run-time-parameter variant, with its controller)."""
    return emit(build_model(wam, runtime_parameters=True), tmp_path_factory.mktemp("generated"))


@pytest.fixture(scope="module")
def dynamics(generated):
    return CompiledDynamics.load(generated)


def periodic_from_start() -> JointTrajectory:
    """Trajectory A (eqs. 181-187) without the blends: joint 2 oscillates about the held pose."""
    offsets = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
    amplitudes = (0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0)
    return JointTrajectory(tuple(PeriodicReference(period=1.0, offset=o, amplitude=a)
                                 for o, a in zip(offsets, amplitudes)))


def rollout(wam, generated, mask, description="D0", duration=5.0, friction=(0.0, 0.0), engine="c"):
    trajectory = periodic_from_start()
    start = trajectory(np.zeros(1))
    return simulate(wam, trajectory, np.asarray(mask, dtype=bool), description_parameters(wam, description),
                    friction, duration, engine=engine, generated=generated,
                    q0=start.position[0], qd0=start.velocity[0])


CT_EVERYWHERE = [False] * 7
RC_ON_JOINT_2 = [False, True, False, False, False, False, False]


def test_computed_torque_with_the_exact_model_tracks(wam, generated):
    """D0, no friction: only the 1 ms zero-order hold separates CT from perfect tracking. The
    Case 2 loop's largest error over 5 s is 5.3e-4 rad (bound 6e-4); the same task in the runner
    with an exact plant integration (RK4) has an error first order in the hold: halving Ts halves
    it (ratio 2 within 2 %; measured 5.86e-4 and 2.93e-4 rad), so nothing else is left."""
    from wamrc.experiments.runner import resolve as resolve_experiment
    from wamrc.experiments.runner import simulate as simulate_experiment
    from wamrc.experiments.schema import parse_experiment

    result = rollout(wam, generated, CT_EVERYWHERE, duration=5.0)
    worst = np.abs(result.error).max()
    assert worst < 6e-4, f"max |e| = {worst:.2e} rad"
    trajectory = periodic_from_start()
    joints = [{"period": 1.0, "offset": reference.offset, "amplitude": reference.amplitude}
              for reference in trajectory.joints]
    errors = []
    for sample_time in (1e-3, 5e-4):
        document = {"duration": 3.0, "sample_time": sample_time, "reference": {"joint": joints},
                    "controller": {"law": "ct"}, "plant": {"integrator": "RK4"}}
        errors.append(np.abs(simulate_experiment(resolve_experiment(parse_experiment(document))).error).max())
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.02), errors


def test_repetitive_control_beats_computed_torque_under_parametric_error(wam, generated):
    """D3 (+30 % COM and inertia in the linearisation): RC on joint 2 ends with a smaller
    error on joint 2 than CT; the last period (9-10 s) is compared."""
    ct = rollout(wam, generated, CT_EVERYWHERE, description="D3", duration=10.0)
    rc = rollout(wam, generated, RC_ON_JOINT_2, description="D3", duration=10.0)
    last = slice(-1000, None)
    ct_error, rc_error = (np.abs(r.error[last, 1]).max() for r in (ct, rc))
    assert rc_error < 0.2 * ct_error, f"joint 2, last second: RC {rc_error:.2e} rad, CT {ct_error:.2e} rad"


def test_torque_is_the_linearisation_through_the_generated_c(wam, generated, dynamics):
    """tau_c recorded in the loop is M^ nu + V^ + G^ of the description: equal to MuJoCo's
    own M nu + qfrc_bias for D0, and different when the parameter vector is wrong."""
    nominal = rollout(wam, generated, RC_ON_JOINT_2, duration=0.2)
    plant = Plant(wam)
    for k in range(0, 200, 37):
        q, qd, nu = nominal.q[k], nominal.qd[k], nominal.nu[k]
        expected = plant.mass_matrix(q) @ nu + plant.bias(q, qd)
        np.testing.assert_allclose(nominal.tau[k], expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    heavy = dataclasses.replace(wam, links=tuple(
        dataclasses.replace(link, mass=2.0 * link.mass, inertia=tuple(2.0 * i for i in link.inertia)) if i == 1
        else link for i, link in enumerate(wam.links)))
    wrong = description_parameters(wam, "D0")
    wrong[10:20] *= 2.0  # link 2 twice as heavy: p of the `heavy` arm
    heavy_plant = Plant(heavy)
    k = 100
    q, qd, nu = nominal.q[k], nominal.qd[k], nominal.nu[k]
    wrong_tau = FeedbackLinearization(dynamics, wrong).torque(q, qd, nu)
    expected = heavy_plant.mass_matrix(q) @ nu + heavy_plant.bias(q, qd)
    np.testing.assert_allclose(wrong_tau, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    assert np.abs(wrong_tau - nominal.tau[k]).max() > 1e-2 * np.abs(nominal.tau[k]).max()
    assert not np.array_equal(rollout(wam, generated, RC_ON_JOINT_2, description="D1", duration=0.2).tau, nominal.tau)


def test_c_engine_equals_python_engine_bit_for_bit(wam, generated):
    """The C loop and the Python controllers give identical samples (RC delay line wrapped,
    friction and parametric error on)."""
    args = dict(mask=RC_ON_JOINT_2, description="D3", duration=1.5, friction=(0.1, 0.1))
    in_c = rollout(wam, generated, engine="c", **args)
    in_python = rollout(wam, generated, engine="python", **args)
    for name in ("q", "qd", "nu", "tau"):
        np.testing.assert_array_equal(getattr(in_c, name), getattr(in_python, name), err_msg=name)


def test_rollouts_are_deterministic(wam, generated):
    experiment = Experiment("B", "rc", "D2", (0.01, 0.1), duration=1.2)
    first, second = (run(experiment, wam, generated=generated) for _ in range(2))
    assert first.metrics() == second.metrics()
    np.testing.assert_array_equal(first.q, second.q)


def test_friction_reaches_the_plant(wam, generated):
    """Friction is unknown to the linearisation, so it must show as CT tracking error."""
    clean = rollout(wam, generated, CT_EVERYWHERE, duration=2.0)
    rough = rollout(wam, generated, CT_EVERYWHERE, duration=2.0, friction=(0.1, 0.1))
    assert rough.integral("e")[1] > 2.0 * clean.integral("e")[1]


def test_repetitive_joints_follow_section_5_5_1():
    assert Experiment("A", "rc").repetitive_mask(7).tolist() == RC_ON_JOINT_2
    assert Experiment("B", "rc").repetitive_mask(7).all()
    assert not Experiment("B", "ct").repetitive_mask(7).any()


def test_descriptions_scale_com_and_inertia_not_mass(wam):
    for name, scale in DESCRIPTIONS.items():
        p = description_parameters(wam, name).reshape(-1, 10)
        perturbed = perturbed_robot(wam, scale)
        for link, nominal, row in zip(perturbed.links, wam.links, p):
            assert link.mass == nominal.mass == row[0]
            np.testing.assert_allclose(link.com, np.multiply(nominal.com, 1.0 + scale), rtol=1e-15)
            np.testing.assert_allclose(link.inertia, np.multiply(nominal.inertia, 1.0 + scale), rtol=1e-15)
            np.testing.assert_allclose(row, link.standard_parameters(), rtol=0, atol=0)
    np.testing.assert_array_equal(description_parameters(wam, "D0"), wam.standard_parameters())


def test_bad_experiment_is_a_clear_error():
    with pytest.raises(ValueError, match="trajectory: unknown value 'C'"):
        Experiment("C")
    with pytest.raises(ValueError, match="description: unknown value 'D4'"):
        Experiment(description="D4")
    with pytest.raises(ValueError, match="friction: need two finite non-negative"):
        Experiment(friction=(float("nan"), 0.0))
    with pytest.raises(ValueError, match="duration: must be at least one controller sample"):
        Experiment(duration=1e-4)


def _command_error(argv, capsys) -> str:
    """Run `python -m wamrc ARGV` in-process; it must fail with status 2 and no traceback.
    Returns the one line it wrote to stderr."""
    from wamrc.__main__ import main

    with pytest.raises(SystemExit) as stop:
        main(argv)
    stderr = capsys.readouterr().err
    assert stop.value.code == 2
    assert "Traceback" not in stderr and stderr.count("\n") == 1, stderr
    return stderr.strip()


@pytest.mark.parametrize("argv, message", [
    (["case2", "--friction", "abc"], "case2: error: argument --friction: expected d0,d1"),
    (["case2", "--friction", "nan,0"], "case2: error: argument --friction: expected d0,d1"),
    (["case2", "--friction=-1,0"], "case2: error: friction: need two finite non-negative coefficients"),
    (["case2", "--duration", "-1"], "case2: error: duration: must be at least one controller sample"),
    (["case2", "--duration", "0.0001"], "case2: error: duration: must be at least one controller sample"),
    (["case2", "--generated", "/nonexistent"], "case2: error: --generated: /nonexistent/manifest.json: missing"),
    (["tables", "--duration", "nan"], "tables: error: --duration must exceed 17 s"),
    (["tables", "--jobs", "0"], "tables: error: --jobs must be from 1 to 1024"),
    (["tables", "--generated", "/nonexistent"], "tables: error: --generated: /nonexistent/manifest.json: missing"),
    (["render", "--duration", "-1"], "render: error: duration: must be at least one controller sample"),
    (["render", "--camera", "1,2"], "render: error: argument --camera: expected azimuth,elevation,distance"),
    (["render", "--fps", "0"], "render: error: argument --fps: expected a positive number (finite), got '0'"),
    (["render", "--fps", "1000"], "render: error: --fps must be at most 240, got 1000"),
    (["render", "--duration", "1000", "--fps", "30"], "render: error: --duration 1000 s at --fps 30 makes 30000 "
                                                      "frames, more than 20000"),
    (["render", "--camera", "150,-12,0"], "render: error: --camera: the distance must be positive, got 0"),
    (["render", "--out", "/dev/null"], "render: error: /dev/null: --out: exists and is not a folder"),
])
def test_bad_command_line_is_a_one_line_error(argv, message, capsys):
    assert _command_error(argv, capsys).startswith(f"python -m wamrc {message}")


def test_tables_cover_every_thesis_row_once():
    from wamrc.experiments.tables import TABLES, THESIS, experiments

    jobs = experiments(60.0)
    assert len(jobs) == len(set(jobs)) == 40  # (7 friction + 3 more descriptions) x 2 trajectories x RC/CT
    for table in TABLES:
        for joint in table.joints:
            assert set(THESIS[table.number][joint]) == set(table.rows)
        for row in table.rows:
            for controller in ("rc", "ct"):
                assert table.experiment(row, controller, 60.0) in jobs


def test_case2_command_writes_metrics_and_figures(tmp_path):
    from wamrc.__main__ import main

    assert main(["case2", "--trajectory", "B", "--controller", "ct", "--duration", "0.5", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "B_ct_D0_d0=0_d1=0"
    document = json.loads((folder / "metrics.json").read_text())
    assert document["run"]["plant_steps"] == 5000 and len(document["metrics"]["e_0"]) == 7
    assert {path.name for path in folder.glob("*.png")} == {"position.png", "error.png", "nu.png", "torque.png"}


@pytest.mark.slow
def test_tables_command_regenerates_tables_2_to_5(tmp_path):
    from wamrc.__main__ import main

    assert main(["tables", "--jobs", "2", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "tables.md").read_text().count("## Table") == 4
    assert len(list((tmp_path / "figures").glob("fig*.png"))) == 21
    summary = (tmp_path / "summary.md").read_text()
    assert "checks hold" in summary and "# At equal stiffness" in summary
    assert (tmp_path / "baselines.md").read_text().count("## Table") == 4
    assert len((tmp_path / "baselines.csv").read_text().splitlines()) == 1 + 7 * 120


# ---------------------------------------------------------------- baselines

def test_baseline_laws_replace_the_rc_on_its_joints():
    """pd: the RC law with Kbar3 = Krc = 0 (KP = Kbar1 = -11,280, KD = -303) on the RC's joints;
    ct-rc: CT with KP = -Kbar1, KD = -Kbar2 there and the thesis' 64/16 on the others; both are
    runner controllers with explicit gains."""
    gains = Experiment("A", "ct-rc").loop_gains(7)
    assert tuple(gains.ct_kp) == (64.0, 11280.0, 64.0, 64.0, 64.0, 64.0, 64.0)
    assert gains.ct_kd[1] == 303.0 and gains.ct_kd[0] == 16.0
    assert not Experiment("A", "ct-rc").repetitive_mask(7).any()
    assert Experiment("A", "ct-rc").controller_spec(7).law == ("ct",) * 7
    gains = Experiment("B", "pd").loop_gains(7)
    assert (gains.rc_kp == -11280.0).all() and (gains.rc_kd == -303.0).all() and (gains.rc_krc == 0.0).all()
    assert (gains.ct_kp == 64.0).all() and (gains.ct_kd == 16.0).all()
    assert Experiment("B", "pd").repetitive_mask(7).all()
    assert Experiment("B", "rc").controller_spec(7).gains == "thesis"
    designed = (-4605.0, -163.0, 6379.0)
    gains = Experiment("A", "rc", gains=designed).loop_gains(7)
    assert (gains.rc_kp[1], gains.rc_kd[1], gains.rc_krc[1]) == designed
    assert Experiment("A", "rc", gains=designed).name == "A_rc_D0_d0=0_d1=0_gains=-4605,-163,6379"
    with pytest.raises(ValueError, match="gains: need three finite numbers"):
        Experiment(gains=(1.0, float("inf"), 0.0))


@pytest.mark.parametrize("controller", ["pd", "ct-rc"])
def test_baselines_c_engine_equals_python_engine(wam, generated, controller):
    """The baselines' per-joint CT gains and RC gains reach the shipped C controller: the C
    loop and the Python controllers give identical samples."""
    experiment = Experiment("A", controller)
    trajectory = periodic_from_start()
    start = trajectory(np.zeros(1))
    outputs = [simulate(wam, trajectory, experiment.repetitive_mask(7), description_parameters(wam, "D2"),
                        (0.1, 0.0), 1.2, engine=engine, generated=generated, q0=start.position[0],
                        qd0=start.velocity[0], gains=experiment.loop_gains(7))
               for engine in ("c", "python")]
    for name in ("q", "qd", "nu", "tau"):
        np.testing.assert_array_equal(getattr(outputs[0], name), getattr(outputs[1], name), err_msg=name)
    assert np.abs(outputs[0].error[:, 1]).max() < 5e-3  # joint 2 tracks (the others: CT 64/16 under D2)


def test_rollout_reports_feedback_effort_and_limits(wam, generated):
    """Rollout.metrics: feedback_0 = int |nu - r''|, u_hf, tau_peak per joint; info["limits"]
    counts the samples over each joint's position range, effort and velocity."""
    result = rollout(wam, generated, RC_ON_JOINT_2, duration=2.0)
    metrics = result.metrics()
    acceleration = result.reference_acceleration
    assert acceleration.shape == result.nu.shape
    np.testing.assert_allclose(metrics["feedback_0"], np.abs(result.nu - acceleration).sum(axis=0) * 1e-3, rtol=1e-12)
    np.testing.assert_allclose(metrics["tau_peak"], np.abs(result.tau).max(axis=0), rtol=0)
    assert len(metrics["u_hf"]) == 7 and all(value >= 0.0 for value in metrics["u_hf"])
    summary = result.summary()
    assert summary["feedback"] == pytest.approx(sum(metrics["feedback_0"]), rel=1e-12)
    assert summary["u_hf"] == max(metrics["u_hf"])
    limits = result.info["limits"]
    assert set(limits) == {"position", "effort", "velocity"} and all(len(v) == 7 for v in limits.values())
    assert limits["position"] == [0] * 7 and limits["effort"] == [0] * 7
    # the thesis' trajectory A moves joint 2 at up to 1.885 rad/s, beyond its published 1.0472 rad/s (wam7.toml)
    speed_limits = np.array([link.velocity for link in wam.links])
    assert limits["velocity"] == (np.abs(result.qd) > speed_limits).sum(axis=0).tolist()
    assert limits["velocity"][1] > 0 and sum(limits["velocity"]) == limits["velocity"][1]  # joint 2 only


def _fake_results(jobs):
    """Deterministic stand-in results for every job (metrics from the experiment's hash)."""
    from wamrc.experiments.tables import Result

    results = {}
    for i, experiment in enumerate(sorted(jobs, key=lambda e: e.name)):
        rng = np.random.default_rng(i)
        metrics = {key: rng.uniform(1e-4, 1.0, 7).tolist()
                   for key in ("e_17", "u_17", "e_0", "u_0", "feedback_0", "u_hf", "tau_peak")}
        limits = {"position": [0] * 7, "effort": [0] * 7, "velocity": [0] * 7}
        if experiment.description == "D3" and experiment.controller == "ct":
            limits["position"][5] = 571
        results[experiment] = Result(experiment, metrics, 1.0, 1.0, limits["position"][5], None, limits)
    return results


def test_baseline_tables_list_every_controller_for_every_row(tmp_path):
    """Tables 2-5 with the baselines: every table, joint and row has a line for each variant
    (the thesis' RC, CT 64/16, the RC's PD part, CT at its stiffness, the as-built design and CT
    at its stiffness); the CSV covers every joint of every run; summary.md's second part has the
    baseline checks, the limit flags and every joint."""
    from wamrc.experiments import tables

    variants = tables.variants(tables.RepetitiveGains(-4605.0, -163.0, 6379.0))
    assert [v.controller for v in variants] == ["rc", "ct", "pd", "ct-rc", "rc", "ct-rc"]
    extra = tables.baseline_experiments(60.0, variants)
    reproduction = tables.experiments(60.0)
    assert len(extra) == len(set(extra)) == 80 and not set(extra) & set(reproduction)
    results = _fake_results(reproduction + extra)
    text = tables.baselines_markdown(results, 60.0, variants, tables.SIMULATION_OPTIONS)
    assert text.count("## Table") == 4
    sections = text.split("## Table ")[1:]
    for table, section in zip(tables.TABLES, sections):
        assert section.startswith(f"{table.number}:")
        lines = section.splitlines()
        for row in table.rows:
            for variant in variants:
                found = [line for line in lines if line.startswith(f"| {tables._row_label(row)} | {variant.label} |")]
                assert len(found) == len(table.joints), (table.number, row, variant.label)
    assert "CT at the thesis RC's stiffness (11280/303, r'')" in text
    tables.write_baselines_csv(tmp_path / "baselines.csv", results, 60.0, variants)
    rows = (tmp_path / "baselines.csv").read_text().splitlines()
    assert len(rows) == 1 + 7 * 120
    summary = tables.baselines_summary(results, 60.0, variants, load("wam7"))
    assert "equal stiffness: the thesis' RC below CT at its stiffness" in summary
    assert "- A_ct_D3_d0=0_d1=0: joint 6 position 571 samples" in summary
    every = next(line for line in summary.splitlines() if line.startswith("| trajectory |"))
    assert all(f"joint {j}" in every for j in range(1, 8))
    assert summary.count("| A | D3 |") == len(variants)
