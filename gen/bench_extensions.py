"""`python -m gen.bench_extensions`: the forward dynamics, the derivatives and the kinematics
against Pinocchio, in C and from Python, and what they cost to generate and compile.

C (`run_c_table`): the generated folder's C and Pinocchio's C++ (gen/bench_pinocchio_extensions.cpp:
aba, computeMinverse, computeRNEADerivatives, computeABADerivatives, forwardKinematics +
updateFramePlacement + computeFrameJacobian, computeFrameJacobian alone, forwardKinematics at
qdd = 0 + getFrameClassicalAcceleration) linked into one binary (gen/bench_extensions_harness.c)
that calls either side through the same function-pointer loop over pre-generated random states:
wall ns per call (best of a few runs) and, under `valgrind --tool=callgrind`, instructions per
call of the measured loop. Built with -O3 -march=x86-64-v3 (valgrind cannot run AVX-512);
Pinocchio's object is compiled once and cached in bench/ of the per-user cache (gen.cache). The
Pinocchio model is the one of gen.bench (the Panda's URDF without its hand), with the robot
file's tool as its last frame. Before timing, the binary checks that both sides agree.

From Python (`run_python_table`): our compiled API (wamrc.dynamics.compiled) called the natural
way (a new array or tuple returned, every argument checked) against Pinocchio's Python binding
on the same model, one call at a time, and our batched call in states per second.

Scale (`run_scale_table`): a random 24-DOF chain (gen.random_robots, standard DH with prismatic
joints): the time to build and emit the new functions (gen.model EXTENSIONS: their SX graphs,
CSE, C and .casadi), and gcc -O2 on each translation unit of its folder, CPU and wall time.

Timings are reported, never asserted; the machine is shared, so instruction counts are the
stable figure.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import time
import timeit
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gen.bench_build import build_directory
from gen.cache import CacheError
from gen.emit import write_generated
from gen.emit.c_code import MAX_STATEMENTS, c_function, describe_operations, summary
from gen.model import EXTENSIONS, SymbolicModel, build_model
from gen.opcount import count_operations
from gen.robot import Robot, load

HERE = Path(__file__).resolve().parent
HARNESS_C = HERE / "bench_extensions_harness.c"
PINOCCHIO_CPP = HERE / "bench_pinocchio_extensions.cpp"
OPTIMISATION = ["-O3", "-march=x86-64-v3", "-DNDEBUG"]
PINOCCHIO_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                     "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
AGREEMENT = 1e-10
C_QUANTITIES = ("forward_dynamics", "mass_matrix_inverse", "inverse_dynamics_derivatives",
                "forward_dynamics_derivatives", "tool_jacobian", "frame_jacobian", "tool_jacobian_dot_qd")
"""bench_extensions_harness.c's kernels; frame_jacobian: our tool_jacobian against
Pinocchio's computeFrameJacobian alone."""
C_TARGETS = {"forward_dynamics": 0.3, "inverse_dynamics_derivatives": 0.3, "forward_dynamics_derivatives": 0.3,
             "tool_jacobian": 0.5}
"""Ours / Pinocchio, of time and of instructions (issue 25)."""
PINOCCHIO_NAMES = {
    "forward_dynamics": "aba", "mass_matrix_inverse": "computeMinverse",
    "inverse_dynamics_derivatives": "computeRNEADerivatives", "forward_dynamics_derivatives": "computeABADerivatives",
    "tool_jacobian": "FK + frame placement + computeFrameJacobian", "frame_jacobian": "computeFrameJacobian alone",
    "tool_jacobian_dot_qd": "FK(q, qd, 0) + classical acceleration"}
PYTHON_CALLS = {
    "forward_dynamics": ("dynamics.forward_dynamics(q, qd, x)", "pin.aba(model, data, q, qd, x)"),
    "mass_matrix_inverse": ("dynamics.mass_matrix_inverse(q)", "pin.computeMinverse(model, data, q)"),
    "inverse_dynamics_derivatives": ("dynamics.inverse_dynamics_derivatives(q, qd, x)",
                                     "pin.computeRNEADerivatives(model, data, q, qd, x)"),
    "forward_dynamics_derivatives": ("dynamics.forward_dynamics_derivatives(q, qd, x)",
                                     "pin.computeABADerivatives(model, data, q, qd, x)"),
    "tool_jacobian": ("dynamics.tool_jacobian(q)",
                      "pin.forwardKinematics(model, data, q); pin.updateFramePlacement(model, data, tool); "
                      "pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)"),
    "tool_jacobian_dot_qd": ("dynamics.tool_jacobian_dot_qd(q, qd)",
                             "pin.forwardKinematics(model, data, q, qd, zero); "
                             "pin.getFrameClassicalAcceleration(model, data, tool, pin.LOCAL_WORLD_ALIGNED)"),
}
PYTHON_SINGLE_TARGET = 0.5
PYTHON_BATCHED_TARGET = 1.0  # million states per second, the derivatives
SCALE_TARGETS = (30.0, 60.0)  # s: generating the new functions of the 24-DOF chain, compiling each unit


def _run(command: list, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, command))} failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result


def pinocchio_object(build_dir: Path) -> Path:
    """gen/bench_pinocchio_extensions.cpp compiled once; cached by a hash of source, flags,
    compiler and Pinocchio version."""
    import pinocchio

    from gen.bench_models import PREFIX

    flags = ["-std=c++17", *OPTIMISATION, *PINOCCHIO_DEFINES, "-Wno-deprecated-declarations",
             f"-I{PREFIX / 'include'}", f"-I{PREFIX / 'include' / 'eigen3'}"]
    compiler = _run(["c++", "--version"]).stdout
    key = hashlib.sha256("\0".join([PINOCCHIO_CPP.read_text(), *flags, compiler, pinocchio.__version__]).encode())
    target = build_dir / f"pinocchio-extensions-{key.hexdigest()[:16]}.o"
    if not target.exists():
        print(f"compiling Pinocchio's side (cached afterwards as {target.name}; takes minutes)...", flush=True)
        handle, partial = tempfile.mkstemp(prefix=f".{target.name}.", dir=build_dir)
        os.close(handle)
        try:
            _run(["c++", *flags, "-c", PINOCCHIO_CPP, "-o", partial])
            os.replace(partial, target)
        finally:
            if os.path.exists(partial):
                os.remove(partial)
    return target


def pinocchio_model_with_tool(robot: Robot):
    """gen.bench_models' Pinocchio model of `robot` (from its URDF for a modified-DH robot, whose
    URDF joint frames are the DH frames, like the Panda's; from the robot file otherwise) and its
    source, with a last frame "tool": the robot file's tool transform on the last DH frame (the
    last joint's frame for modified DH; times the last row's constant part for standard DH)."""
    import pinocchio as pin

    from gen.bench_models import model_from_robot, pinocchio_model
    from gen.geometry import constant_transform

    if robot.convention == "modified":  # the URDF's joint frames (the Panda's) are the DH frames
        model, source = pinocchio_model(robot)
    else:
        model, source = model_from_robot(robot), f"robot file {robot.source.name}"
    rotation = np.array(robot.tool.rotation())
    tool = np.eye(4)
    tool[:3, :3], tool[:3, 3] = rotation, robot.tool.xyz
    last = constant_transform(robot.links[-1], robot.convention) if robot.convention == "standard" else np.eye(4)
    model.addFrame(pin.Frame("tool", robot.ndof, 0, pin.SE3(last @ tool), pin.FrameType.OP_FRAME))
    return model, source


@dataclass(frozen=True)
class Harness:
    """The linked benchmark binary and what it reads."""

    name: str
    executable: Path
    model_text: Path
    states: Path


def build_harness(model: SymbolicModel, scratch: Path, pin_object: Path, states: int,
                  max_statements: int | None = MAX_STATEMENTS) -> Harness:
    """The model's C (gen.emit, C functions of at most max_statements statements; None: one per
    quantity) compiled with the harness and Pinocchio's object into one binary."""
    robot, name = model.robot, model.name
    folder = scratch / name
    generated = folder / "generated"
    generated.mkdir(parents=True)
    write_generated(model, generated, max_statements=max_statements)
    reference, _ = pinocchio_model_with_tool(robot)
    model_text, states_path = folder / "pinocchio_model.txt", folder / "states.bin"
    reference.saveToText(str(model_text))
    values = np.random.default_rng(sum(map(ord, name))).uniform(-np.pi, np.pi, (states, 3 * robot.ndof))
    states_path.write_bytes(struct.pack("<ii", states, robot.ndof) + values.astype("<f8").tobytes())
    objects = []
    for file in json.loads((generated / "manifest.json").read_text())["sources"]:
        objects.append(folder / Path(file).with_suffix(".o").name)
        _run(["cc", "-std=c99", *OPTIMISATION, "-c", generated / file, "-o", objects[-1]])
    harness = folder / "harness.o"
    _run(["cc", "-std=c99", *OPTIMISATION, f"-DROBOT={name}", f'-DROBOT_HEADER="{name}_dynamics.h"',
          f"-DROBOT_NDOF_VALUE={robot.ndof}", f"-I{generated}", "-c", HARNESS_C, "-o", harness])
    from gen.bench_models import PREFIX

    executable = folder / "bench"
    _run(["c++", pin_object, *objects, harness, "-o", executable, "-lm", f"-L{PREFIX / 'lib'}",
          f"-Wl,-rpath,{PREFIX / 'lib'}", "-lboost_serialization"])
    return Harness(name, executable, model_text, states_path)


def check(harness: Harness) -> dict[str, float]:
    """Max relative difference ours vs Pinocchio per quantity, over all the harness' states."""
    output = _run([harness.executable, "check", harness.model_text, harness.states]).stdout
    return {name: float(value) for name, value in (line.split() for line in output.splitlines())}


def wall_time(harness: Harness, side: str, quantity: str, calls: int) -> float:
    """Wall ns per call of one side over `calls` calls."""
    return float(_run([harness.executable, "time", side, quantity, harness.model_text, harness.states,
                       calls]).stdout.split()[0])


def instructions(harness: Harness, side: str, quantity: str, calls: int, scratch: Path) -> float:
    """Instructions per call executed inside the measured loop, under callgrind (the warm-up's
    min(states, calls) calls run the same loop and are counted too)."""
    result = _run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=run_kernel*",
                   f"--callgrind-out-file={scratch / f'callgrind.{harness.name}.{side}.{quantity}'}",
                   harness.executable, "time", side, quantity, harness.model_text, harness.states, calls])
    match = re.search(r"Collected\s*:\s*(\d+)", result.stderr)
    if not match:
        raise RuntimeError(f"no callgrind summary in:\n{result.stderr[-2000:]}")
    count = struct.unpack("<i", harness.states.read_bytes()[:4])[0]
    return int(match.group(1)) / (calls + min(calls, count))


def run_c_table(args: argparse.Namespace) -> list[dict]:
    """Print the C table (ours vs Pinocchio per robot and function) and return its rows."""
    build_dir = build_directory(args.build_dir)
    pin_object = pinocchio_object(build_dir)
    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-extensions-") as scratch:
        for name in args.robots:
            harness = build_harness(build_model(load(name)), Path(scratch), pin_object, args.states,
                                    args.max_statements or None)
            agreement = check(harness)
            print(f"{name}: max relative difference to Pinocchio "
                  + ", ".join(f"{q} {d:.1e}" for q, d in agreement.items()), flush=True)
            if not all(d <= AGREEMENT for d in agreement.values()):
                raise RuntimeError(f"{name}: ours and Pinocchio differ by more than {AGREEMENT}; not timing")
            for quantity in C_QUANTITIES:
                best = {side: min(wall_time(harness, side, quantity, args.calls) for _ in range(args.repeats))
                        for side in ("ours", "pinocchio")}
                counts = {} if args.skip_valgrind else {
                    side: instructions(harness, side, quantity, args.valgrind_calls, Path(scratch))
                    for side in ("ours", "pinocchio")}
                rows.append({"robot": name, "quantity": quantity, "ns": best, "instructions": counts})
    print_c_table(rows, args)
    return rows


def print_c_table(rows: list[dict], args: argparse.Namespace) -> None:
    """The C table: per function our and Pinocchio's ns and callgrind instructions per call, their
    ratios and the target's verdict (the larger of the two ratios)."""
    nan = float("nan")
    print(f"\n{'robot':6} {'function':29} {'ours ns':>8} {'Pin. ns':>8} {'ratio':>6} {'ours instr':>10} "
          f"{'Pin. instr':>10} {'ratio':>6}  Pinocchio")
    for row in rows:
        ns, counts, quantity = row["ns"], row["instructions"], row["quantity"]
        ratio = ns["ours"] / ns["pinocchio"]
        instruction_ratio = counts["ours"] / counts["pinocchio"] if counts else nan
        target = C_TARGETS.get(quantity)
        verdict = "" if target is None else f"  target <= {target}: " + (
            "met" if max(ratio, instruction_ratio if counts else 0.0) <= target else "NOT met")
        print(f"{row['robot']:6} {quantity:29} {ns['ours']:8.1f} {ns['pinocchio']:8.1f} {ratio:6.2f} "
              f"{counts.get('ours', nan):10.0f} {counts.get('pinocchio', nan):10.0f} {instruction_ratio:6.2f}  "
              f"{PINOCCHIO_NAMES[quantity]}{verdict}")
    print(f"\nwall: best of {args.repeats} runs of {args.calls} calls over {args.states} random states; instructions: "
          f"callgrind, {args.valgrind_calls} calls; ratio = ours / Pinocchio; -O3 -march=x86-64-v3; C functions of at "
          f"most {args.max_statements or 'any number of'} statements; load average {os.getloadavg()[0]:.1f}; "
          f"frame_jacobian is our tool_jacobian (pose and Jacobian) against computeFrameJacobian alone")


def run_python_table(args: argparse.Namespace) -> list[dict]:
    """Print the from-Python table (our compiled API vs Pinocchio's binding) and return its rows."""
    import pinocchio as pin

    from gen.emit import emit
    from wamrc.dynamics.compiled import CompiledDynamics

    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-extensions-python-") as scratch:
        for name in args.robots:
            robot = load(name)
            dynamics = CompiledDynamics.load(emit(build_model(robot), Path(scratch)))
            model, _ = pinocchio_model_with_tool(robot)
            rng = np.random.default_rng(sum(map(ord, name)))
            states = {key: rng.uniform(-np.pi, np.pi, (args.python_states, robot.ndof)) for key in ("q", "qd", "x")}
            namespace = {"dynamics": dynamics, "pin": pin, "model": model, "data": model.createData(),
                         "tool": model.nframes - 1, "zero": np.zeros(robot.ndof),
                         **{key: value[0].copy() for key, value in states.items()},
                         **{key.upper(): value for key, value in states.items()}}
            for quantity, (ours, theirs) in PYTHON_CALLS.items():
                seconds = {side: min(timeit.repeat(statement, number=args.python_calls, repeat=args.python_repeats,
                                                   globals=namespace)) / args.python_calls
                           for side, statement in (("ours", ours), ("pinocchio", theirs))}
                batched = re.sub(r"\((.*)\)", lambda call: f"({call.group(1).upper()}, threads={args.threads})",
                                 ours)  # (Q, QD, X, threads=N)
                wall = min(timeit.repeat(batched, number=1, repeat=args.python_repeats, globals=namespace))
                cpu = min(timeit.repeat(batched, number=1, repeat=args.python_repeats, globals=namespace,
                                        timer=time.process_time))
                rows.append({"robot": name, "quantity": quantity, "ours": seconds["ours"] * 1e9,
                             "pinocchio": seconds["pinocchio"] * 1e9,
                             "mstates": args.python_states / wall / 1e6, "mstates_cpu": args.python_states / cpu / 1e6})
    print(f"\n{'robot':6} {'function':29} {'ours ns':>8} {'Pin. ns':>8} {'ratio':>6} {'batched Mstates/s':>17} "
          f"{'(CPU time)':>10}")
    for row in rows:
        ratio = row["ours"] / row["pinocchio"]
        derivative = row["quantity"].endswith("derivatives")
        verdict = f"  single <= {PYTHON_SINGLE_TARGET}: " + ("met" if ratio <= PYTHON_SINGLE_TARGET else "NOT met")
        if derivative:
            verdict += f"; batched >= {PYTHON_BATCHED_TARGET:g} M/s: " + (
                "met" if row["mstates"] >= PYTHON_BATCHED_TARGET else "NOT met")
        print(f"{row['robot']:6} {row['quantity']:29} {row['ours']:8.0f} {row['pinocchio']:8.0f} {ratio:6.2f} "
              f"{row['mstates']:17.2f} {row['mstates_cpu']:10.2f}{verdict}")
    print(f"\nsingle calls: best of {args.python_repeats} runs of {args.python_calls} calls (ours: a new array or "
          f"tuple returned, arguments checked; Pinocchio: its binding on the same model, {PYTHON_CALLS['tool_jacobian'][1]!r} "
          f"for the Jacobian); batched: one call on {args.python_states} random states, {args.threads} thread(s), best of "
          f"{args.python_repeats}, states per wall second (the target's) and per CPU second of this process; "
          f"load average {os.getloadavg()[0]:.1f}")
    return rows


def run_scale_table(args: argparse.Namespace) -> None:
    """Print what the new functions of a random N-DOF chain cost to generate, and what each
    translation unit of its folder costs gcc -O2."""
    from gen.bench import measure_compilation
    from gen.random_robots import write_random_robot

    with tempfile.TemporaryDirectory(prefix="gen-bench-extensions-scale-") as scratch:
        folder = Path(scratch)
        robot = load(write_random_robot(folder, seed=args.scale_seed, convention="standard", ndof=args.scale_ndof))
        started = time.process_time()
        model = build_model(robot)
        built = time.process_time() - started
        print(f"\n{robot.name} ({robot.ndof} DOF, {sum(not link.revolute for link in robot.links)} prismatic): "
              f"build_model {built:.1f} s CPU (every function)", flush=True)
        print(f"{'function':29} {'mul/add':>15} {'emit C s':>9}")
        emit_total = 0.0
        for quantity in (q for q in EXTENSIONS if q in model.functions):
            function = model.functions[quantity]
            started = time.process_time()
            c_function(model.name, f"{model.name}_{quantity}", function, summary(quantity, False, False),
                       describe_operations(count_operations(function)), 1000)
            seconds = time.process_time() - started
            emit_total += seconds
            counts = count_operations(function)
            print(f"{quantity:29} {counts['mul']:>7}/{counts['add']:<7} {seconds:9.1f}", flush=True)
        build_extensions = _extension_build_seconds(robot)
        generation = build_extensions + emit_total
        print(f"the new functions: SX graphs, CSE and Functions {build_extensions:.1f} s CPU, their C {emit_total:.1f} s "
              f"CPU; {generation:.1f} s in all (target <= {SCALE_TARGETS[0]:.0f} s: "
              f"{'met' if generation <= SCALE_TARGETS[0] else 'NOT met'})", flush=True)
        generated = folder / "generated"
        generated.mkdir()
        write_generated(model, generated)
        print(f"\n{'translation unit':34} {'C bytes':>9} {'gcc -O2 s':>9} {'CPU s':>6} {'peak MB':>7}")
        worst = 0.0
        for file in json.loads((generated / "manifest.json").read_text())["sources"]:
            compilation = measure_compilation(["cc", "-std=c99", "-O2", "-c", str(generated / file), "-o",
                                               str(folder / Path(file).with_suffix(".o").name)])
            worst = max(worst, compilation.cpu_seconds)
            print(f"{file:34} {(generated / file).stat().st_size:>9} {compilation.seconds:9.1f} "
                  f"{compilation.cpu_seconds:6.1f} {compilation.peak_bytes / 2**20:7.0f}", flush=True)
        print(f"largest CPU time of a unit {worst:.1f} s (target <= {SCALE_TARGETS[1]:.0f} s: "
              f"{'met' if worst <= SCALE_TARGETS[1] else 'NOT met'}); wall times depend on the load (uptime: "
              f"{os.getloadavg()[0]:.1f})")


def _extension_build_seconds(robot: Robot) -> float:
    """CPU seconds of building the new functions alone: build_model minus build_model without
    them (extensions=False)."""
    seconds = []
    for extensions in (True, False):
        started = time.process_time()
        build_model(robot, extensions=extensions)
        seconds.append(time.process_time() - started)
    return max(seconds[0] - seconds[1], 0.0)


def parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen.bench_extensions`."""
    result = argparse.ArgumentParser(
        prog="python -m gen.bench_extensions",
        description="Time the generated forward dynamics, derivatives and kinematics against Pinocchio in C "
                    "(ns and callgrind instructions per call, one binary) and from Python, and measure generating "
                    "and compiling them for a random 24-DOF chain.")
    result.add_argument("--robots", nargs="+", default=["panda"], metavar="NAME|FILE")
    result.add_argument("--calls", type=int, default=200_000, help="calls per wall-time run (default %(default)s)")
    result.add_argument("--repeats", type=int, default=3, help="wall-time runs, best taken (default %(default)s)")
    result.add_argument("--states", type=int, default=1000, help="random states (default %(default)s)")
    result.add_argument("--valgrind-calls", type=int, default=5000, help="calls under callgrind (default %(default)s)")
    result.add_argument("--build-dir", help="cache of Pinocchio's compiled side (default: bench/ of the per-user cache)")
    result.add_argument("--skip-valgrind", action="store_true", help="no instruction counts")
    result.add_argument("--max-statements", type=int, default=MAX_STATEMENTS, metavar="K",
                        help="C table: C functions of at most K statements; 0: one C function per quantity "
                             "(default %(default)s)")
    result.add_argument("--skip-c", action="store_true", help="no C table")
    result.add_argument("--skip-python", action="store_true", help="no from-Python table")
    result.add_argument("--skip-scale", action="store_true", help="no generation and compilation table")
    result.add_argument("--python-calls", type=int, default=20_000, help="single calls per run (default %(default)s)")
    result.add_argument("--python-repeats", type=int, default=5, help="from-Python runs, best taken (default %(default)s)")
    result.add_argument("--python-states", type=int, default=20_000, help="states of a batched call (default %(default)s)")
    result.add_argument("--threads", type=int, default=1, help="threads of a batched call (default %(default)s)")
    result.add_argument("--scale-ndof", type=int, default=24, help="DOF of the random chain (default %(default)s)")
    result.add_argument("--scale-seed", type=int, default=24, help="seed of the random chain (default %(default)s)")
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    args = parser().parse_args(argv)
    try:
        if not args.skip_c:
            run_c_table(args)
        if not args.skip_python:
            run_python_table(args)
    except CacheError as error:
        print(f"python -m gen.bench_extensions: {error}", file=sys.stderr)
        return 2
    if not args.skip_scale:
        run_scale_table(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
