"""The generated C controller (NAME_controller.{h,c}): its C tests under gcc and clang with the
strict flags and under -fsanitize=address,undefined; the replay of a recorded Case 2 run
against the Python reference controllers, bit for bit; the same bits on AArch64 (qemu); builds
for Cortex-M7 and from C++17; the real-time example; the Python binding's error reporting."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gen.emit import emit
from gen.emit.controller import SAFE_DAMPING, TRANSFER_TIME
from gen.model import build_model
from gen.robot import load
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.firmware import ERROR_CODES, RC, ControllerError, FirmwareController, thesis_config
from wamrc.control.gains import THESIS_GAINS
from wamrc.control.linearization import FeedbackLinearization, description_parameters
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_CUTOFF, THESIS_DELAY, JointSwitch, RepetitiveController
from wamrc.dynamics.compiled import CompiledDynamics
from wamrc.experiments.case2 import Experiment, run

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
    command = [compiler, *STRICT, *flags, f"-I{folder}", f"-I{EXAMPLE}", "-o", str(output), *map(str, sources), *link]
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


@pytest.mark.parametrize("compiler, flags", [
    ("gcc", ["-O2"]), ("clang", ["-O2"]), ("gcc", SANITIZERS), ("clang", SANITIZERS),
], ids=["gcc", "clang", "gcc-sanitizers", "clang-sanitizers"])
def test_c_tests_pass(wam7, tmp_path, compiler, flags):
    """Validation, saturation, supervisor, anti-windup and bumpless switching (test_controller.c)."""
    program = build(compiler, flags, c_sources(wam7, CONTROLLER_TESTS / "test_controller.c"), wam7, tmp_path / "t")
    result = subprocess.run([program], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip().endswith(" 0 failed"), result.stdout + result.stderr
    assert "runtime error" not in result.stderr and "AddressSanitizer" not in result.stderr, result.stderr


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
    robot = load("wam7")
    controller = FirmwareController.load(wam7_params)
    config = controller.default_config()
    assert config.sample_time == SAMPLE_TIME and config.rc_cutoff == THESIS_CUTOFF and config.rc_delay == THESIS_DELAY
    assert list(config.ct_kp) == [64.0] * 7 and list(config.ct_kd) == [16.0] * 7
    assert (config.rc_kp[0], config.rc_kd[0], config.rc_krc[0]) == (THESIS_GAINS.kp, THESIS_GAINS.kd, THESIS_GAINS.krc)
    assert list(config.effort) == [link.effort for link in robot.links]
    assert list(config.position_min) == [link.limits[0] for link in robot.links]
    assert list(config.position_max) == [link.limits[1] for link in robot.links]
    assert list(config.velocity_max) == [np.inf] * 7 and list(config.tracking_max) == [np.inf] * 7
    assert config.safe_damping == SAFE_DAMPING and config.transfer_time == TRANSFER_TIME
    assert list(config.p) == robot.standard_parameters()
    assert controller.delay_samples(SAMPLE_TIME, THESIS_DELAY) == 984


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
        "    double q[WAM7_NDOF] = {}, zero[WAM7_NDOF] = {}, tau[WAM7_NDOF];\n"
        "    int fault = wam7_controller_step(&controller, q, zero, q, zero, zero, tau, nullptr);\n"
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


def test_realtime_example_runs_for_one_second(wam7, tmp_path):
    """The example's Makefile builds it; 1 s at 1 kHz and 500 Hz reports latency and deadlines
    (numbers not judged: this is a shared machine)."""
    result = subprocess.run(["make", "-C", EXAMPLE, f"GENERATED={wam7}", f"BUILD={tmp_path}"], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    result = subprocess.run([tmp_path / "realtime", "1"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["1000", "500"]
    for line, ticks in zip(lines, (1000, 500)):
        assert f"{ticks} ticks, latency p50" in line and "missed deadlines" in line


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
        q, qd, r, rd, rdd = (rng.uniform(-0.3, 0.3, (5, 7)) + np.array([0, 0.75, 0, 1.5, 0, 0.9, 0])).astype(np.float32)
        q = r + (q - r) * 0.01
        tau_f = single.step(q, qd, r, rd, rdd)[0].astype(float)
        tau_d = double.step(q.astype(float), qd.astype(float), r.astype(float), rd.astype(float),
                            rdd.astype(float))[0]
        worst, largest = max(worst, np.abs(tau_f - tau_d).max()), max(largest, np.abs(tau_d).max())
    assert single.status.fault == double.status.fault == 0
    assert worst <= 1e-4 * largest
