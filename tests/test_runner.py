"""The experiment runner: experiment files, their validation, and every imperfection, each checked
against what it must do (not against the runner's own numbers), and the C engine against the
Python engine bit for bit."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from gen.robot import load
from wamrc.control.linearization import description_parameters
from wamrc.experiments.case2 import Experiment, run
from wamrc.experiments.imperfections import Payload
from wamrc.experiments.runner import resolve, simulate
from wamrc.experiments.schema import EXPERIMENTS_DIR, ExperimentError, load_experiment, parse_experiment, spec_to_toml
from wamrc.plant.simulator import Plant, PlantOptions

RECORDED = json.loads((Path(__file__).parent / "data" / "case2_recorded.json").read_text())
"""Case 2's metrics recorded by `python -m wamrc case2` before the runner existed (2 s and 60 s);
test_the_recorded_case2_metrics_obey_their_physics checks them against closed forms."""
SIGNALS = ("q", "qd", "q_measured", "qd_measured", "nu", "tau", "tau_applied")
WAM_EFFORT = np.array([link.effort for link in load("wam7").links])


def experiment(duration: float = 1.0, **imperfections) -> dict:
    """Trajectory B with RC everywhere and the given imperfections, as a TOML document."""
    return {"duration": duration, "reference": {"trajectory": "B"}, "controller": {"law": "rc"},
            "imperfections": imperfections}


def periodic_task(duration: float = 1.0, amplitude: float = 0.3, period: float = 1.0, **imperfections) -> dict:
    """Joint 2 oscillating about 0.75 rad from t = 0, joints 4 and 6 held (trajectory A's pose)."""
    joints = [{"period": period, "offset": offset, "amplitude": a}
              for offset, a in zip((0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0), (0.0, amplitude, 0, 0, 0, 0, 0))]
    return {"duration": duration, "reference": {"joint": joints}, "controller": {"law": "rc"},
            "imperfections": imperfections}


def rollout(document: dict, engine: str = "c"):
    return simulate(resolve(parse_experiment(copy.deepcopy(document))), engine=engine)


def test_the_recorded_case2_metrics_obey_their_physics():
    """The recorded file, checked without the code that wrote it: over the first 2 s both
    trajectories hold the arm at its start (their blends begin at 2 s), so with the exact model
    (D0, no friction) e and u are zero to rounding (every integral <= 1e-12); over 60 s every
    joint that moves in steady state needs u = r'' plus the feedback, so its int_17-60 |u| is
    int_17-60 |r''| of the analytic reference (103.2 pi for joint 2, 216.1 for B's joint 3) within
    0.25 % (measured 0.03-0.17 %); and the repetitive controller tracks joint 2's periodic motion
    better than CT (the thesis' Case 2 finding, here 0.0024 against 0.0127 rad s)."""
    from wamrc.trajectories import trajectory_a, trajectory_b

    for key, metrics in RECORDED.items():
        if key.endswith("_D0_d0=0_d1=0_2"):
            assert max(max(metrics["e_0"]), max(metrics["u_0"])) <= 1e-12, key
    t = np.arange(17_000, 60_000) * 1e-3
    for name, trajectory in (("A", trajectory_a()), ("B", trajectory_b())):
        needed = np.abs(trajectory(t).acceleration).sum(axis=0) * 1e-3  # the left Riemann sum, as the metrics
        assert needed[1] == pytest.approx(103.2 * math.pi, rel=1e-5)  # 0.3 (2 pi)^2 x 43 x 2 / pi
        moving = needed > 100.0
        for controller in ("rc", "ct"):
            u = np.array(RECORDED[f"{name}_{controller}_D0_d0=0_d1=0_60"]["u_17"])
            assert np.all(np.abs(u[moving] / needed[moving] - 1.0) <= 2.5e-3), (name, controller)
        rc, ct = (RECORDED[f"{name}_{c}_D0_d0=0_d1=0_60"]["e_17"][1] for c in ("rc", "ct"))
        assert rc < 0.5 * ct


@pytest.mark.parametrize("trajectory", "AB")
@pytest.mark.parametrize("controller", ["rc", "ct"])
def test_thesis_files_are_case2(trajectory, controller):
    """The shipped thesis_*.toml, shortened to 2 s, give the recorded Case 2 numbers bit for bit."""
    spec = load_experiment(f"thesis_{trajectory}_{controller}")
    spec = parse_experiment({**spec_to_toml(spec), "duration": 2.0})
    metrics = simulate(resolve(spec)).metrics()
    recorded = RECORDED[f"{trajectory}_{controller}_D0_d0=0_d1=0_2"]
    assert metrics["e_0"] == recorded["e_0"] and metrics["u_0"] == recorded["u_0"]


@pytest.mark.parametrize("trajectory", "AB")
def test_case2_with_friction_and_description_is_recorded(trajectory):
    for controller in ("rc", "ct"):
        metrics = run(Experiment(trajectory, controller, "D3", (0.1, 0.1), 2.0)).metrics()
        recorded = RECORDED[f"{trajectory}_{controller}_D3_d0=0.1_d1=0.1_2"]
        assert metrics["e_0"] == recorded["e_0"] and metrics["u_0"] == recorded["u_0"]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(path.stem for path in EXPERIMENTS_DIR.glob("thesis_?_??.toml")))
def test_thesis_files_reproduce_case2_at_60_s(name):
    _, trajectory, controller = name.split("_")
    metrics = simulate(resolve(load_experiment(name))).metrics()
    recorded = RECORDED[f"{trajectory}_{controller}_D0_d0=0_d1=0_60"]
    assert {key: metrics[key] for key in recorded} == recorded


def test_short_runs_have_a_steady_window_in_their_second_half():
    result = rollout(experiment(2.0))
    assert result.steady_from == 1.0
    assert list(result.metrics()) == ["e_1", "u_1", "e_0", "u_0", "feedback_0", "u_hf", "tau_peak"]
    assert rollout(experiment(17.5)).steady_from == 17.0


ALL_IMPERFECTIONS = dict(encoder_counts=4096, velocity_cutoff=100.0, position_noise=1e-5, velocity_noise=1e-3,
                         payload={"mass": 1.0, "com": [0.0, 0.01, 0.05], "inertia": [1e-3, 2e-3, 1e-3, 0, 0, 0]},
                         description="D2", link_scale=[1.1] * 7, period_mismatch=0.03, actuator_delay=2,
                         jitter=2e-4, missed_steps=0.05, rounding=1, seed=7)


@pytest.mark.parametrize("name", [*sorted(ALL_IMPERFECTIONS.keys() - {"seed"}), "all"])
def test_c_engine_equals_python_engine_for_every_imperfection(name):
    imperfections = ALL_IMPERFECTIONS if name == "all" else {name: ALL_IMPERFECTIONS[name], "seed": 3}
    document = experiment(0.6 if name != "all" else 1.5, **imperfections)
    document["plant"] = {"friction": [0.1, 0.1]}
    in_c, in_python = rollout(document, "c"), rollout(document, "python")
    for signal in SIGNALS:
        np.testing.assert_array_equal(getattr(in_c, signal), getattr(in_python, signal), err_msg=signal)


def test_python_engine_refuses_what_only_c_has():
    with pytest.raises(ExperimentError, match="imperfections.saturation: torque saturation is in the C"):
        rollout(experiment(0.1, saturation=True), "python")


def test_rounding_moves_every_reference_value_by_one_unit_in_the_last_place():
    """The `rounding` imperfection: each of r, r', r'' one ulp up or down, both directions, a
    pattern per value of `rounding`, the noise seed's sequences untouched; the rollout runs on it."""
    resolved = resolve(parse_experiment(experiment(0.3, position_noise=1e-5, seed=4)))
    spec = parse_experiment(experiment(0.3, position_noise=1e-5, seed=4, rounding=2))
    moved = spec.imperfections.reference(resolved.reference)
    for before, after in zip(resolved.reference, moved):
        up, down = after == np.nextafter(before, np.inf), after == np.nextafter(before, -np.inf)
        assert np.all(up | down) and 0.3 < up.mean() < 0.7
    again = parse_experiment(experiment(0.3, rounding=2)).imperfections.reference(resolved.reference)
    other = parse_experiment(experiment(0.3, rounding=3)).imperfections.reference(resolved.reference)
    np.testing.assert_array_equal(again.position, moved.position)
    assert not np.array_equal(other.position, moved.position)
    conditions = [s.imperfections.conditions(resolved.robot, resolved.nticks, 1e-3, 1e-4)
                  for s in (resolved.spec, spec)]
    np.testing.assert_array_equal(conditions[0].position_noise, conditions[1].position_noise)
    np.testing.assert_array_equal(simulate(resolve(spec)).reference, moved.position)


def test_quantisation_measures_whole_encoder_counts():
    """WAM motor encoders: 4096 counts per motor revolution, so joint j moves 2 pi / (4096 R_j) per count."""
    result = rollout(experiment(0.5, encoder_counts=4096))
    ratios = np.array([link.transmission for link in load("wam7").links])
    step = 2.0 * math.pi / (4096 * ratios)
    counts = result.q_measured / step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert (np.abs(result.q_measured - result.q) <= step / 2 * (1 + 1e-9)).all()
    assert not np.array_equal(result.q_measured, result.q)
    np.testing.assert_array_equal(result.qd_measured, result.qd)  # velocity is still the true one


def test_velocity_is_the_low_passed_finite_difference_of_the_measured_angle():
    cutoff = 50.0
    result = rollout(experiment(0.5, encoder_counts=4096, velocity_cutoff=cutoff))
    a = 1.0 - math.exp(-2 * math.pi * cutoff * 1e-3)
    difference = np.diff(result.q_measured, axis=0) / 1e-3
    expected, _ = lfilter([a], [1.0, a - 1.0], difference, axis=0, zi=(1 - a) * result.qd[:1])
    np.testing.assert_allclose(result.qd_measured[1:], expected, rtol=0, atol=1e-9)


def test_noise_is_white_reproducible_and_seeded():
    sigma = 1e-4
    first = rollout(experiment(1.0, position_noise=sigma, seed=11))
    again = rollout(experiment(1.0, position_noise=sigma, seed=11))
    other = rollout(experiment(1.0, position_noise=sigma, seed=12))
    noise = first.q_measured - first.q
    assert abs(noise.std() / sigma - 1) < 0.05 and abs(noise.mean()) < 0.1 * sigma
    assert abs(np.corrcoef(noise[1:, 1], noise[:-1, 1])[0, 1]) < 0.1
    np.testing.assert_array_equal(first.q_measured, again.q_measured)
    assert not np.array_equal(first.q_measured, other.q_measured)
    # the streams are independent: switching velocity noise on does not change the position noise
    both = rollout(experiment(0.1, position_noise=sigma, velocity_noise=1e-2, seed=11))
    np.testing.assert_array_equal(both.q_measured[0] - both.q[0], noise[0])


def test_saturation_keeps_the_torque_within_effort():
    """A 0.5 s period 1 rad swing of joint 2 asks for more than the WAM's 84 N m."""
    task = periodic_task(1.0, amplitude=1.0, period=0.5, saturation=True)
    task["reference"]["joint"][1]["offset"] = 0.0
    free = rollout({**task, "imperfections": {}})
    limited = rollout(task)
    assert (np.abs(free.tau) > WAM_EFFORT).any()
    assert (np.abs(limited.tau_applied) <= WAM_EFFORT * (1 + 1e-12)).all()
    assert np.isclose(np.abs(limited.tau_applied).max(axis=0), WAM_EFFORT).any()
    assert limited.summary()["tau_ratio"] <= 1 + 1e-12


def test_payload_is_the_standard_parameters_added_to_the_last_link():
    """The plant with a payload equals the generated model whose last link's 10 standard
    parameters are the link's plus the payload's (they are additive), at random states."""
    import dataclasses

    from wamrc.control.linearization import load_dynamics

    wam = load("wam7")
    payload = Payload(1.5, (0.01, -0.02, 0.06), (0.002, 0.003, 0.001, 0.0001, -0.0002, 0.0003))
    plant = Plant(wam, PlantOptions(visual=False))
    plant.add_payload(payload)
    body = dataclasses.replace(wam.links[-1], mass=payload.mass, com=payload.com, inertia=payload.inertia)
    p = np.array(wam.standard_parameters())
    p[-10:] += np.array(body.standard_parameters())
    dynamics = load_dynamics(wam)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1, 1, 7)
        np.testing.assert_allclose(plant.mass_matrix(q), dynamics.mass_matrix(q, p), rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.bias(q, qd), dynamics.inverse_dynamics(q, qd, np.zeros(7), p),
                                   rtol=0, atol=1e-11)
    heavy = rollout(experiment(1.0, payload={"mass": 2.0}))
    assert not np.array_equal(heavy.q, rollout(experiment(1.0)).q)


def test_parametric_error_scales_the_nominal_model():
    wam = load("wam7")
    d2 = description_parameters(wam, "D2")
    resolved = resolve(parse_experiment(experiment(0.1, description="D2", link_scale=[1, 2, 1, 1, 1, 1, 1])))
    np.testing.assert_array_equal(resolved.parameters, d2 * np.repeat([1, 2, 1, 1, 1, 1, 1], 10))
    scale = np.linspace(0.7, 1.3, 70)
    resolved = resolve(parse_experiment(experiment(0.1, parameter_scale=scale.tolist())))
    np.testing.assert_array_equal(resolved.parameters, description_parameters(wam, "D0") * scale)


def test_period_mismatch_changes_the_task_not_the_delay():
    nominal = resolve(parse_experiment(experiment(20.0)))
    resolved = resolve(parse_experiment(experiment(20.0, period_mismatch=0.05)))
    assert resolved.delay == nominal.delay and resolved.design_period == 1.0
    assert math.isclose(resolved.task_period, 1.05)
    r = resolved.reference.position
    np.testing.assert_allclose(r[18000 + 1050, 2], r[18000, 2], atol=1e-12)  # periodic with 1.05 s
    assert abs(r[18000 + 1000, 2] - r[18000, 2]) > 1e-3


def test_actuator_delay_applies_each_command_k_samples_later():
    result = rollout(experiment(0.5, actuator_delay=3))
    np.testing.assert_array_equal(result.tau_applied[3:], result.tau[:-3])
    assert not result.tau_applied[:3].any()


def test_jitter_scatters_the_samples_about_the_grid_without_drift():
    spec = parse_experiment(experiment(1.0, jitter=3e-4, seed=5))
    resolved = resolve(spec)
    conditions = spec.imperfections.conditions(resolved.robot, resolved.nticks, 1e-3, 1e-4)
    offsets = np.cumsum(conditions.plant_steps) - 10 * np.arange(1, resolved.nticks + 1)
    assert offsets.min() == -3 and offsets.max() == 3
    assert set(np.unique(conditions.plant_steps)) <= set(range(4, 17))
    assert rollout(experiment(1.0, jitter=3e-4, seed=5)).info["plant_steps"] == 10 * resolved.nticks + offsets[-1]


def test_missed_steps_hold_the_previous_torque():
    result = rollout(experiment(1.0, missed_steps=0.2, seed=2))
    conditions = parse_experiment(experiment(1.0, missed_steps=0.2, seed=2)).imperfections.conditions(
        load("wam7"), 1000, 1e-3, 1e-4)
    missed = np.flatnonzero(conditions.missed)
    assert 150 < missed.size < 250 and 0 not in missed
    np.testing.assert_array_equal(result.tau[missed], result.tau[missed - 1])


def test_two_millisecond_sample_time():
    spec = parse_experiment({**experiment(20.0), "sample_time": 0.002})
    resolved = resolve(spec)
    assert resolved.nticks == 10_000 and resolved.substeps == 20
    result = simulate(resolved)
    assert result.summary()["bounded"]
    assert result.integral("e", 17.0)[1] < 0.01


def test_float_controller_stays_close_to_the_double_one():
    double = rollout(experiment(3.0))
    single_document = experiment(3.0)
    single_document["controller"]["precision"] = "float"
    single = rollout(single_document)
    difference = np.abs(single.q - double.q).max()
    assert 0 < difference < 1e-4, difference


def test_csv_reference_is_the_periodic_spline_of_its_samples(tmp_path):
    t = np.linspace(0.0, 1.0, 201)
    positions = np.zeros((t.size, 7))
    positions[:, 1] = 0.75 + 0.3 * np.sin(2 * np.pi * t)
    positions[:, 3], positions[:, 5] = 1.5, 0.9
    path = tmp_path / "task.csv"
    np.savetxt(path, np.column_stack([t, positions]), delimiter=",", header="t,q1,q2,q3,q4,q5,q6,q7", comments="")
    document = {"duration": 2.0, "reference": {"csv": str(path), "period": 1.0}, "controller": {"law": "rc"}}
    resolved = resolve(parse_experiment(document))
    time = np.arange(2000) * 1e-3
    np.testing.assert_allclose(resolved.reference.position[:, 1], 0.75 + 0.3 * np.sin(2 * np.pi * time), atol=1e-8)
    np.testing.assert_allclose(resolved.reference.acceleration[:, 1],
                               -0.3 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * time), atol=2e-3)
    assert simulate(resolved).summary()["bounded"]


def test_design_gains_come_from_the_lmi_for_this_loop():
    from wamrc.design.lmi import DesignSpec, design_gains
    from wamrc.design.stability import LoopSpec

    resolved = resolve(parse_experiment({**experiment(0.1), "controller": {"law": "rc", "gains": "design"}}))
    expected = design_gains(DesignSpec(loop=LoopSpec.from_period(1.0))).gains
    assert resolved.gains.rc_kp[0] == expected.kp and resolved.gains.rc_krc[6] == expected.krc
    assert resolved.gains.ct_kp[0] == 64.0


def test_as_built_design_is_certified_in_the_loops_as_built_and_the_experiments_own():
    """[controller.design] method = "as-built": for the thesis' loop the design of
    DesignSpec.as_built() (1 kHz and 500 Hz, one sample of latency, differenced velocity); for a
    500 Hz loop with a 100 Hz filtered velocity and one sample of delay, gains that also keep
    decay beta and the 6 dB margin there, which the former miss."""
    from wamrc.design.lmi import DesignSpec, design_gains
    from wamrc.design.stability import Implementation, LoopSpec, sampled_check

    design = {"law": "rc", "gains": "design", "design": {"method": "as-built"}}
    resolved = resolve(parse_experiment({**experiment(0.1), "controller": design}))
    expected = design_gains(DesignSpec.as_built()).gains
    assert (resolved.gains.rc_kp[0], resolved.gains.rc_kd[3], resolved.gains.rc_krc[6]) == \
        (expected.kp, expected.kd, expected.krc)
    own = Implementation(latency=1, velocity="filtered", velocity_cutoff=100.0, sample_time=2e-3)
    loop = LoopSpec.from_period(1.0, sample_time=2e-3)
    assert sampled_check(expected.scaled(2.0), loop, own).radius > 1.0  # the 6 dB margin missed there
    document = {**experiment(0.1, encoder_counts=4096, velocity_cutoff=100.0, actuator_delay=1),
                "sample_time": 0.002, "controller": design}
    gains = resolve(parse_experiment(document)).gains
    mine = type(expected)(gains.rc_kp[0], gains.rc_kd[0], gains.rc_krc[0])
    assert sampled_check(mine, loop, own).growth_rate <= -0.1 + 1e-9
    assert sampled_check(mine.scaled(2.0), loop, own).radius <= 1.0 + 1e-12
    assert abs(mine.kp) < abs(expected.kp)


def test_plain_differenced_velocity_is_an_infinite_cutoff():
    """velocity_cutoff = inf: qd_m is the backward difference of the measured angle."""
    spec = parse_experiment(tomllib.loads(
        'duration = 0.3\n[reference]\ntrajectory = "B"\n[imperfections]\nencoder_counts = 4096\n'
        'velocity_cutoff = inf\n'))
    result = simulate(resolve(spec))
    np.testing.assert_allclose(result.qd_measured[1:], np.diff(result.q_measured, axis=0) / 1e-3, rtol=1e-12,
                               atol=1e-9)
    assert parse_experiment(spec_to_toml(spec)).imperfections.velocity_cutoff == math.inf


@pytest.mark.parametrize("change, message", [
    ({"robot": "no_such_robot"}, "robot: unknown robot or bad robot file"),
    ({"reference": {"joint": [{"period": 1.0, "offset": 2.5}] * 7}}, "reference: joint 2 reaches 2.5 rad"),
    ({"sample_time": 0.0003}, "reference.period: L_Ref = 1 s is not a whole number of samples"),
    ({"sample_time": 0.00015}, "sample_time: 0.00015 s is not a multiple of the plant step"),
    ({"controller": {"law": "rc", "gains": "design", "design": {"beta": 8.0}}}, "controller.gains: design: "),
    ({"controller": {"law": "rc", "gains": "design", "design": {"method": "as built"}}},
     "controller.gains: design: method: 'as built' is not one of ['guaranteed-cost', 'as-built']"),
    ({"controller": {"law": "rc", "gains": "design", "design": {"gain_margin": 2.0}}},
     'controller.design.gain_margin: only with method = "as-built"'),
    ({"imperfections": {"velocity_cutoff": -math.inf}}, "imperfections.velocity_cutoff: must be a finite number"),
    ({"controller": {"law": ["rc"] * 3}}, "controller.law: needs one law per joint (7), got 3"),
    ({"colour": "red"}, "colour: unknown field"),
    ({"imperfections": {"jitter": 6e-4}}, "imperfections.jitter: "),
    ({"imperfections": {"link_scale": [1.0]}}, "imperfections.link_scale: needs 7 factors"),
    ({"imperfections": {"encoder_counts": 0}}, "imperfections.encoder_counts: must be an integer >= 1"),
    ({"imperfections": {"rounding": True}}, "imperfections.rounding: must be an integer >= 0"),
    ({"reference": {"trajectory": "C"}}, "reference.trajectory: unknown value 'C'"),
])
def test_validation_names_the_field_and_the_reason(change, message):
    document = {**experiment(1.0), **change}
    with pytest.raises(ExperimentError) as error:
        resolve(parse_experiment(document, Path("bad.toml")))
    assert str(error.value).startswith(f"bad.toml: {message}"), str(error.value)


def test_run_command_writes_metrics_and_the_log(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text('name = "short"\nduration = 0.5\nlog = true\n[reference]\ntrajectory = "B"\n'
                    '[controller]\nlaw = "rc"\n[imperfections]\nencoder_counts = 4096\n')
    done = subprocess.run([sys.executable, "-m", "wamrc", "run", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, check=True)
    assert "bounded = True" in done.stdout
    folder = tmp_path / "out" / "short"
    document = json.loads((folder / "metrics.json").read_text())
    assert document["experiment"]["imperfections"]["encoder_counts"] == 4096
    log = np.loadtxt(folder / "signals.csv", delimiter=",", skiprows=1)
    assert log.shape == (500, 1 + 8 * 7)
    assert (folder / "error.png").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text('robot = "nope"\n[reference]\ntrajectory = "B"\n')
    failed = subprocess.run([sys.executable, "-m", "wamrc", "run", str(bad)], capture_output=True, text=True)
    assert failed.returncode == 2 and failed.stderr.count("\n") == 1
    assert f"{bad}: robot: unknown robot" in failed.stderr
