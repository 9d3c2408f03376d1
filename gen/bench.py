"""`python -m gen.bench`: the generated C against Pinocchio's C++, the compiled Python API
against Pinocchio's Python binding (gen.bench_python), and the generator's speed.

Run time: for each robot (--robots, and the random chains of --random-ndof), the generated C
(gen.emit), Pinocchio's library — rnea, crba, nonLinearEffects (bias; on a copy of the model
with zero gravity it is V = C(q, qd) qd), computeGeneralizedGravity, computeCoriolisMatrix,
computeJointTorqueRegressor (gen/bench_pinocchio.cpp) — and Pinocchio's generated code of the
same algorithms (the peer, gen.bench_peer) are linked into one C harness (gen/bench_harness.c)
and called through the same function-pointer loop over pre-generated random states: wall and
CPU ns/call (best of a few runs of >= 1e6 calls) and, under `valgrind --tool=callgrind`,
instructions per call of the measured loop. Everything is built with -O3 -march=x86-64-v3
(valgrind cannot run AVX-512) in a temporary folder, except Pinocchio's object file and the
peer's generator: they take minutes to compile and are cached in bench/ of the per-user cache
(gen.cache; or --build-dir) under a hash of their source, flags, compiler and versions.
Before timing, the harness checks that every side computes Pinocchio's numbers.

Large chains: M and tau of random 48-DOF chains (--large-ndof) against Pinocchio's library, in
CPU time (the straight-line code's cost outside the instruction count: instruction-cache misses).

Generation time: `python -m gen wam7` in a fresh interpreter (cold), and synthetic N-DOF chains
(gen.bench_models.synthetic_robot_file) for N = 3..12, all written to a temporary folder.

Scale: synthetic chains of 12, 24, 48 and 96 DOF: generation time, size of the C, gcc -O2
compile time and peak memory of each translation unit (gen.emit.units; the cost gen.emit.split
keeps linear in the size of the code), their serial total and the wall time of compiling them
two at a time (`make -j2`), and ns per call of those -O2 objects.

Timings are reported, never asserted (the tests check op counts and correctness instead).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import resource
import struct
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gen.bench_build import (OPTIMISATION, build_directory, cached_build, pinocchio_flags, pinocchio_prefix,
                             run as _run)
from gen.bench_python import run_python_table, shipped_robots
from gen.cache import CacheError
from gen.drives import drive_kinds
from gen.emit import write_generated
from gen.emit.c_code import MAX_STATEMENTS
from gen.emit.units import MAX_UNIT_STATEMENTS
from gen.model import SymbolicModel, build_model
from gen.opcount import count_operations
from gen.robot import Robot, load

HERE = Path(__file__).resolve().parent
HARNESS_C = HERE / "bench_harness.c"
PINOCCHIO_CPP = HERE / "bench_pinocchio.cpp"
QUANTITIES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "bias", "coriolis_matrix", "regressor",
              "base_regressor")  # bench_harness.c's order
THESIS_QUANTITIES = QUANTITIES[:5]  # the trace derivation's
TARGET_RATIO = 0.5
TARGET_RATIOS = {"coriolis_matrix": 0.25, "regressor": 0.3}  # of time and of instructions
AGREEMENT = 1e-10  # max relative difference of ours to Pinocchio before timing
GENERATION_TARGETS = {"wam7": 10.0, 12: 60.0}


def pinocchio_object(build_dir: Path) -> Path:
    """Pinocchio's side compiled once; cached by a hash of source, flags, compiler, version."""
    import pinocchio

    return cached_build("pinocchio", PINOCCHIO_CPP, pinocchio_flags(OPTIMISATION), build_dir, [pinocchio.__version__])


@dataclass(frozen=True)
class Harness:
    """A linked benchmark executable, with the Pinocchio model, random states and parameters
    (ours and the base parameters, for checking the regressors) it reads."""

    robot: Robot
    executable: Path
    model_text: Path
    states: Path
    model_source: str
    parameters: Path
    peer: dict[str, dict[str, int]] | None = None
    """With Pinocchio's generated code linked in (side "peer", gen.bench_peer): its operation counts."""


def write_states(path: Path, ndof: int, count: int, seed: int) -> None:
    """count random (q, qd, qdd), uniform in [-pi, pi]^3N, as the harness reads them."""
    values = np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, 3 * ndof))
    path.write_bytes(struct.pack("<ii", count, ndof) + values.astype("<f8").tobytes())


def build_harness(model: SymbolicModel, scratch: Path, pin_object: Path | None, states: int,
                  peer_generator: Path | None = None) -> Harness:
    """Generate the model's C with gen.emit into scratch/NAME, and link it with the harness (and
    Pinocchio, and with `peer_generator` Pinocchio's generated code, gen.bench_peer) there."""
    folder = scratch / model.name
    generated = folder / "generated"
    generated.mkdir(parents=True)
    write_generated(model, generated)
    harness, _ = link_harness(model, generated, pin_object, states, OPTIMISATION, peer_generator)
    return harness


def link_harness(model: SymbolicModel, generated: Path, pin_object: Path | None, states: int,
                 dynamics_flags: list[str], peer_generator: Path | None = None) -> tuple[Harness, dict[str, "Compilation"]]:
    """Compile each of generated's dynamics sources (its manifest's `sources`) with
    dynamics_flags (each compilation measured) and link them with the harness (and Pinocchio,
    with the rotor inertias as its armature for a drive model, and Pinocchio's generated code of
    the same model if `peer_generator`) in generated's parent folder."""
    robot, name = model.robot, model.name
    folder = generated.parent
    model_text, source = folder / "pinocchio_model.txt", "none"
    peer_objects, peer_counts = [], None
    if pin_object is not None:
        from gen.bench_models import pinocchio_model

        reference, source = pinocchio_model(robot)
        if model.drives:
            reference.armature = np.array([link.rotor_inertia or 0.0 for link in robot.links])
        reference.saveToText(str(model_text))
        if peer_generator is not None:
            from gen.bench_peer import peer_object

            compiled, peer_counts = peer_object(peer_generator, model_text, folder)
            peer_objects.append(str(compiled))
    states_path, parameters_path = folder / "states.bin", folder / "parameters.bin"
    write_states(states_path, robot.ndof, states, seed=sum(map(ord, robot.name)))
    base = model.base
    pi = np.array(model.parameter_values)
    parameters_path.write_bytes(np.concatenate([pi, base.values(pi) if base else []]).astype("<f8").tobytes())
    defines = [f"-DROBOT={name}", f'-DROBOT_HEADER="{name}_dynamics.h"', f"-DROBOT_NDOF_VALUE={robot.ndof}"]
    if base is not None:
        defines += ["-DWITH_TERMS", f"-DROBOT_NPARAMS_VALUE={pi.size}", f"-DROBOT_NBASE_VALUE={base.count}"]
    commands = unit_commands(generated, dynamics_flags)
    compilations = {file: measure_compilation(command) for file, command in commands.items()}
    harness = folder / "harness.o"
    defines += [] if pin_object else ["-DWITHOUT_PINOCCHIO"]
    defines += ["-DWITH_PEER"] if peer_objects else []
    _run(["cc", "-std=c99", *OPTIMISATION, *defines, f"-I{generated}", "-c", str(HARNESS_C), "-o", str(harness)])
    executable = folder / "bench"
    link = ["c++", *(command[-1] for command in commands.values()), *peer_objects, str(harness), "-o", str(executable),
            "-lm"]
    if pin_object is not None:
        lib = pinocchio_prefix() / "lib"
        link[1:1] = [str(pin_object)]
        link += [f"-L{lib}", f"-Wl,-rpath,{lib}", "-lboost_serialization"]
    _run(link)
    return Harness(robot, executable, model_text, states_path, source, parameters_path, peer_counts), compilations


def unit_commands(generated: Path, flags: list[str]) -> dict[str, list[str]]:
    """The compiler command of each dynamics source of a generated folder (its manifest's
    `sources`), by file name; each command ends with its object file."""
    sources = json.loads((generated / "manifest.json").read_text())["sources"]
    return {file: ["cc", "-std=c99", *flags, "-c", str(generated / file), "-o",
                   str(generated.parent / Path(file).with_suffix(".o").name)] for file in sources}


def parallel_seconds(commands: list[list[str]], jobs: int = 2) -> float:
    """Wall time of running `commands` `jobs` at a time, in the given order (as `make -j2`)."""
    started = time.perf_counter()
    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(_run, commands))
    return time.perf_counter() - started


@dataclass(frozen=True)
class Compilation:
    """Wall time, CPU time (user + system) and peak resident memory (of the largest of its
    processes) of one compiler run."""

    seconds: float
    cpu_seconds: float
    peak_bytes: int


# Runs a command and prints its wall time, its processes' CPU time and their peak RSS (KiB). A
# process forked from this interpreter would start its count at this interpreter's size, so a
# small fresh one runs the compiler and reports on its children only.
_MEASURE = ("import resource, subprocess, sys, time; started = time.perf_counter(); "
            "code = subprocess.run(sys.argv[1:]).returncode; seconds = time.perf_counter() - started; "
            "usage = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(seconds, usage.ru_utime + usage.ru_stime, usage.ru_maxrss); sys.exit(code)")


def measure_compilation(command: list[str]) -> Compilation:
    """Run a compiler command and measure it (the peak memory is cc1's)."""
    seconds, cpu_seconds, kib = _run([sys.executable, "-c", _MEASURE, *command]).stdout.split()[-3:]
    return Compilation(float(seconds), float(cpu_seconds), int(kib) * 1024)


def check_agreement(harness: Harness) -> dict[str, float]:
    """Max relative difference to Pinocchio's library per quantity, over all the harness' states:
    ours (keyed by quantity) and, with the peer, Pinocchio's generated code ("peer.QUANTITY")."""
    output = _run([str(harness.executable), "check", str(harness.model_text), str(harness.states),
                   str(harness.parameters)]).stdout
    return {name: float(value) for name, value in (line.split() for line in output.splitlines())}


@dataclass(frozen=True)
class Timing:
    """Wall-clock and CPU time: ns per call of one side and quantity (this thread's CPU time), or
    seconds of a generator run (its processes' CPU time)."""

    wall: float
    cpu: float


def call_time(harness: Harness, side: str, quantity: str, calls: int) -> Timing:
    """ns per call of one side ("ours", "pinocchio" or "peer") over `calls` calls."""
    output = _run([str(harness.executable), "time", side, quantity, str(harness.model_text),
                   str(harness.states), str(calls)]).stdout
    wall, cpu = output.split()[:2]
    return Timing(float(wall), float(cpu))


def wall_time(harness: Harness, side: str, quantity: str, calls: int) -> float:
    """Wall ns per call of one side over `calls` calls (`call_time`)."""
    return call_time(harness, side, quantity, calls).wall


def instructions_per_call(harness: Harness, side: str, quantity: str, calls: int, scratch: Path) -> float:
    """Instructions executed inside the measured loop under callgrind, per call."""
    out_file = scratch / f"callgrind.{harness.robot.name}.{side}.{quantity}"
    result = _run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=run_kernel*",
                   f"--callgrind-out-file={out_file}", str(harness.executable), "time", side, quantity,
                   str(harness.model_text), str(harness.states), str(calls)])
    match = re.search(r"Collected\s*:\s*(\d+)", result.stderr)
    if not match:
        raise RuntimeError(f"no callgrind summary in:\n{result.stderr[-2000:]}")
    # run_kernel runs twice: the warm-up (min(states, calls) calls) and the measured calls
    warm_up = min(calls, _state_count(harness.states))
    return int(match.group(1)) / (calls + warm_up)


def _state_count(path: Path) -> int:
    return struct.unpack("<i", path.read_bytes()[:4])[0]


def generation_time(robot_argument: str, out_dir: Path) -> Timing:
    """Wall and CPU (user + system) time, in seconds, of `python -m gen ROBOT --out DIR` in a
    fresh interpreter (the CPU time is the figure to compare on a loaded machine)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    _run([sys.executable, "-m", "gen", robot_argument, "--out", str(out_dir)])
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return Timing(wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)


def variants(robot: Robot) -> list[tuple[SymbolicModel, tuple[str, ...]]]:
    """The models of `robot` the run-time table times and the functions it times of each: the
    default (recursive) folder, the thesis' trace derivation (its five quantities) and, if the
    robot file gives drive data, the drive model (M and tau, against Pinocchio with armature);
    without the extensions (forward dynamics, derivatives, kinematics: gen.bench_extensions)."""
    result = [(build_model(robot, extensions=False), QUANTITIES),
              (build_model(robot, derivation="trace"), THESIS_QUANTITIES)]
    if drive_kinds(robot):
        result.append((build_model(robot, drives=True, extensions=False), QUANTITIES[:2]))
    return result


PEER_TARGET = 0.5
"""Instructions per call, ours / Pinocchio's generated code, every function (bias: of nonLinearEffects)."""
PEER_TARGET_ROBOTS = ("panda", "wam7")
LIBRARY_TARGETS = {"panda": 0.2, "random24": 0.3}
"""Instructions per call, ours / Pinocchio's library, every function of the default folder."""
LARGE_TARGET = 0.4
"""CPU time per call of M, ours / Pinocchio's crba, on the large random chains (`run_large_table`)."""


def benchmark_robots(args: argparse.Namespace, scratch: Path) -> list[Robot]:
    """--robots, then the random chains of --random-ndof (written into scratch)."""
    return [load(name) for name in args.robots] + [random_robot(ndof, scratch) for ndof in args.random_ndof]


def random_robot(ndof: int, scratch: Path) -> Robot:
    """The random N-DOF chain of gen.bench_models.random_robot_file, named randomN."""
    from gen.bench_models import random_robot_file

    path = scratch / f"random{ndof}.toml"
    path.write_text(random_robot_file(ndof))
    return load(str(path))


@dataclass(frozen=True)
class Row:
    """One function of one model in the run-time table: ns per call and instructions per call by
    side ("ours", "pinocchio", "peer")."""

    model: str
    quantity: str
    counts: dict[str, int]
    timings: dict[str, Timing]
    instructions: dict[str, float]
    default: bool = True  # the robot's default folder, which the targets are for
    peer_counts: dict[str, int] | None = None  # the peer's operation counts of this function

    def ratio(self, side: str, instructions: bool) -> float:
        """ours / side, of instructions or of wall time (nan without that side)."""
        values = self.instructions if instructions else {k: t.wall for k, t in self.timings.items()}
        return values["ours"] / values[side] if values.get(side) and "ours" in values else float("nan")

    def missed(self) -> list[str]:
        """The targets this row misses (the default folders only)."""
        found: list[str] = []
        if not self.default:
            return found
        robot = self.model
        library = LIBRARY_TARGETS.get(robot)
        if library is not None and not self.ratio("pinocchio", True) <= library and "pinocchio" in self.instructions:
            found.append(f"instr/Pin. > {library}")
        if robot in PEER_TARGET_ROBOTS and "peer" in self.instructions and not self.ratio("peer", True) <= PEER_TARGET:
            found.append(f"instr/peer > {PEER_TARGET}")
        target = TARGET_RATIOS.get(self.quantity, TARGET_RATIO)
        if "pinocchio" in self.timings and not max(self.ratio("pinocchio", False), self.ratio("pinocchio", True)) <= target:
            found.append(f"/Pin. > {target}")
        return found


def time_sides(harness: Harness, quantity: str, sides: list[str], args: argparse.Namespace,
               scratch: Path) -> tuple[dict[str, Timing], dict[str, float]]:
    """Best of --repeats call times per side (wall and CPU each their best), and callgrind's
    instructions per call (none with --skip-valgrind)."""
    best: dict[str, Timing] = {}
    for _ in range(args.repeats):
        for side in sides:
            timing = call_time(harness, side, quantity, args.calls)
            previous = best.get(side, timing)
            best[side] = Timing(min(previous.wall, timing.wall), min(previous.cpu, timing.cpu))
    instructions = {} if args.skip_valgrind else {
        side: instructions_per_call(harness, side, quantity, args.valgrind_calls, scratch) for side in sides}
    return best, instructions


def check_before_timing(harness: Harness, name: str, quantities: tuple[str, ...] = QUANTITIES) -> None:
    """Print how far ours (and the peer) are from Pinocchio's library; refuse to time `quantities`
    beyond AGREEMENT (a drive model's regressors hold its friction, which Pinocchio's rnea has
    not: only its M and tau are timed)."""
    agreement = check_agreement(harness)
    print(f"{name}: Pinocchio model from {harness.model_source}; max relative difference "
          + ", ".join(f"{q} {d:.1e}" for q, d in agreement.items()), flush=True)
    if not all(d <= AGREEMENT for q, d in agreement.items() if q.removeprefix("peer.") in quantities):
        raise RuntimeError(f"{name}: a side differs from Pinocchio by more than {AGREEMENT}; not timing")


def run_time_table(args: argparse.Namespace) -> None:
    """Print the run-time table (ours vs Pinocchio's library and its generated code, per robot,
    variant and function)."""
    pin_object = peer = None
    if not args.skip_pinocchio:
        build_dir = build_directory(args.build_dir)
        pin_object = pinocchio_object(build_dir)
        if not args.skip_peer:
            from gen.bench_peer import peer_generator

            peer = peer_generator(build_dir)
    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-") as scratch:
        for robot in benchmark_robots(args, Path(scratch)):
            for index, (model, quantities) in enumerate(variants(robot)[:None if args.variants else 1]):
                with_peer = peer if index == 0 else None
                harness = build_harness(model, Path(scratch), pin_object, args.states, with_peer)
                if pin_object is not None:
                    check_before_timing(harness, model.name, quantities)
                for quantity in quantities:
                    sides = ["ours"] + ([] if pin_object is None or quantity == "base_regressor" else ["pinocchio"])
                    sides += ["peer"] if harness.peer is not None and quantity != "base_regressor" else []
                    timings, instructions = time_sides(harness, quantity, sides, args, Path(scratch))
                    rows.append(Row(model.name, quantity, count_operations(model.functions[quantity]), timings,
                                    instructions, index == 0, (harness.peer or {}).get(quantity)))
    print_time_table(rows, args)


def print_time_table(rows: list["Row"], args: argparse.Namespace) -> None:
    """The run-time table of `run_time_table`."""
    nan = float("nan")
    width = max([len(row.model) for row in rows] + [7])
    print()
    print(f"{'robot':{width}} {'function':17} {'mul/add':>11} {'ours ns':>8} {'Pin. ns':>8} {'peer ns':>8} "
          f"{'ours instr':>10} {'Pin. instr':>10} {'peer instr':>10} {'t/Pin.':>6} {'i/Pin.':>6} {'t/peer':>6} "
          f"{'i/peer':>6}")
    for row in rows:
        ns = {side: f"{row.timings[side].wall:8.1f}" if side in row.timings else "       -"
              for side in ("ours", "pinocchio", "peer")}
        missed = row.missed()
        print(f"{row.model:{width}} {row.quantity:17} {row.counts['mul']:>5}/{row.counts['add']:<5} {ns['ours']} "
              f"{ns['pinocchio']} {ns['peer']} {row.instructions.get('ours', nan):10.0f} "
              f"{row.instructions.get('pinocchio', nan):10.0f} {row.instructions.get('peer', nan):10.0f} "
              f"{row.ratio('pinocchio', False):6.2f} {row.ratio('pinocchio', True):6.2f} "
              f"{row.ratio('peer', False):6.2f} {row.ratio('peer', True):6.2f}"
              + (f"  ({'; '.join(missed)})" if missed else ""))
    counted = [row for row in rows if row.peer_counts]
    if counted:
        print(f"\n{'robot':{width}} {'function':17} {'ours mul/add':>13} {'peer mul/add':>13} {'ratio':>6}   "
              f"(operations after CSE; sin and cos, one each per joint, left out)")
        for row in counted:
            ours, peer = row.counts["mul"] + row.counts["add"], row.peer_counts["mul"] + row.peer_counts["add"]
            print(f"{row.model:{width}} {row.quantity:17} {row.counts['mul']:>6}/{row.counts['add']:<6} "
                  f"{row.peer_counts['mul']:>6}/{row.peer_counts['add']:<6} {ours / peer:6.2f}")
    print(f"\nns: wall time, best of {args.repeats} runs of {args.calls} calls over {args.states} random states; "
          f"instr: callgrind instructions per call, {args.valgrind_calls} calls; t/ and i/: ours / theirs of time "
          f"and of instructions. Pin.: Pinocchio's library (bias: nonLinearEffects, coriolis: nonLinearEffects "
          f"without gravity); peer: Pinocchio's algorithms traced on casadi::SX and emitted by CasADi's code "
          f"generator (cse), the same flags. Targets: i/peer <= {PEER_TARGET} on {', '.join(PEER_TARGET_ROBOTS)}; "
          f"i/Pin. <= {', '.join(f'{t} on {r}' for r, t in LIBRARY_TARGETS.items())}; t/ and i/Pin. <= "
          f"{', '.join(f'{t} for {q}' for q, t in TARGET_RATIOS.items())}, else <= {TARGET_RATIO}. NAME_trace: the "
          f"thesis' trace derivation, NAME_drives: the drive model against Pinocchio with armature")


def run_large_table(args: argparse.Namespace) -> None:
    """Print M (and tau) of the large random chains (--large-ndof) against Pinocchio's library:
    CPU and wall ns per call, callgrind instructions per call."""
    build_dir = build_directory(args.build_dir)
    pin_object = pinocchio_object(build_dir)
    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-large-") as scratch:
        for ndof in args.large_ndof:
            model = build_model(random_robot(ndof, Path(scratch)), extensions=False)
            core = dataclasses.replace(model, functions={q: model.functions[q] for q in THESIS_QUANTITIES})
            harness = build_harness(core, Path(scratch), pin_object, args.states)
            check_before_timing(harness, model.name)
            for quantity in ("mass_matrix", "inverse_dynamics"):
                timings, instructions = time_sides(harness, quantity, ["ours", "pinocchio"], args, Path(scratch))
                rows.append((model.name, quantity, timings, instructions))
    nan = float("nan")
    print(f"\n{'robot':9} {'function':17} {'ours CPU ns':>11} {'Pin. CPU ns':>11} {'ratio':>6} {'ours ns':>8} "
          f"{'Pin. ns':>8} {'ours instr':>10} {'Pin. instr':>10} {'ratio':>6}")
    for name, quantity, timings, instructions in rows:
        ours, theirs = timings["ours"], timings["pinocchio"]
        ratio = ours.cpu / theirs.cpu
        flag = "" if quantity != "mass_matrix" or ratio <= LARGE_TARGET else f"  (> {LARGE_TARGET})"
        print(f"{name:9} {quantity:17} {ours.cpu:11.0f} {theirs.cpu:11.0f} {ratio:6.2f} {ours.wall:8.0f} "
              f"{theirs.wall:8.0f} {instructions.get('ours', nan):10.0f} {instructions.get('pinocchio', nan):10.0f} "
              f"{instructions.get('ours', nan) / instructions.get('pinocchio', nan):6.2f}{flag}")
    print(f"\nCPU ns: this thread's CPU time per call (CLOCK_THREAD_CPUTIME_ID), ns: wall time, each the best of "
          f"{args.repeats} runs of {args.calls} calls; target: M's CPU time <= {LARGE_TARGET} of Pinocchio's crba")


def run_crossover_table(args: argparse.Namespace) -> None:
    """Print, for random chains of --crossover-ndof DOF, M, C and Y in their straight-line and
    their base-frame forms (gen.base_frame): callgrind instructions and CPU ns per call, and the
    form gen.base_frame.LOOP_FROM chooses."""
    from gen import base_frame

    forms = {"straight": {}, "base frame": {quantity: 1 for quantity in base_frame.LOOP_FROM}}
    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-crossover-") as scratch:
        for ndof in args.crossover_ndof:
            robot = random_robot(ndof, Path(scratch))
            measured: dict[str, dict[str, tuple[float, Timing]]] = {}
            for form, thresholds in forms.items():
                chosen = base_frame.LOOP_FROM
                base_frame.LOOP_FROM = thresholds
                try:
                    model = build_model(robot, extensions=False)
                finally:
                    base_frame.LOOP_FROM = chosen
                folder = Path(scratch) / f"{robot.name}-{form.replace(' ', '-')}"
                harness = build_harness(model, folder, None, args.states)
                for quantity in base_frame.LOOP_FROM:
                    timings, instructions = time_sides(harness, quantity, ["ours"], args, folder)
                    measured.setdefault(quantity, {})[form] = (instructions.get("ours", float("nan")), timings["ours"])
            for quantity, by_form in measured.items():
                rows.append((ndof, quantity, by_form, "base frame" if base_frame.looped(quantity, ndof) else "straight"))
    print(f"\n{'N':>3} {'function':17} {'straight instr':>14} {'base-frame instr':>16} {'straight CPU ns':>15} "
          f"{'base-frame CPU ns':>17}  emitted")
    for ndof, quantity, by_form, chosen in rows:
        (straight, straight_time), (looped, looped_time) = by_form["straight"], by_form["base frame"]
        print(f"{ndof:>3} {quantity:17} {straight:14.0f} {looped:16.0f} {straight_time.cpu:15.0f} {looped_time.cpu:17.0f}"
              f"  {chosen}")
    print(f"\nrandom chains (gen.bench_models.random_robot_file); instr: callgrind, {args.valgrind_calls} calls; "
          f"CPU ns: best of {args.repeats} runs of {args.calls} calls; emitted: the form gen.base_frame.LOOP_FROM "
          f"chooses at that size")


def run_generation_table(args: argparse.Namespace) -> None:
    """Print the generation times (wam7 cold, synthetic 3..max_ndof chains)."""
    from gen.bench_models import synthetic_robot_file

    with tempfile.TemporaryDirectory(prefix="gen-bench-generation-") as scratch:
        folder = Path(scratch)
        timing = generation_time("wam7", folder)
        print(f"\npython -m gen wam7 (cold, fresh interpreter): {timing.wall:.2f} s, {timing.cpu:.2f} s CPU "
              f"(target <= {GENERATION_TARGETS['wam7']:.0f} s)")
        print(f"\n{'N':>3} {'generation s':>12} {'CPU s':>6}   (synthetic standard-DH revolute chain, python -m gen FILE)")
        for ndof in range(3, args.max_ndof + 1):
            path = folder / f"chain{ndof}.toml"
            path.write_text(synthetic_robot_file(ndof))
            timing = generation_time(str(path), folder)
            target = f"   (target <= {GENERATION_TARGETS[ndof]:.0f} s)" if ndof in GENERATION_TARGETS else ""
            print(f"{ndof:>3} {timing.wall:12.2f} {timing.cpu:6.2f}{target}", flush=True)


def largest_function(source: str) -> int:
    """Statements (declarations left out) of the longest C function of an emitted .c file."""
    bodies = re.findall(r"^\{\n(.*?)^\}$", source, flags=re.MULTILINE | re.DOTALL)
    return max(sum(not line.lstrip().startswith("double ") for line in body.splitlines()) for body in bodies)


def run_scale_table(args: argparse.Namespace) -> None:
    """Print what generating and compiling synthetic N-DOF chains costs (the C emitted with C
    functions of at most --max-statements statements, in translation units of at most
    --max-unit-statements), per folder and per translation unit, then their run time."""
    from gen.bench_models import synthetic_robot_file

    limit, unit_limit = args.max_statements or None, args.max_unit_statements or None
    print(f"\n{'N':>3} {'generate s':>10} {'C bytes':>9} {'largest fn':>10} {'units':>5} {'serial s':>8} "
          f"{'-j2 s':>6} {'max s':>6} {'max MB':>6}   (synthetic standard-DH revolute chains)")
    rows, unit_rows = [], []
    with tempfile.TemporaryDirectory(prefix="gen-bench-scale-") as scratch:
        for ndof in args.scale_ndof:
            folder = Path(scratch) / f"chain{ndof}"
            generated = folder / "generated"
            generated.mkdir(parents=True)
            path = folder / f"chain{ndof}.toml"
            path.write_text(synthetic_robot_file(ndof))
            started = time.perf_counter()
            model = build_model(load(str(path)))
            write_generated(model, generated, max_statements=limit, max_unit_statements=unit_limit)
            seconds = time.perf_counter() - started
            harness, compilations = link_harness(model, generated, None, args.states, ["-O2"])
            parallel = parallel_seconds(list(unit_commands(generated, ["-O2"]).values()))
            sizes = {file: (generated / file).stat().st_size for file in compilations}
            largest = max(largest_function((generated / file).read_text()) for file in compilations)
            print(f"{ndof:>3} {seconds:10.1f} {sum(sizes.values()):>9} {largest:>10} {len(compilations):>5} "
                  f"{sum(c.seconds for c in compilations.values()):8.1f} {parallel:6.1f} "
                  f"{max(c.seconds for c in compilations.values()):6.1f} "
                  f"{max(c.peak_bytes for c in compilations.values()) / 2**20:6.0f}", flush=True)
            unit_rows += [(ndof, file, sizes[file], compilation) for file, compilation in compilations.items()]
            for quantity in QUANTITIES[:4]:
                ns = min(wall_time(harness, "ours", quantity, args.scale_calls) for _ in range(args.repeats))
                instructions = float("nan") if args.skip_valgrind else instructions_per_call(
                    harness, "ours", quantity, args.scale_valgrind_calls, folder)
                rows.append((ndof, quantity, count_operations(model.functions[quantity]), ns, instructions))
    width = max(len(row[1]) for row in unit_rows)
    print(f"\n{'N':>3} {'translation unit':{width}} {'C bytes':>9} {'gcc -O2 s':>9} {'CPU s':>6} {'peak MB':>7}")
    for ndof, file, size, compilation in unit_rows:
        print(f"{ndof:>3} {file:{width}} {size:>9} {compilation.seconds:9.1f} {compilation.cpu_seconds:6.1f} "
              f"{compilation.peak_bytes / 2**20:7.0f}")
    print(f"\n{'N':>3} {'function':17} {'mul/add':>13} {'ns':>9} {'instr':>9}")
    for ndof, quantity, counts, ns, instructions in rows:
        print(f"{ndof:>3} {quantity:17} {counts['mul']:>6}/{counts['add']:<6} {ns:9.0f} {instructions:9.0f}")
    print(f"\ngenerate: build_model + write_generated in this process; largest fn: statements of the longest "
          f"C function (limit {args.max_statements or 'none'}); units: translation units (at most "
          f"{args.max_unit_statements or 'unlimited'} statements each); cc -std=c99 -O2 -c UNIT.c one unit at a "
          f"time: wall time, CPU time (user + system), peak RSS, per unit, their sum (serial s), the longest "
          f"(max s) and the largest peak (max MB); -j2 s: wall time of compiling the units two at a time; run "
          f"time of those objects: wall ns per call, best of {args.repeats} runs of {args.scale_calls} calls, "
          f"and callgrind instructions per call ({args.scale_valgrind_calls} calls)")


def parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen.bench`."""
    result = argparse.ArgumentParser(
        prog="python -m gen.bench",
        description="Time the generated C against Pinocchio's C++ (wall ns/call, callgrind instructions/call), "
                    "the compiled Python API against Pinocchio's Python binding and CasADi (--python-only), "
                    "time the generator (python -m gen) on wam7 and synthetic 3..12-DOF chains, and measure "
                    "generating, compiling (gcc -O2) and calling the C of synthetic 12..96-DOF chains.",
    )
    result.add_argument("--robots", nargs="+", default=["wam7", "panda", "ur5"], metavar="NAME|FILE")
    result.add_argument("--calls", type=int, default=1_000_000, help="calls per wall-time run (default %(default)s)")
    result.add_argument("--repeats", type=int, default=3, help="wall-time runs, best taken (default %(default)s)")
    result.add_argument("--states", type=int, default=1000, help="pre-generated random states (default %(default)s)")
    result.add_argument("--valgrind-calls", type=int, default=20_000, help="calls under callgrind (default %(default)s)")
    result.add_argument("--max-ndof", type=int, default=12, help="largest synthetic chain timed (default %(default)s)")
    result.add_argument("--build-dir", help="cache of Pinocchio's compiled side (default: bench/ of the per-user "
                                             "cache, ~/.cache/wamrc/bench on Linux, or $WAMRC_CACHE_DIR/bench)")
    result.add_argument("--random-ndof", type=int, nargs="*", default=[24], metavar="N",
                        help="random N-DOF chains (gen.bench_models.random_robot_file, named randomN) timed after "
                             "--robots (default %(default)s)")
    result.add_argument("--skip-pinocchio", action="store_true", help="time the generated C only")
    result.add_argument("--skip-peer", action="store_true",
                        help="no Pinocchio-generated code (its generator takes minutes to compile once)")
    result.add_argument("--skip-large", action="store_true", help="no table of M on large random chains")
    result.add_argument("--crossover", action="store_true",
                        help="also time M, C and Y of random chains in both forms, straight-line and base-frame "
                             "(the measurement gen.base_frame.LOOP_FROM comes from)")
    result.add_argument("--crossover-ndof", type=int, nargs="+", default=[7, 9, 12, 16, 20, 24], metavar="N",
                        help="chains of the crossover table (default %(default)s)")
    result.add_argument("--large-ndof", type=int, nargs="+", default=[48], metavar="N",
                        help="random chains of the large-chain table (default %(default)s)")
    result.add_argument("--no-variants", dest="variants", action="store_false",
                        help="run-time table: the default folders only (no NAME_trace, NAME_drives)")
    result.add_argument("--skip-valgrind", action="store_true", help="no instruction counts")
    result.add_argument("--skip-runtime", action="store_true", help="no run-time table")
    result.add_argument("--skip-generation", action="store_true", help="no generation-time table")
    result.add_argument("--skip-scale", action="store_true", help="no table of large synthetic chains")
    result.add_argument("--scale-ndof", type=int, nargs="+", default=[12, 24, 48, 96], metavar="N",
                        help="chains of the scale table (default %(default)s)")
    result.add_argument("--scale-calls", type=int, default=20_000,
                        help="calls per wall-time run in the scale table (default %(default)s)")
    result.add_argument("--scale-valgrind-calls", type=int, default=200,
                        help="calls under callgrind in the scale table (default %(default)s)")
    result.add_argument("--max-statements", type=int, default=MAX_STATEMENTS, metavar="K",
                        help="scale table: C functions of at most K statements; 0: one C function per "
                             "quantity, however long (default %(default)s)")
    result.add_argument("--max-unit-statements", type=int, default=MAX_UNIT_STATEMENTS, metavar="K",
                        help="scale table: translation units of at most K statements; 0: one unit for the "
                             "dynamics core and one per model term, however long (default %(default)s)")
    result.add_argument("--skip-python", action="store_true", help="no from-Python table")
    result.add_argument("--python-only", action="store_true",
                        help="only the from-Python table (no C++ harness to build, no generation or scale table)")
    result.add_argument("--python-robots", nargs="+", default=shipped_robots(), metavar="NAME|FILE",
                        help="robots of the from-Python table (default: every shipped robot)")
    result.add_argument("--python-calls", type=int, default=20_000,
                        help="single calls per from-Python run (default %(default)s)")
    result.add_argument("--python-repeats", type=int, default=7,
                        help="from-Python runs, best taken (default %(default)s)")
    result.add_argument("--python-states", type=int, default=60_000,
                        help="states of a batched call and of Pinocchio's Python loop (default %(default)s)")
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    args = parser().parse_args(argv)
    if args.python_only:
        args.skip_runtime = args.skip_generation = args.skip_scale = True
    if args.skip_runtime or args.skip_pinocchio:
        args.skip_large = True
    try:
        if not args.skip_runtime:
            run_time_table(args)
        if not args.skip_large:
            run_large_table(args)
        if args.crossover:
            run_crossover_table(args)
        if not args.skip_python:
            run_python_table(args)
    except CacheError as error:
        print(f"python -m gen.bench: {error}", file=sys.stderr)
        return 2
    if not args.skip_generation:
        run_generation_table(args)
    if not args.skip_scale:
        run_scale_table(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
