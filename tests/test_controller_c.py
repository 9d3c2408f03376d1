"""The generated C controller (NAME_controller.{h,c}): its C tests (tests/firmware/controller:
every fault class in both directions, each reaction, the clock, the hold under load, the rate
bound of a switch) under gcc and clang with the strict flags, under -fsanitize=address,undefined,
on AArch64 (qemu) and against the float build; the replay of a recorded Case 2 run against the
Python reference controllers, bit for bit, and the same with every default check on; the hold in
the MuJoCo plant; the same bits on AArch64; builds for Cortex-M7 and from C++17; the real-time
example and its gains; the safe defaults and the Python binding's error reporting."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from gen.emit import emit
from gen.emit.controller import (JITTER_MAX, REFERENCE_MARGIN_FRACTION, REPEAT_MAX, SAFE_DAMPING, SKIP_MAX,
                                 TRACKING_FRACTION, TRANSFER_TIME, hold_gains)
from gen.model import build_model
from gen.robot import load
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.firmware import (CT, ERROR_CODES, FAULT_CODES, REACTION_CODES, RC, TIMING_CODES, ControllerError,
                                    FirmwareController, thesis_config)
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.linearization import FeedbackLinearization, description_parameters
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_CUTOFF, THESIS_DELAY, JointSwitch, RepetitiveController
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.experiments.case2 import Experiment, run
from wamrc.plant.simulator import Plant, PlantOptions

ROOT = Path(__file__).resolve().parents[1]
CONTROLLER_TESTS = ROOT / "tests" / "firmware" / "controller"
EXAMPLE = ROOT / "examples" / "realtime"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-ffp-contract=off"]
SANITIZERS = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


@pytest.fixture(scope="module")
def wam7(tmp_path_factory) -> Path:
    return emit(build_model(load("wam7")), tmp_path_factory.mktemp("generated"))


@pytest.fixture(scope="module")
def wam7_params(tmp_path_factory) -> Path:
    return emit(build_model(load("wam7"), runtime_parameters=True), tmp_path_factory.mktemp("generated"))


def build(compiler: str, flags: list[str], sources: list[Path], folder: Path, output: Path) -> Path:
    link = [] if "-c" in flags else ["-lm"]
    command = [compiler, *STRICT, *flags, f"-I{folder}", f"-I{EXAMPLE}", f"-I{CONTROLLER_TESTS}", "-o", str(output),
               *map(str, sources), *link]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, " ".join(command) + "\n" + result.stderr
    return output


def c_sources(folder: Path, *extra: Path) -> list[Path]:
    """The controller, the dynamics core it calls (NAME_dynamics.c: tau and G) and the plant."""
    return [*extra, folder / "wam7_controller.c", folder / "wam7_dynamics.c", EXAMPLE / "model_plant.c"]


def folder_sources(folder: Path) -> list[Path]:
    """Every C source of a generated folder: the dynamics' (the manifest's `sources`), then the controller's."""
    manifest = json.loads((folder / "manifest.json").read_text())
    return [folder / file for file in manifest["sources"]] + [folder / f"{manifest['name']}_controller.c"]


def run_c_tests(command: list) -> str:
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0 and result.stdout.strip().endswith(" 0 failed"), result.stdout + result.stderr
    assert "runtime error" not in result.stderr and "AddressSanitizer" not in result.stderr, result.stderr
    return result.stdout


@pytest.mark.parametrize("compiler, flags", [
    ("gcc", ["-O2"]), ("clang", ["-O2"]), ("gcc", SANITIZERS), ("clang", SANITIZERS),
], ids=["gcc", "clang", "gcc-sanitizers", "clang-sanitizers"])
def test_c_tests_pass(wam7, tmp_path, compiler, flags):
    """Validation, every fault class and reaction, the clock, saturation, the hold under load, the
    rate bound of a switch, anti-windup (test_controller.c)."""
    run_c_tests([build(compiler, flags, c_sources(wam7, CONTROLLER_TESTS / "test_controller.c"), wam7, tmp_path / "t")])


def test_c_tests_pass_against_the_float_build(wam7, wam7_float, tmp_path):
    """The same C tests on the single-precision controller (float dynamics, the arm still double)."""
    sources = [CONTROLLER_TESTS / "test_controller.c", wam7_float / "wam7_float_controller.c",
               wam7_float / "wam7_float_dynamics.c", wam7 / "wam7_dynamics.c", EXAMPLE / "model_plant.c"]
    run_c_tests([build("gcc", ["-O2", "-DFLOAT_BUILD", f"-I{wam7_float}"], sources, wam7, tmp_path / "t")])


def test_c_tests_pass_on_aarch64(wam7, tmp_path):
    """The same C tests cross-compiled for AArch64 Linux, run under qemu-aarch64."""
    program = build("aarch64-linux-gnu-gcc", ["-O2", "-static"], c_sources(wam7, CONTROLLER_TESTS / "test_controller.c"),
                    wam7, tmp_path / "t")
    run_c_tests(["qemu-aarch64", program])


def replay(seconds: float) -> None:
    """A Case 2 run (trajectory A, RC on joint 2, description D3, friction) with the Python
    engine, its recorded (q, qd, r, r', r'') fed to the C controller: tau and nu bit for bit."""
    robot = load("wam7")
    experiment = Experiment("A", "rc", "D3", (0.1, 0.1), duration=seconds)
    recorded = run(experiment, robot, engine="python")
    parameters = description_parameters(robot, "D3")
    controller = FirmwareController.load("wam7_params")
    mask = experiment.repetitive_mask(robot.ndof)
    controller.init(thesis_config(controller, ComputedTorque(), RepetitiveController(THESIS_GAINS, robot.ndof), mask,
                                  parameters))
    from wamrc.experiments.case2 import TRAJECTORIES

    reference = TRAJECTORIES["A"]()(recorded.time)
    tau, nu = np.empty_like(recorded.tau), np.empty_like(recorded.nu)
    for k in range(len(recorded.time)):
        step_tau, status = controller.step(recorded.q[k], recorded.qd[k], reference.position[k],
                                           reference.velocity[k], reference.acceleration[k])
        tau[k], nu[k] = step_tau, status.nu
    np.testing.assert_array_equal(nu, recorded.nu)
    np.testing.assert_array_equal(tau, recorded.tau)


def test_replay_of_5_s_of_case_2_is_bit_identical():
    replay(5.0)


@pytest.mark.slow
def test_replay_of_60_s_of_case_2_is_bit_identical():
    replay(60.0)


def test_run_time_parameter_controller_equals_the_reference_on_random_signals(wam7_params):
    """Every sample of 3000 (the delay line wraps three times): random states and references,
    RC on joints 2 and 5, per-joint CT gains, description D2."""
    robot = load("wam7")
    parameters = description_parameters(robot, "D2")
    controller = FirmwareController.load(wam7_params)
    mask = np.array([0, 1, 0, 0, 1, 0, 0], dtype=bool)
    computed_torque = ComputedTorque(kp=tuple(50.0 + 5 * i for i in range(7)), kd=tuple(14.0 + i for i in range(7)))
    repetitive = RepetitiveController(THESIS_GAINS, robot.ndof)
    controller.init(thesis_config(controller, computed_torque, repetitive, mask, parameters))
    reference = JointSwitch(repetitive, computed_torque, mask)
    linearization = FeedbackLinearization(CompiledDynamics.load(wam7_params), parameters)
    rng = np.random.default_rng(7)
    for _ in range(3000):
        q, qd, r, rd, rdd = rng.uniform(-1.0, 1.0, (5, robot.ndof))
        nu = reference.step(r, rd, rdd, q, qd)
        tau, status = controller.step(q, qd, r, rd, rdd)
        np.testing.assert_array_equal(np.array(status.nu), nu)
        np.testing.assert_array_equal(tau, linearization.torque(q, qd, nu))


def test_with_every_default_check_on_the_controller_is_still_the_reference_law(wam7_params):
    """3000 samples of RC on joints 2 and 5 near a reference within every default limit (the
    range less its margin, OpenRAVE's velocities, the tracking bounds; the thesis has no
    saturation): the supervisor checks every sample, finds nothing, every sample is on time, and
    nu and tau are the Python reference's bit for bit."""
    robot = load("wam7")
    parameters = description_parameters(robot, "D1")
    controller = FirmwareController.load(wam7_params)
    mask = np.array([0, 1, 0, 0, 1, 0, 0], dtype=bool)
    repetitive = RepetitiveController(THESIS_GAINS, robot.ndof)
    controller.init(thesis_config(controller, ComputedTorque(), repetitive, mask, parameters, supervised=True))
    config = controller.state.config
    assert all(np.isfinite(config.velocity_max)) and all(np.isfinite(config.tracking_max))
    reference = JointSwitch(repetitive, ComputedTorque(), mask)
    linearization = FeedbackLinearization(CompiledDynamics.load(wam7_params), parameters)
    low = np.array(config.position_min) + np.array(config.reference_margin)
    high = np.array(config.position_max) - np.array(config.reference_margin)
    rng = np.random.default_rng(11)
    for _ in range(3000):
        r = rng.uniform(low, high)
        q = np.clip(r + rng.uniform(-0.9, 0.9) * np.array(config.tracking_max), config.position_min, config.position_max)
        qd, rd = rng.uniform(-0.9, 0.9, (2, robot.ndof)) * np.array(config.velocity_max)
        rdd = rng.uniform(-5.0, 5.0, robot.ndof)
        nu = reference.step(r, rd, rdd, q, qd)
        tau, status = controller.step(q, qd, r, rd, rdd)
        assert status.fault == 0 and status.timing in (TIMING_CODES["FIRST"], TIMING_CODES["ON_TIME"])
        np.testing.assert_array_equal(np.array(status.nu), nu)
        np.testing.assert_array_equal(tau, linearization.torque(q, qd, nu))
    assert status.timing_counts[TIMING_CODES["ON_TIME"]] == 2999


def hold_in_mujoco(load_torque: float, reaction: str, seconds: float) -> tuple[float, float]:
    """The C controller (every default on, RC on joint 2 tracking 0.15 rad at 1 Hz) stepped on the
    MuJoCo plant of the robot file (10 plant steps a sample, no joint stops); at 2 s joint 2's
    reference jumps out of range (REFERENCE fault) and `load_torque` acts on joint 2 from then on.
    Returns max |q_2 - q_2 at the fault| and |qd_2| at the end."""
    robot = load("wam7")
    controller = FirmwareController.load("wam7")
    config = controller.default_config()
    config.mode[1] = RC
    config.reaction[FAULT_CODES["REFERENCE"]] = REACTION_CODES[reaction]
    controller.init(config)
    plant = Plant(robot, PlantOptions(joint_limits=False))
    pose = np.array([0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0])
    plant.reset(pose, np.eye(robot.ndof)[1] * 0.15 * 2 * np.pi)
    steps = round(SAMPLE_TIME / plant.timestep)
    held, drift = None, 0.0
    for k in range(round(seconds / SAMPLE_TIME)):
        t = k * SAMPLE_TIME
        r, rd, rdd = pose.copy(), np.zeros(robot.ndof), np.zeros(robot.ndof)
        r[1] += 0.15 * np.sin(2 * np.pi * t)
        rd[1], rdd[1] = 0.15 * 2 * np.pi * np.cos(2 * np.pi * t), -0.15 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t)
        if t >= 2.0:
            r[1] = 3.0
        q = plant.q.copy()
        tau, status = controller.step(q, plant.qd.copy(), r, rd, rdd)
        if k == 2000:
            assert status.fault == FAULT_CODES["REFERENCE"] and status.reaction == REACTION_CODES[reaction]
            held = q[1]
        else:
            assert status.fault == (0 if k < 2000 else FAULT_CODES["REFERENCE"])
        if held is not None:
            drift = max(drift, abs(q[1] - held))
        plant.step(tau + np.eye(robot.ndof)[1] * (load_torque if t >= 2.0 else 0.0), steps)
    return drift, abs(plant.qd[1])


@pytest.mark.parametrize("load_torque", [10.0, -10.0])
def test_hold_keeps_joint_2_within_0_05_rad_under_10_N_m_in_mujoco(load_torque):
    """The HOLD reaction against an independent plant (MuJoCo's dynamics of the robot file): the
    fault at full speed (0.94 rad/s), then 35 s under the load: within 0.05 rad, at rest; the
    former safe law (DAMP) lets the same load drive joint 2 away."""
    drift, speed = hold_in_mujoco(load_torque, "HOLD", 37.0)
    assert drift <= 0.05 and speed < 1e-3
    drift, speed = hold_in_mujoco(load_torque, "DAMP", 7.0)
    assert drift > 1.0 and speed > 0.5


def test_drive_model_controller_linearises_with_the_rotor_inertias(tmp_path):
    """python -m gen wam7 --drives --runtime-parameters: the controller's p holds the standard
    and the drive parameters (its default: the robot file's) and its torque is the drive model's
    M^ nu + V^ + G^ (rotor inertias on M's diagonal) at every sample of random signals."""
    robot = load("wam7")
    model = build_model(robot, runtime_parameters=True, drives=True)
    folder = emit(model, tmp_path)
    controller = FirmwareController.load(folder)
    assert list(controller.default_config().p) == model.parameter_values
    parameters = np.array(model.parameter_values) * np.random.default_rng(3).uniform(0.8, 1.2, len(model.parameter_values))
    computed_torque = ComputedTorque.from_settling_time(0.5, 1.0)
    repetitive = RepetitiveController(THESIS_GAINS, robot.ndof)
    mask = np.zeros(robot.ndof, dtype=bool)
    controller.init(thesis_config(controller, computed_torque, repetitive, mask, parameters))
    reference = JointSwitch(repetitive, computed_torque, mask)
    dynamics = CompiledDynamics.load(folder)
    linearization = FeedbackLinearization(dynamics, parameters)
    rng = np.random.default_rng(8)
    for _ in range(200):
        q, qd, r, rd, rdd = rng.uniform(-1.0, 1.0, (5, robot.ndof))
        nu = reference.step(r, rd, rdd, q, qd)
        tau, _ = controller.step(q, qd, r, rd, rdd)
        np.testing.assert_array_equal(tau, linearization.torque(q, qd, nu))
        rigid = dynamics.inverse_dynamics(q, qd, nu, np.concatenate([parameters[:70], np.zeros(7)]))
        np.testing.assert_allclose(tau - rigid, parameters[70:] * nu, rtol=1e-12, atol=1e-12)


def test_defaults_are_the_thesis_and_the_robot_file(wam7_params):
    """The thesis' gains and every safety default from the robot file (velocity: OpenRAVE's WAM,
    gen/robots/wam7.toml) or from a rule on it (tracking and reference margin from the range)."""
    robot = load("wam7")
    controller = FirmwareController.load(wam7_params)
    config = controller.default_config()
    assert config.sample_time == SAMPLE_TIME and config.rc_cutoff == THESIS_CUTOFF and config.rc_delay == THESIS_DELAY
    assert list(config.ct_kp) == [64.0] * 7 and list(config.ct_kd) == [16.0] * 7
    assert (config.rc_kp[0], config.rc_kd[0], config.rc_krc[0]) == (THESIS_GAINS.kp, THESIS_GAINS.kd, THESIS_GAINS.krc)
    assert list(config.effort) == [link.effort for link in robot.links]
    assert list(config.position_min) == [link.limits[0] for link in robot.links]
    assert list(config.position_max) == [link.limits[1] for link in robot.links]
    assert list(config.velocity_max) == [1.5708, 1.0472, 2.0944, 2.0944, 4.1888, 4.1888, 1.0472]
    spans = [link.limits[1] - link.limits[0] for link in robot.links]
    assert list(config.tracking_max) == [TRACKING_FRACTION * span for span in spans]
    assert list(config.reference_margin) == [REFERENCE_MARGIN_FRACTION * span for span in spans]
    assert list(config.hold_kp) == [hold_gains()[0]] * 7 and list(config.hold_kd) == [hold_gains()[1]] * 7
    assert list(config.reaction) == [REACTION_CODES["NONE"], REACTION_CODES["BRAKE"]] + [REACTION_CODES["HOLD"]] * 6
    assert (config.jitter_max, config.skip_max, config.repeat_max) == (JITTER_MAX, SKIP_MAX, REPEAT_MAX)
    assert config.safe_damping == SAFE_DAMPING and config.transfer_time == TRANSFER_TIME
    assert list(config.p) == robot.standard_parameters()
    assert controller.delay_samples(SAMPLE_TIME, THESIS_DELAY) == 984
    controller.init(config)
    assert controller.period == 1_000_000


def test_a_limit_the_robot_file_does_not_give_is_an_init_error_until_set_or_unlimited():
    """planar2.toml gives no joint velocities, efforts or ranges: their defaults are NaN (not
    configured). ur5.toml gives them all (3.15 and 3.2 rad/s from its URDF); with its velocity_max unset
    (NaN) init refuses it, naming the field; a value, or NAME_UNLIMITED (inf), is accepted."""
    unconfigured = FirmwareController.load("planar2").default_config()
    for field in ("velocity_max", "effort", "position_min", "position_max"):
        assert all(np.isnan(getattr(unconfigured, field))), field
    controller = FirmwareController.load("ur5")
    config = controller.default_config()
    assert list(config.velocity_max) == [3.15] * 3 + [3.2] * 3
    controller.init(config)
    config.velocity_max[:] = [np.nan] * 6
    with pytest.raises(ControllerError, match="velocity_max must be positive; NaN means not configured") as error:
        controller.init(config)
    assert error.value.code == ERROR_CODES["EVELOCITY"]
    config.velocity_max[:] = [np.inf] * 6
    controller.init(config)
    config.velocity_max[:] = [3.0] * 6
    controller.init(config)


def test_hold_gains_keep_a_gain_margin_of_2_in_the_loops_as_built():
    """The HOLD PD (nu = KP (q_hold - q) - KD qd on the linearised joint q'' = nu) sampled at 1 kHz
    and 500 Hz with one sample of latency and the backward-difference velocity: the explicit
    4-state loop (q, qd, q[k-1], u[k-1]) is stable with the gains and with twice the gains."""
    kp, kd = hold_gains()
    for sample_time in (1e-3, 2e-3):
        for factor in (1.0, 2.0):
            a = np.array([[1.0, sample_time, 0.0, sample_time**2 / 2], [0.0, 1.0, 0.0, sample_time],
                          [1.0, 0.0, 0.0, 0.0],
                          [-factor * (kp + kd / sample_time), 0.0, factor * kd / sample_time, 0.0]])
            assert np.abs(np.linalg.eigvals(a)).max() < 0.99, (sample_time, factor)


def test_bad_configuration_is_an_error_code_with_a_message(wam7_params):
    controller = FirmwareController.load(wam7_params)
    config = controller.default_config()
    config.p[13] = float("nan")
    with pytest.raises(ControllerError, match="wam7_params_controller: the run-time parameters p must be finite") as error:
        controller.init(config)
    assert error.value.code == ERROR_CODES["EPARAMETERS"]
    config = controller.default_config()
    config.mode[2] = 5
    with pytest.raises(ControllerError, match="mode must be WAM7_PARAMS_CT"):
        controller.init(config)
    controller.init(controller.default_config())
    with pytest.raises(ControllerError, match="joint must be in 0 .. NDOF - 1"):
        controller.set_mode(7, RC)


def test_aarch64_gives_the_same_bits(wam7, tmp_path):
    """Dynamics at 200 random states and a 3 s closed loop, cross-compiled for AArch64 Linux and
    run under qemu-aarch64: every printed number (C99 %a) equals the x86-64 one."""
    sources = c_sources(wam7, CONTROLLER_TESTS / "vectors.c")
    native = build("gcc", ["-O2"], sources, wam7, tmp_path / "native")
    cross = build("aarch64-linux-gnu-gcc", ["-O2", "-static"], sources, wam7, tmp_path / "aarch64")
    expected = subprocess.run([native], capture_output=True, text=True, check=True).stdout
    printed = subprocess.run(["qemu-aarch64", cross], capture_output=True, text=True, check=True).stdout
    assert printed.count("\n") == 3600
    assert printed == expected


def test_cortex_m7_build(wam7, tmp_path):
    """Double on Cortex-M7 (fpv5-d16): every source of the dynamics and the controller compiles
    under the strict flags."""
    for source in folder_sources(wam7):
        build("arm-none-eabi-gcc", ["-O2", "-mthumb", "-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard",
                                    "-fstack-usage", "-c"], [source], wam7, tmp_path / f"{source.stem}.o")
        assert (tmp_path / f"{source.stem}.su").is_file()


def test_the_header_links_from_cplusplus17(wam7, tmp_path):
    program = tmp_path / "main.cpp"
    program.write_text(
        '#include <cstdio>\n#include <vector>\n#include "wam7_controller.h"\n'
        "int main() {\n"
        "    wam7_controller controller;\n    wam7_controller_config config;\n"
        "    std::vector<double> line(WAM7_CONTROLLER_DELAY_LINE_LENGTH(WAM7_CONTROLLER_DEFAULT_DELAY_SAMPLES));\n"
        "    wam7_controller_default_config(&config);\n"
        "    if (wam7_controller_init(&controller, &config, line.data(), line.size()) != WAM7_CONTROLLER_OK) return 1;\n"
        "    double q[WAM7_NDOF] = {0, 0.75, 0, 1.5, 0, 0.9, 0}, zero[WAM7_NDOF] = {}, tau[WAM7_NDOF];\n"
        "    int fault = wam7_controller_step(&controller, 0, q, zero, q, zero, zero, tau, nullptr);\n"
        '    std::printf("%d %s\\n", fault, wam7_controller_strerror(WAM7_CONTROLLER_EMODE));\n}\n')
    strict = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", f"-I{wam7}"]
    objects = []
    for part in ("dynamics", "controller"):
        objects.append(tmp_path / f"{part}.o")
        subprocess.run(["cc", "-std=c99", *strict, "-c", "-o", objects[-1], wam7 / f"wam7_{part}.c"], check=True)
    result = subprocess.run(["c++", "-std=c++17", *strict, "-o", tmp_path / "main", program, *objects, "-lm"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    printed = subprocess.run([tmp_path / "main"], capture_output=True, text=True, check=True).stdout
    assert printed == "0 mode must be WAM7_CT (0) or WAM7_RC (1)\n"


@pytest.fixture(scope="module")
def realtime(wam7, tmp_path_factory) -> Path:
    """The real-time example, built by its Makefile."""
    build_dir = tmp_path_factory.mktemp("realtime")
    result = subprocess.run(["make", "-C", EXAMPLE, f"GENERATED={wam7}", f"BUILD={build_dir}"], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return build_dir / "realtime"


def realtime_lines(program: Path, *arguments: str) -> list[str]:
    result = subprocess.run([program, *arguments], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


def test_realtime_example_runs_for_one_second_at_1_khz_and_500_hz(realtime):
    """On the real clock (numbers not judged: a shared machine, maybe without mlockall, SCHED_FIFO
    or the affinity, whose refusal is a line on stderr, not a failure): one line per rate with its
    own gains, latency, overruns, timing codes and watchdogs."""
    result = subprocess.run([realtime, "1"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["1000", "500"]
    for line, ticks in zip(lines, (1000, 500)):
        assert f"{ticks} ticks, gains" in line and "latency p50" in line and "overruns" in line and "watchdog" in line
    for line in result.stderr.splitlines():
        assert line.startswith("realtime: ") and " refused (" in line, line


def test_realtime_example_says_what_an_unprivileged_user_is_refused(realtime):
    """As an ordinary user (nobody, when the tests run as root) SCHED_FIFO is refused: a line on
    stderr says so and how to grant it, and the loop runs at normal priority."""
    command = [realtime, "0.2", "1000"]
    if os.geteuid() == 0:
        folder = Path(tempfile.mkdtemp(prefix="realtime-"))
        folder.chmod(0o755)
        shutil.copy(realtime, folder / "realtime")
        command = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", folder / "realtime", "0.2", "1000"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "realtime: SCHED_FIFO priority 80 refused (Operation not permitted): running at normal priority" \
        in result.stderr
    assert result.stdout.startswith("  1000 Hz: 200 ticks")


def timing_counts(line: str) -> dict[str, int]:
    counts = re.search(r"timing: ([\d ]+) \(", line).group(1).split()
    return dict(zip(TIMING_CODES, map(int, counts)))


def test_realtime_example_on_a_simulated_clock_tracks_holds_and_fills(realtime):
    """-n, the simulated clock (the same every run): 5 s at each rate with the as-built gains of
    gains.h for that rate track without a fault; a reference out of range at 1.5 s is a REFERENCE
    fault whose HOLD torque is sent to the end, the arm within 0.05 rad; a 3-period stall is one
    overrun of 3 skipped periods, which the controller fills (SKIPPED, no fault); a 6-period stall
    trips both watchdogs and is a TIMING fault."""
    for line, rate in zip(realtime_lines(realtime, "-n", "5"), ("1000", "500")):
        assert line.split()[0] == rate and "no fault" in line, line
        assert float(re.search(r"max \|e_2\| over the last second (\S+) rad", line).group(1)) < 1e-4, line
        assert timing_counts(line)["ON_TIME"] == int(rate) * 5 - 1
    for line in realtime_lines(realtime, "-n", "-f", "1.5", "5"):
        fault = re.search(r"fault at tick (\d+): a reference .* \(joint 2\) -> HOLD, its torque sent for (\d+) ticks, "
                          r"brake not requested; max \|q_2 - q_2 at the fault\| (\S+) rad", line)
        assert fault is not None, line
        tick, sent, excursion = int(fault.group(1)), int(fault.group(2)), float(fault.group(3))
        assert tick + sent == (5000 if line.split()[0] == "1000" else 2500) and excursion <= 0.05
    line = realtime_lines(realtime, "-n", "-s", "0.5", "3", "1000")[0]
    assert "1 overruns, 3 periods skipped" in line and "no fault" in line and timing_counts(line)["SKIPPED"] == 1
    assert "watchdog 0; drives' watchdog 0" in line
    line = realtime_lines(realtime, "-n", "-s", "0.5", "-S", "6", "3", "500")[0]
    assert "watchdog 1; drives' watchdog 1;" in line and "fault at tick" in line and "the clock went back" in line


@pytest.fixture(scope="module")
def wam7_float(tmp_path_factory) -> Path:
    return emit(build_model(load("wam7")), tmp_path_factory.mktemp("generated"), precision="float")


def test_float_dynamics_within_1e_4_of_double(wam7, wam7_float):
    from gen.bench_controller import float_error

    assert float_error(wam7, wam7_float, count=10_000) <= 1e-4


def test_float_build_has_no_double_promotion_and_builds_for_cortex_m4f(wam7_float, tmp_path):
    """gcc and clang on x86-64 and arm-none-eabi-gcc for Cortex-M4F (single-precision FPU),
    -Wdouble-promotion -Werror: the float build never computes in double."""
    sources = folder_sources(wam7_float)
    assert len(sources) == 8  # the core, C, Y, Yb, forward dynamics, derivatives, kinematics; the controller
    for source in sources:
        for compiler, flags in (("gcc", []), ("clang", []), ("arm-none-eabi-gcc", [
                "-mthumb", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-fstack-usage"])):
            build(compiler, ["-O2", "-Wdouble-promotion", "-c", *flags], [source], wam7_float,
                  tmp_path / f"{source.stem}.o")


def test_float_controller_tracks_like_the_double_one(wam7_float, wam7):
    """The float controller on the float dynamics, stepped on the same recorded states as the
    double one (a 3000-sample random walk), agrees to single-precision accuracy."""
    single, double = FirmwareController.load(wam7_float), FirmwareController.load(wam7)
    for controller in (single, double):
        config = controller.default_config()
        config.mode[1] = RC
        controller.init(config)
    rng = np.random.default_rng(5)
    worst = largest = 0.0
    for _ in range(3000):
        q, qd, r, rd, rdd = (rng.uniform(-0.3, 0.3, (5, 7))  # positions about a pose, speeds within the limits
                             + np.array([1, 0, 1, 0, 0]).reshape(5, 1) * [0, 0.75, 0, 1.5, 0, 0.9, 0]).astype(np.float32)
        q = r + (q - r) * 0.01
        tau_f = single.step(q, qd, r, rd, rdd)[0].astype(float)
        tau_d = double.step(q.astype(float), qd.astype(float), r.astype(float), rd.astype(float),
                            rdd.astype(float))[0]
        worst, largest = max(worst, np.abs(tau_f - tau_d).max()), max(largest, np.abs(tau_d).max())
    assert single.status.fault == double.status.fault == 0
    assert worst <= 1e-4 * largest


def design_gains_module():
    """examples/realtime/design_gains.py, which writes examples/realtime/gains.h."""
    spec = importlib.util.spec_from_file_location("design_gains", EXAMPLE / "design_gains.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def committed_gains() -> dict[float, tuple[float, ...]]:
    rows = re.findall(r"\{(\d+\.\d), ([^,]+), ([^,]+), ([^,]+), ([^}]+)\}", (EXAMPLE / "gains.h").read_text())
    return {float(row[0]): tuple(float(value) for value in row[1:]) for row in rows}


def test_realtime_gains_are_the_as_built_design_for_each_rate_and_stable_as_rounded():
    """gains.h's 500 Hz row is what design_gains.py designs now (the as-built design for one sample
    of latency and a differenced velocity at Ts = 2 ms); every row, as rounded to 7 digits, is
    stable in its own loop as built (wamrc.design.stability) and keeps the design's gain margin of 2,
    which is its active constraint: with twice the gains the loop is on the stability boundary, to
    within the rounding (radius 1 + 2e-9)."""
    from wamrc.design.stability import sampled_check

    module = design_gains_module()
    gains = committed_gains()
    assert sorted(gains) == [500.0, 1000.0]
    assert gains[500.0] == module.designed(500.0)
    for rate, (kp, kd, krc, delay) in gains.items():
        loop, implementation = module.loop_as_built(rate)
        assert abs(delay - loop.delay) <= 1e-6 * loop.delay
        assert sampled_check(RepetitiveGains(kp, kd, krc), loop, implementation).radius < 1.0 - 1e-4
        assert sampled_check(RepetitiveGains(kp, kd, krc).scaled(2.0), loop, implementation).radius < 1.0 + 1e-8


@pytest.mark.slow
def test_realtime_gains_header_is_what_design_gains_writes():
    assert (EXAMPLE / "gains.h").read_text() == design_gains_module().header_text()
