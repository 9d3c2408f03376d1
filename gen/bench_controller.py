"""`python -m gen.bench_controller`: the shipped C controller of generated/wam7 (one full
NAME_controller_step: clock, supervisor, law, inverse dynamics, status; double) against the Python
reference controller's step, and the controller's footprint on microcontrollers.

Step: gen/bench_controller_harness.c, built with -O2 -march=x86-64-v3 -ffp-contract=off (valgrind
cannot run AVX-512; no fused multiply-adds, so the results stay bit-identical to the reference),
runs batches of steps one period apart over pre-generated states near a reference (every default
check on, RC on every joint, nothing trips, every sample on time; the status filled): median ns
per step over the batches, and instructions per step under `valgrind --tool=callgrind`, also for
the x86-64 baseline ISA (-O2 alone) with the part of it that is the dynamics (NAME_inverse_dynamics
and its sincos). The Python side is wamrc.control's JointSwitch(RepetitiveController,
ComputedTorque) plus FeedbackLinearization.torque on the same kind of states, timed in this process.

Footprint: every C source of the folder (the dynamics core NAME_dynamics.c, which is all the
controller calls, each model term's unit, NAME_controller.c) cross-compiled with
arm-none-eabi-gcc -O2 for Cortex-M7 (-mfpu=fpv5-d16 -mfloat-abi=hard, double) and, when the
folder is a single-precision build (`python -m gen NAME --precision float`), for Cortex-M4F
(-mfpu=fpv4-sp-d16, -Wdouble-promotion -Werror): text bytes (`size`) per source and stack bytes
per function (-fstack-usage).

Timings are reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gen.bench import _run
from gen.robot import load

REPOSITORY = Path(__file__).resolve().parent.parent
HARNESS_C = Path(__file__).resolve().parent / "bench_controller_harness.c"
OPTIMISATION = ["-O2", "-march=x86-64-v3", "-ffp-contract=off"]
BASELINE = ["-O2", "-ffp-contract=off"]
"""The x86-64 baseline ISA (SSE2, two-operand instructions): more instructions for the same work."""
STEP_TARGETS = {"ns": 400.0, "instructions": 2600.0}
CORTEX = {
    "cortex-m7 (double)": ["-mthumb", "-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard"],
    "cortex-m4f (float)": ["-mthumb", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
                           "-Wdouble-promotion"],
}
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]


def build_step_harness(folder: Path, out: Path, flags: list[str] = OPTIMISATION) -> Path:
    """The harness linked with the folder's controller and the dynamics core it calls."""
    name = "wam7"
    executable = out / f"bench_controller{'_baseline' if flags is BASELINE else ''}"
    _run(["cc", "-std=c99", *flags, f"-I{folder}", str(HARNESS_C), str(folder / f"{name}_controller.c"),
          str(folder / f"{name}_dynamics.c"), "-o", str(executable), "-lm"])
    return executable


def c_step(executable: Path, batches: int, calls: int) -> float:
    """Median over `batches` of the ns per step of `calls` steps."""
    lines = _run([str(executable), str(batches), str(calls)]).stdout.split()
    return statistics.median(float(line) for line in lines)


def c_step_instructions(executable: Path, calls: int, scratch: Path) -> tuple[float, float]:
    """Instructions per step inside the measured loop (callgrind), and those of them in the
    dynamics (NAME_inverse_dynamics and the sincos it calls)."""
    out = scratch / f"callgrind.{executable.name}"
    result = _run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=run_steps",
                   f"--callgrind-out-file={out}", str(executable), "1", str(calls)])
    match = re.search(r"Collected\s*:\s*(\d+)", result.stderr)
    if not match:
        raise RuntimeError(f"no callgrind summary in:\n{result.stderr[-2000:]}")
    per_function = _run(["callgrind_annotate", "--inclusive=yes", str(out)]).stdout
    dynamics = re.search(r"^\s*([\d,]+)\s.*wam7_inverse_dynamics", per_function, re.MULTILINE)
    return int(match.group(1)) / calls, (int(dynamics.group(1).replace(",", "")) / calls if dynamics else float("nan"))


def python_step(batches: int, calls: int) -> float:
    """Median ns per step of the Python reference controller (RC on every joint) + linearisation."""
    from wamrc.control.computed_torque import ComputedTorque
    from wamrc.control.gains import THESIS_GAINS
    from wamrc.control.linearization import FeedbackLinearization, description_parameters, load_dynamics
    from wamrc.control.repetitive import JointSwitch, RepetitiveController

    robot = load("wam7")
    linearization = FeedbackLinearization(load_dynamics(robot), description_parameters(robot, "D0"))
    controller = JointSwitch(RepetitiveController(THESIS_GAINS, robot.ndof), ComputedTorque(),
                             np.ones(robot.ndof, dtype=bool))
    states = np.random.default_rng(1).uniform(-0.5, 0.5, (1024, 5, robot.ndof))
    per_call = []
    for _ in range(batches):
        started = time.perf_counter()
        for k in range(calls):
            q, qd, r, rd, rdd = states[k % len(states)]
            linearization.torque(q, qd, controller.step(r, rd, rdd, q, qd))
        per_call.append((time.perf_counter() - started) / calls * 1e9)
    return statistics.median(per_call)


def footprint(folder: Path, target: str, scratch: Path) -> tuple[dict[str, int], dict[str, int]]:
    """(text bytes per source, by its name without the NAME_ prefix: dynamics, regressor, ...,
    controller; stack bytes per function) of the folder's C for a Cortex-M target."""
    manifest = json.loads((folder / "manifest.json").read_text())
    name = manifest["name"]
    text, stack = {}, {}
    for file in [*manifest["sources"], f"{name}_controller.c"]:
        obj = scratch / Path(file).with_suffix(".o").name
        _run(["arm-none-eabi-gcc", *STRICT, "-O2", "-ffp-contract=off", "-fstack-usage", *CORTEX[target],
              f"-I{folder}", "-c", str(folder / file), "-o", str(obj)])
        size = _run(["arm-none-eabi-size", str(obj)]).stdout.splitlines()[1].split()
        text[Path(file).stem.removeprefix(f"{name}_")] = int(size[0])
        for line in obj.with_suffix(".su").read_text().splitlines():
            function, count = line.split("\t")[0].split(":")[-1], int(line.split("\t")[1])
            stack[function] = count
    return text, stack


def float_error(double_folder: Path, float_folder: Path, count: int = 10_000, seed: int = 3) -> float:
    """max |tau_f - tau_d| / max |tau_d| of NAME_inverse_dynamics over `count` random states (q
    uniform within the joint limits, qd and qdd in [-pi, pi]), the double build evaluated at the
    float-rounded inputs, so only the arithmetic differs."""
    import ctypes

    from gen.cache import cache_dir
    from wamrc.dynamics.compiled import CompiledDynamics, build_library

    robot = load("wam7")
    name = float_folder.name
    library = ctypes.CDLL(str(build_library(float_folder / f"{name}_dynamics.c", cache_dir("compiled"),
                                            ("-O2", "-ffp-contract=off", "-Wconversion", "-Wdouble-promotion"),
                                            search=("-I", str(float_folder)),
                                            inputs=((float_folder / f"{name}_dynamics.h").read_bytes(),))))
    function = getattr(library, f"{name}_inverse_dynamics")
    floats = ctypes.POINTER(ctypes.c_float)
    function.argtypes, function.restype = [floats] * 4, None
    double = CompiledDynamics.load(double_folder)
    rng = np.random.default_rng(seed)
    low, high = (np.array([link.limits[k] for link in robot.links]) for k in (0, 1))
    inputs = np.zeros((3, count, robot.ndof), dtype=np.float32)
    taus = np.zeros((count, robot.ndof), dtype=np.float32)
    for k in range(count):
        inputs[0, k] = rng.uniform(low, high)
        inputs[1:, k] = rng.uniform(-np.pi, np.pi, (2, robot.ndof))
        function(*(x[k].ctypes.data_as(floats) for x in inputs), taus[k].ctypes.data_as(floats))
    expected = double.inverse_dynamics(*inputs.astype(float))  # one batched call
    return float(np.abs(taus - expected).max() / np.abs(expected).max())


def parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen.bench_controller`."""
    result = argparse.ArgumentParser(prog="python -m gen.bench_controller", description=__doc__.split("\n\n")[0])
    result.add_argument("--folder", type=Path, default=REPOSITORY / "generated" / "wam7",
                        help="generated folder of wam7 to time (default %(default)s)")
    result.add_argument("--float-folder", type=Path, default=None,
                        help="a `--precision float` build of wam7 for the Cortex-M4F footprint")
    result.add_argument("--batches", type=int, default=51, help="timed batches, median taken (default %(default)s)")
    result.add_argument("--calls", type=int, default=20_000, help="steps per C batch (default %(default)s)")
    result.add_argument("--python-calls", type=int, default=2_000, help="steps per Python batch (default %(default)s)")
    result.add_argument("--valgrind-calls", type=int, default=10_000, help="steps under callgrind (default %(default)s)")
    result.add_argument("--skip-valgrind", action="store_true", help="no instruction counts")
    result.add_argument("--skip-cortex", action="store_true", help="no Cortex-M footprint")
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    args = parser().parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-controller-") as scratch:
        scratch_dir = Path(scratch)
        executable = build_step_harness(args.folder, scratch_dir)
        ns = c_step(executable, args.batches, args.calls)
        counts = {}
        if not args.skip_valgrind:
            for name, flags in (("", OPTIMISATION), ("baseline", BASELINE)):
                program = executable if flags is OPTIMISATION else build_step_harness(args.folder, scratch_dir, flags)
                counts[name] = c_step_instructions(program, args.valgrind_calls, scratch_dir)
        instructions, dynamics = counts.get("", (float("nan"), float("nan")))
        python_ns = python_step(max(5, args.batches // 5), args.python_calls)
        print(f"wam7 controller step (clock + supervisor + law + inverse dynamics + status, every default check on, "
              f"double, {' '.join(OPTIMISATION)}):")
        print(f"  C:      {ns:8.1f} ns median (target <= {STEP_TARGETS['ns']:.0f}), "
              f"{instructions:.0f} instructions (target <= {STEP_TARGETS['instructions']:.0f}; "
              f"{dynamics:.0f} of them the dynamics)")
        if "baseline" in counts:
            baseline, baseline_dynamics = counts["baseline"]
            print(f"  C, {' '.join(BASELINE)} (x86-64 baseline ISA): {baseline:.0f} instructions "
                  f"({baseline_dynamics:.0f} of them the dynamics)")
        print(f"  Python: {python_ns:8.1f} ns median (wamrc.control reference + compiled linearisation), "
              f"{python_ns / ns:.0f}x the C step")
        if args.float_folder is not None:
            print(f"float build: max |tau_f - tau_d| = {float_error(args.folder, args.float_folder):.2e} max |tau_d| "
                  "over 10^4 random states within the joint limits (target <= 1e-4)")
        if not args.skip_cortex:
            targets = [("cortex-m7 (double)", args.folder)]
            if args.float_folder is not None:
                targets.append(("cortex-m4f (float)", args.float_folder))
            for target, folder in targets:
                text, stack = footprint(folder, target, scratch_dir)
                terms = ", ".join(f"{unit} {size}" for unit, size in text.items() if unit not in ("dynamics", "controller"))
                print(f"{target}, arm-none-eabi-gcc -O2: text {text['dynamics']} B dynamics core + "
                      f"{text['controller']} B controller (model terms: {terms} B); stack per function [B]: "
                      + ", ".join(f"{function} {count}" for function, count in sorted(stack.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
