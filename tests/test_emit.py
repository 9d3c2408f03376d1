"""The emitter (gen.emit) and the compiled binding (wamrc.dynamics.compiled): the generated C, compiled
with the strict flags, computes what the saved CasADi Functions compute; the folder is
deterministic, checkable and replaced atomically."""

from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import gen
import gen.emit
import gen.emit.folder
import gen.robot
from gen.__main__ import GENERATED_DIR
from gen.emit import check, emit, file_names, write_generated
from gen.emit.c_code import c_function, sincos_source
from gen.emit.instructions import UnsupportedOperation, c_literal, translate
from gen.emit.units import group_of
from gen.model import INPUT_NAMES, MATRIX_OUTPUTS, OUTPUT_NAMES, PARAMETER_FREE, STACKED_TRANSFORMS, build_model
from gen.opcount import count_operations
from gen.robot import load
from wamrc.dynamics.compiled import STRICT_FLAGS, CompiledDynamics, CompileError

ROBOTS = ("planar1", "planar2", "wam7", "panda", "ur5")
COMMITTED = Path(__file__).resolve().parents[1] / "generated"
TEST_ROBOTS = tuple(Path(__file__).parent / "robots" / f"prismatic_{c}.toml" for c in ("standard", "modified"))
INPUTS = INPUT_NAMES
OUTPUTS = OUTPUT_NAMES
STATES = 20


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("generated")


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("build")


@pytest.fixture(scope="module")
def generated(out_dir):
    """name -> generated folder: every shipped robot, the prismatic test robots, the
    run-time-parameter variants of wam7 and prismatic_modified, and the drive models of
    prismatic_standard and (with run-time parameters) prismatic_modified."""
    folders = {}
    for robot in map(load, ROBOTS + TEST_ROBOTS):
        folders[robot.name] = emit(build_model(robot), out_dir)
    for robot in map(load, ("wam7", TEST_ROBOTS[1])):
        folders[f"{robot.name}_params"] = emit(build_model(robot, runtime_parameters=True), out_dir)
    for robot, runtime_parameters in zip(map(load, TEST_ROBOTS), (False, True)):
        model = build_model(robot, runtime_parameters=runtime_parameters, drives=True)
        folders[model.name] = emit(model, out_dir)
    return folders


def load_casadi(folder: Path, quantity: str) -> ca.Function:
    return ca.Function.load(str(folder / f"{folder.name}_{quantity}.casadi"))


def random_states(ndof: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        yield {name: rng.uniform(-2.0, 2.0, ndof) for name in ("q", "qd", "qdd", "tau")}


def assert_relative(actual: np.ndarray, expected: np.ndarray, rtol: float = 1e-12) -> None:
    """|actual - expected| <= rtol * max|expected| entrywise (relative to the quantity's scale)."""
    scale = max(np.abs(expected).max(), 1.0)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def casadi_value(function: ca.Function, **values) -> np.ndarray | tuple[np.ndarray, ...]:
    """The Function's output at the named inputs, as the compiled kernel returns it: a matrix
    for M (and every gen.model.MATRIX_OUTPUTS), N 4x4 transforms for T_links, a vector
    otherwise; a tuple of them for a Function of several outputs."""
    results = function(**{name: values[name] for name in function.name_in()})
    outputs = tuple(_kernel_shape(name, np.asarray(results[name])) for name in function.name_out())
    return outputs[0] if len(outputs) == 1 else outputs


def _kernel_shape(name: str, value: np.ndarray) -> np.ndarray:
    if name in STACKED_TRANSFORMS:
        return value.reshape(-1, 4, 4)
    return value if name in MATRIX_OUTPUTS else value.reshape(-1)


def assert_outputs_relative(actual, expected, rtol: float = 1e-12) -> None:
    """assert_relative for each output of a kernel of one or several outputs."""
    for one, other in zip(*((value,) if isinstance(value, np.ndarray) else value for value in (actual, expected))):
        assert_relative(one, other, rtol)


@pytest.mark.parametrize("name", ROBOTS + ("prismatic_standard", "prismatic_modified", "prismatic_standard_drives"))
def test_compiled_c_equals_saved_casadi_functions(name, generated, build_dir):
    """Every function of the folder (the manifest's): M, V, G, tau, C, Y, Yb (and tau_f)."""
    folder = generated[name]
    dynamics = CompiledDynamics.load(folder, build_dir=build_dir)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert (dynamics.ndof, dynamics.runtime_parameters) == (manifest["ndof"], False)
    assert list(dynamics.kernels) == list(manifest["functions"]) == sorted(manifest["operations"])
    functions = {quantity: load_casadi(folder, quantity) for quantity in manifest["functions"]}
    for state in random_states(dynamics.ndof, seed=1):
        for quantity, function in functions.items():
            actual = getattr(dynamics, quantity)(*(state[n] for n in INPUTS[quantity]))
            assert_outputs_relative(actual, casadi_value(function, **state))


@pytest.mark.parametrize("robot_file, drives", [("wam7", False), (TEST_ROBOTS[1], False), (TEST_ROBOTS[1], True)],
                         ids=["wam7", "prismatic_modified", "prismatic_modified_drives"])
def test_runtime_parameter_c_equals_its_casadi_functions_and_the_numeric_model(robot_file, drives, generated,
                                                                               build_dir, tmp_path):
    """Every function: those that take p with one p per state, against CasADi and, at the file's
    parameters, against the baked folder; the regressors (which take no p) against both too."""
    robot = load(robot_file)
    model = build_model(robot, runtime_parameters=True, drives=drives)
    folder = generated[model.name]
    dynamics = CompiledDynamics.load(folder, build_dir=build_dir)
    baked_folder = generated[robot.name] if not drives else emit(build_model(robot, drives=True), tmp_path)
    numeric = CompiledDynamics.load(baked_folder, build_dir=build_dir)
    assert (dynamics.ndof, dynamics.runtime_parameters) == (robot.ndof, True)
    functions = {quantity: load_casadi(folder, quantity) for quantity in model.functions}
    nominal = np.array(model.parameter_values)
    rng = np.random.default_rng(2)
    states = list(random_states(robot.ndof, seed=3))
    perturbed = nominal * rng.uniform(0.8, 1.2, (len(states), nominal.size))  # one p per state
    for quantity, function in functions.items():
        inputs = [np.array([state[n] for state in states]) for n in INPUTS[quantity]]
        p = () if quantity in PARAMETER_FREE else (perturbed,)
        actual = getattr(dynamics, quantity)(*inputs, *p)  # batched calls
        at_nominal = getattr(dynamics, quantity)(*inputs, *(() if quantity in PARAMETER_FREE else (nominal,)))
        baked = getattr(numeric, quantity)(*inputs)
        for k, state in enumerate(states):
            expected = casadi_value(function, **({} if quantity in PARAMETER_FREE else {"p": perturbed[k]}), **state)
            assert_outputs_relative(_state(actual, k), expected)
            assert_outputs_relative(_state(at_nominal, k), _state(baked, k))


def _state(batch, k: int):
    """State k of a batched kernel result (an array, or a tuple of arrays)."""
    return batch[k] if isinstance(batch, np.ndarray) else tuple(array[k] for array in batch)


@pytest.mark.parametrize("name", ["planar2", "wam7", "wam7_params"])
def test_inverse_dynamics_is_mass_matrix_times_qdd_plus_coriolis_plus_gravity(name, generated, build_dir):
    dynamics = CompiledDynamics.load(generated[name], build_dir=build_dir)
    p = (np.array(load("wam7").standard_parameters()),) if dynamics.runtime_parameters else ()
    states = list(random_states(dynamics.ndof, seed=4))
    q, qd, qdd = (np.array([state[name] for state in states]) for name in ("q", "qd", "qdd"))
    expected = (np.einsum("kij,kj->ki", dynamics.mass_matrix(q, *p), qdd) + dynamics.coriolis(q, qd, *p)
                + dynamics.gravity(q, *p))
    taus = dynamics.inverse_dynamics(q, qd, qdd, *p)
    for tau, expected_tau in zip(taus, expected):
        assert_relative(tau, expected_tau)


def test_bound_calls_write_into_preallocated_arrays(generated, build_dir):
    dynamics = CompiledDynamics.load(generated["wam7"], build_dir=build_dir)
    q, qd, qdd, tau, mass = np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(7), np.zeros((7, 7))
    step = dynamics.bind("inverse_dynamics", q=q, qd=qd, qdd=qdd, tau=tau)
    inertia = dynamics.bind("mass_matrix", q=q, M=mass)
    for state in random_states(7, seed=5):
        q[:], qd[:], qdd[:] = state["q"], state["qd"], state["qdd"]
        step()
        inertia()
        np.testing.assert_array_equal(tau, dynamics.inverse_dynamics(q, qd, qdd))
        np.testing.assert_array_equal(mass, dynamics.mass_matrix(q))
    with pytest.raises(TypeError, match="takes arrays"):
        dynamics.bind("gravity", q=q)
    with pytest.raises(ValueError, match="G must hold 7 doubles"):
        dynamics.bind("gravity", q=q, G=np.zeros(6))
    with pytest.raises(TypeError, match="C-contiguous float64"):
        dynamics.bind("gravity", q=q.astype(np.float32), G=tau)
    with pytest.raises(TypeError, match=r"wam7_gravity takes 1 input \(q\), got 2"):
        dynamics.gravity(q, np.zeros(70))
    with pytest.raises(ValueError, match=r"wam7_gravity: q must have shape \(7,\) or \(N, 7\), got \(\)"):
        dynamics.gravity(0.5)


def test_the_library_is_cached_by_content(generated, tmp_path):
    first = CompiledDynamics.load(generated["planar2"], build_dir=tmp_path)
    again = CompiledDynamics.load(generated["planar2"], build_dir=tmp_path)
    other_flags = CompiledDynamics.load(generated["planar2"], build_dir=tmp_path, cflags=("-O0",))
    assert first.library_path == again.library_path != other_flags.library_path
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
        [first.library_path.name, other_flags.library_path.name]
    )


@pytest.mark.parametrize("name", ["planar1", "wam7_params"])
def test_header_declares_the_api(name, generated):
    header = (generated[name] / f"{name}_dynamics.h").read_text()
    ndof = 1 if name == "planar1" else 7
    p = ", const double *p" if name.endswith("_params") else ""
    assert f"#define {name.upper()}_NDOF {ndof}\n" in header
    assert 'extern "C" {' in header
    for line in (
        f"void {name}_mass_matrix(const double *q, double *M{p});",
        f"void {name}_coriolis(const double *q, const double *qd, double *V{p});",
        f"void {name}_gravity(const double *q, double *G{p});",
        f"void {name}_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau{p});",
        f"void {name}_coriolis_matrix(const double *q, const double *qd, double *C{p});",
        f"void {name}_regressor(const double *q, const double *qd, const double *qdd, double *Y);",
        f"void {name}_base_regressor(const double *q, const double *qd, const double *qdd, double *Yb);",
        f"#define {name.upper()}_NPARAMS {10 * ndof}\n",
        f"#define {name.upper()}_NBASE {3 if name == 'planar1' else 43}\n",
    ):
        assert line in header
    assert "m, m*cx, m*cy, m*cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz" in header
    assert ("p of the functions that take it, and the columns of the regressor Y" in header) == bool(p)


def test_source_has_no_global_or_static_data(generated, tmp_path):
    """At top level of every source only function definitions: the public ones, the static
    trig helper NAME_sincos (gen.emit.trig) and, for a function cut into parts (here wam7 with
    parts of at most 40 statements, in units of at most 2000), its parts, static unless another
    unit calls them (then declared in both): the only uses of `static`."""
    parts = tmp_path / "wam7"
    parts.mkdir()
    write_generated(build_model(load("wam7")), parts, max_statements=40, max_unit_statements=2000)
    for name, folder in [*generated.items(), ("wam7", parts)]:
        for file in json.loads((folder / "manifest.json").read_text())["sources"]:
            source = (folder / file).read_text()
            assert "malloc" not in source
            top_level = [line for line in source.splitlines()
                         if line and not line.startswith((" ", "/*", " *", "#", "{", "}"))]
            assert all(line.startswith((f"void {name}_", f"static {name.upper()}_NOINLINE void {name}_",
                                        f"{name.upper()}_NOINLINE void {name}_", f"static inline void {name}_sincos("))
                       for line in top_level)
            assert all(line.endswith(")") or re.fullmatch(rf"void {name}_\w+_part\d+\(.*\);", line) for line in top_level)
            code = [line for line in source.splitlines() if not line.lstrip().startswith(("/*", "*"))]
            assert [line for line in code if "static" in line] == [line for line in top_level if line.startswith("static")]
    assert "static WAM7_NOINLINE void wam7_mass_matrix_part1(" in (parts / "wam7_dynamics.c").read_text()
    assert re.search(r"^WAM7_NOINLINE void wam7_regressor_part\d+\(", (parts / "wam7_regressor.c").read_text(), re.MULTILINE)


def test_saved_functions_have_named_inputs_and_outputs(generated):
    for name, folder in generated.items():
        for quantity in json.loads((folder / "manifest.json").read_text())["operations"]:
            function = load_casadi(folder, quantity)
            p = ["p"] if name.endswith("_params") and quantity not in PARAMETER_FREE else []
            assert function.name() == f"{name}_{quantity}"
            assert function.name_in() == list(INPUTS[quantity]) + p
            assert function.name_out() == list(OUTPUTS[quantity] if isinstance(OUTPUTS[quantity], tuple)
                                               else (OUTPUTS[quantity],))


def test_manifest_records_version_robot_hash_counts_and_file_hashes(generated):
    folder = generated["wam7_params"]
    manifest = json.loads((folder / "manifest.json").read_text())
    robot = load("wam7")
    assert manifest["generator"] == {"name": "gen", "version": gen.__version__}
    assert manifest["robot"] == {
        "name": "wam7", "file": "wam7.toml", "sha256": hashlib.sha256(robot.source.read_bytes()).hexdigest(),
    }
    assert (manifest["name"], manifest["ndof"], manifest["runtime_parameters"]) == ("wam7_params", 7, True)
    assert (manifest["derivation"], manifest["drives"]) == ("recursive", False)
    assert manifest["parameters"][:11] == ["link1.m", "link1.mcx", "link1.mcy", "link1.mcz", "link1.Ixx", "link1.Ixy",
                                           "link1.Iyy", "link1.Ixz", "link1.Iyz", "link1.Izz", "link2.m"]
    assert len(manifest["parameters"]) == 70 and manifest["base_parameters"]["count"] == 43
    base = manifest["base_parameters"]["parameters"]
    assert base[0] == {"expression": "link1.Iyy + link2.Izz", "rule": "grouping", "terms": {"link1.Iyy": 1.0, "link2.Izz": 1.0}}
    assert all(entry["rule"] == "grouping" for entry in base)
    for quantity in (name for name in file_names("wam7_params") if name.endswith(".casadi")):
        quantity = quantity.removeprefix("wam7_params_").removesuffix(".casadi")
        assert manifest["operations"][quantity] == count_operations(load_casadi(folder, quantity))
    assert manifest["sources"] == [f"wam7_params_{base}.c" for base in ("dynamics", "coriolis_matrix", "regressor",
                                                                        "base_regressor", "forward_dynamics",
                                                                        "derivatives", "kinematics")]
    assert {quantity: function["sources"] for quantity, function in manifest["functions"].items()} == {
        quantity: [f"wam7_params_{group_of(quantity)}.c"] for quantity in manifest["operations"]}
    listed = sorted(manifest["files"])
    assert listed == sorted(set(file_names("wam7_params")) - {"manifest.json"})
    assert sorted(p.name for p in folder.iterdir()) == sorted(file_names("wam7_params"))
    for file, digest in manifest["files"].items():
        assert hashlib.sha256((folder / file).read_bytes()).hexdigest() == digest
    text = (folder / "manifest.json").read_text()
    assert text == json.dumps(manifest, indent=2, sort_keys=True) + "\n"


def test_generating_twice_gives_identical_bytes(tmp_path):
    for runtime_parameters in (False, True):
        model = build_model(load("wam7"), runtime_parameters=runtime_parameters)
        first, second = emit(model, tmp_path / "first"), emit(model, tmp_path / "second")
        assert sorted(p.name for p in first.iterdir()) == sorted(p.name for p in second.iterdir())
        for path in first.iterdir():
            assert path.read_bytes() == (second / path.name).read_bytes(), path.name


def test_check_passes_on_fresh_output_and_names_modified_missing_and_extra_files(tmp_path):
    model = build_model(load("planar2"))
    folder = emit(model, tmp_path)
    assert check(model, tmp_path) == []
    with (folder / "planar2_dynamics.c").open("a") as source:
        source.write("/* edited */\n")
    (folder / "planar2_gravity.casadi").unlink()
    (folder / "notes.txt").write_text("extra")
    assert check(model, tmp_path) == [
        f"extra: {folder / 'notes.txt'}",
        f"stale: {folder / 'planar2_dynamics.c'}",
        f"missing: {folder / 'planar2_gravity.casadi'}",
    ]
    assert check(build_model(load("planar1")), tmp_path) == [f"missing: {tmp_path / 'planar1'}"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in folder.iterdir()}


def test_a_failure_mid_write_leaves_the_previous_folder_untouched(tmp_path, monkeypatch):
    model = build_model(load("planar2"))
    folder = emit(model, tmp_path)
    (folder / "planar2_dynamics.h").write_text("/* the previous generation */\n")
    before = snapshot(folder)
    written = []

    def fail_after_first_file(path: Path, data: bytes) -> None:
        if written:
            raise OSError("disk full")
        written.append(path)
        path.write_bytes(data)

    monkeypatch.setattr(gen.emit, "_write", fail_after_first_file)
    with pytest.raises(OSError, match="disk full"):
        emit(model, tmp_path)
    assert len(written) == 1
    assert snapshot(folder) == before
    assert [path.name for path in tmp_path.iterdir()] == ["planar2"]


def test_a_failure_between_the_fallback_renames_restores_the_previous_folder(tmp_path, monkeypatch):
    """Without renameat2 the swap is two renames; the second failing puts the old folder back."""
    model = build_model(load("planar2"))
    folder = emit(model, tmp_path)
    (folder / "marker").write_text("previous")
    before = snapshot(folder)
    real_rename = gen.emit.folder.os.rename
    calls = []

    def fail_second_rename(source, destination):
        calls.append((source, destination))
        if len(calls) == 2:
            raise OSError("rename failed")
        real_rename(source, destination)

    monkeypatch.setattr(gen.emit.folder, "_renameat2", lambda: None)
    monkeypatch.setattr(gen.emit.folder.os, "rename", fail_second_rename)
    with pytest.raises(OSError, match="rename failed"):
        emit(model, tmp_path)
    monkeypatch.undo()
    assert snapshot(folder) == before
    assert [path.name for path in tmp_path.iterdir()] == ["planar2"]


def test_a_failing_exchange_leaves_the_previous_folder_untouched(tmp_path, monkeypatch):
    model = build_model(load("planar2"))
    folder = emit(model, tmp_path)
    (folder / "marker").write_text("previous")
    before = snapshot(folder)

    def fail(first, second):
        raise OSError(errno.EIO, "I/O error")

    monkeypatch.setattr(gen.emit.folder, "rename_exchange", fail)
    with pytest.raises(OSError, match="I/O error"):
        emit(model, tmp_path)
    assert snapshot(folder) == before
    assert [path.name for path in tmp_path.iterdir()] == ["planar2"]


def test_rename_exchange_swaps_two_folders_in_one_step_or_reports_it_cannot(tmp_path, monkeypatch):
    first, second = tmp_path / "first", tmp_path / "second"
    for folder in (first, second):
        folder.mkdir()
        (folder / "name").write_text(folder.name)
    assert gen.emit.folder.rename_exchange(first, second)  # Linux, ext4/tmpfs/btrfs/xfs: supported
    assert (first / "name").read_text() == "second" and (second / "name").read_text() == "first"
    with pytest.raises(FileNotFoundError):
        gen.emit.folder.rename_exchange(first, tmp_path / "missing")
    monkeypatch.setattr(gen.emit.folder, "_renameat2", lambda: None)
    assert not gen.emit.folder.rename_exchange(first, second)
    assert (first / "name").read_text() == "second"


def test_staged_files_and_folders_are_fsynced_before_the_swap_and_the_parent_after(tmp_path, monkeypatch):
    model = build_model(load("planar1"))
    emit(model, tmp_path)
    events = []
    real_fsync = gen.emit.folder._fsync
    monkeypatch.setattr(gen.emit.folder, "_fsync", lambda path: (events.append(("fsync", Path(path))),
                                                                  real_fsync(path)))
    monkeypatch.setattr(gen.emit.folder, "step_hook", lambda step: events.append(("step", step)))
    emit(model, tmp_path)
    staged = events.index(("step", "staged"))
    synced = {path.name for kind, path in events[:staged] if kind == "fsync"}
    assert synced >= set(file_names("planar1")) and any(name.startswith(".planar1.new-") for name in synced)
    assert events[staged + 1] == ("fsync", tmp_path)
    assert [event for event in events if event[0] == "step"] == [
        ("step", "created"), ("step", "staged"), ("step", "swapped"), ("step", "discarding")]


def test_the_next_run_removes_what_a_killed_run_left_behind(tmp_path):
    """Staging and trash folders of processes that are gone are deleted; those of a live
    process (which may be writing) and of other robots are kept."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        abandoned = [tmp_path / f".planar1.new-{dead.pid}-a1b2c3", tmp_path / f".planar1.trash-{dead.pid}-a1b2c3"]
        in_progress = [tmp_path / f".planar1.{role}-{live.pid}-d4e5f6" for role in ("new", "old")]
        other_robot = tmp_path / f".planar2.old-{dead.pid}-a1b2c3"
        for folder in (*abandoned, *in_progress, other_robot):
            folder.mkdir()
            (folder / "planar1_dynamics.h").write_text("/* half written */\n")
        emit(build_model(load("planar1")), tmp_path)
        assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
            ["planar1", *(folder.name for folder in in_progress), other_robot.name])
    finally:
        live.kill()
        live.wait()


def test_recovery_restores_a_set_aside_folder_unless_the_target_is_complete(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = emit(build_model(load("planar1")), tmp_path / "out")
    complete = snapshot(folder)
    aside = folder.with_name(f".planar1.old-{dead.pid}-a1b2c3")
    shutil.copytree(folder, aside)
    (aside / "marker").write_text("the old copy")
    old = snapshot(aside)
    gen.emit.folder.recover(folder, gen.emit.is_complete)  # complete: the old copy is deleted
    assert snapshot(folder) == complete and sorted(p.name for p in folder.parent.iterdir()) == ["planar1"]
    for damage in ("missing", "edited", "no manifest"):
        shutil.copytree(folder, aside)
        (aside / "marker").write_text("the old copy")
        if damage == "missing":
            shutil.rmtree(folder)
        elif damage == "edited":
            (folder / "planar1_dynamics.c").write_text("/* truncated */")
        else:
            (folder / "manifest.json").unlink()
        assert not (folder.exists() and gen.emit.is_complete(folder)), damage
        gen.emit.folder.recover(folder, gen.emit.is_complete)
        assert snapshot(folder) == old, damage
        assert sorted(p.name for p in folder.parent.iterdir()) == ["planar1"], damage
        shutil.rmtree(folder)
        emit(build_model(load("planar1")), tmp_path / "out")


def test_a_recovery_killed_midway_is_finished_by_the_next_one(tmp_path):
    """Restoring over an incomplete folder first moves that folder to the trash; killed right
    there, DIR/NAME is missing and the set-aside copy still there, so the next run restores it."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = emit(build_model(load("planar1")), tmp_path)
    aside = folder.with_name(f".planar1.old-{dead.pid}-a1b2c3")
    shutil.copytree(folder, aside)
    old = snapshot(aside)
    (folder / "manifest.json").unlink()
    script = ("import os, signal, sys, gen.emit, gen.emit.folder as folder\n"
              "folder.step_hook = lambda step: step == 'discarding' and os.kill(os.getpid(), signal.SIGKILL)\n"
              "folder.recover(folder.Path(sys.argv[1]), gen.emit.is_complete)\n")
    killed = subprocess.run([sys.executable, "-c", script, str(folder)], capture_output=True, text=True, timeout=120)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert not folder.exists() and aside.exists()
    assert any(path.name.startswith(".planar1.trash-") for path in tmp_path.iterdir())
    gen.emit.folder.recover(folder, gen.emit.is_complete)
    assert snapshot(folder) == old and [path.name for path in tmp_path.iterdir()] == ["planar1"]


# Runs `python -m gen ARGS...` with the swap's step hook set to SIGKILL the process at STEP;
# "fallback" hides renameat2, as on a C library or file system without it.
KILL_AT = """
import os, runpy, signal, sys
import gen.emit.folder as folder
step, protocol = sys.argv[1], sys.argv[2]
folder.step_hook = lambda reached: reached == step and os.kill(os.getpid(), signal.SIGKILL)
if protocol == "fallback":
    folder._renameat2 = lambda: None
sys.argv = ["gen", *sys.argv[3:]]
runpy.run_module("gen", run_name="__main__", alter_sys=True)
"""
# What DIR/NAME is right after the kill at each step, and after the next run's recovery.
KILLS = {
    ("exchange", "created"): ("old", "old"),
    ("exchange", "staged"): ("old", "old"),
    ("exchange", "swapped"): ("new", "new"),
    ("exchange", "discarding"): ("new", "new"),
    ("fallback", "staged"): ("old", "old"),
    ("fallback", "set-aside"): ("missing", "old"),
    ("fallback", "swapped"): ("new", "new"),
    ("fallback", "discarding"): ("new", "new"),
    ("first generation", "staged"): ("missing", "missing"),
}


@pytest.mark.parametrize("protocol, step", list(KILLS), ids=[f"{p}-{s}" for p, s in KILLS])
def test_a_run_killed_at_any_step_of_the_swap_is_recovered_by_the_next_run(protocol, step, tmp_path):
    old_file, new_file = tmp_path / "old.toml", tmp_path / "new.toml"
    text = (gen.robot.ROBOTS_DIR / "planar1.toml").read_text()
    old_file.write_text(text)
    new_file.write_text(text.replace("mass = 1.0 ", "mass = 1.5 "))
    expected = {"missing": None,
                "old": snapshot(emit(build_model(load(old_file)), tmp_path / "old")),
                "new": snapshot(emit(build_model(load(new_file)), tmp_path / "new"))}
    assert expected["old"] != expected["new"]
    out = tmp_path / "out"
    if protocol != "first generation":
        emit(build_model(load(old_file)), out)
    killed = subprocess.run([sys.executable, "-c", KILL_AT, step, protocol, str(new_file), "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    target = out / "planar1"
    after_kill, after_recovery = KILLS[protocol, step]
    assert (snapshot(target) if target.exists() else None) == expected[after_kill]
    assert any(path.name.startswith(".planar1.") for path in out.iterdir())
    gen.emit.folder.recover(target, gen.emit.is_complete)  # what the next run does first
    assert (snapshot(target) if target.exists() else None) == expected[after_recovery]
    assert [path.name for path in out.iterdir()] == (["planar1"] if after_recovery != "missing" else [])
    finished = subprocess.run([sys.executable, "-m", "gen", str(new_file), "--out", str(out)],
                              capture_output=True, text=True, timeout=120)
    assert finished.returncode == 0, finished.stderr
    assert snapshot(target) == expected["new"] and [path.name for path in out.iterdir()] == ["planar1"]


@pytest.mark.parametrize("value", [0.1, -9.81, 1.0 / 3.0, 2e-05, 1e300, 5e-324, -0.0, 123456789.0, 1e16])
def test_c_literals_round_trip_exactly(value, tmp_path):
    text = c_literal(value)
    assert float(text) == value and ("." in text or "e" in text)
    program = tmp_path / "literal.c"
    program.write_text(f'#include <stdio.h>\nint main(void) {{ printf("%.17g\\n", {text}); return 0; }}\n')
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o", tmp_path / "literal", program],
                   check=True)
    printed = subprocess.run([tmp_path / "literal"], capture_output=True, text=True, check=True).stdout
    assert float(printed) == value and str(float(printed)) == str(value)


def test_c_literal_rejects_non_finite_constants():
    with pytest.raises(ValueError, match="no C99 literal"):
        c_literal(float("inf"))


def compile_function(function: ca.Function, tmp_path: Path):
    emitted = c_function("test", function.name(), function, "", "", None)
    (part,) = emitted.parts
    lines = [emitted.signature, "{", *(f"    {line}" for line in (*part.declarations, *emitted.prologue))]
    lines += [f"    (void){name};" for name in emitted.unused_inputs] + [f"    {s}" for s in part.statements] + ["}"]
    source = tmp_path / "function.c"
    source.write_text("#include <math.h>\n#include <stdint.h>\n#include <string.h>\n" + sincos_source("test")
                      + "\n".join(lines) + "\n")
    library = tmp_path / "function.so"
    subprocess.run(["cc", *STRICT_FLAGS, "-o", library, source, "-lm"], check=True)
    return getattr(ctypes.CDLL(str(library)), function.name())


def test_sparse_non_symmetric_outputs_are_written_row_major_with_zeros(tmp_path):
    x = ca.SX.sym("x", 3)
    unused = ca.SX.sym("u", 2)
    matrix = ca.SX(3, 2)
    matrix[0, 1] = ca.sin(x[0]) * x[1]
    matrix[2, 0] = x[2] / x[1] - 0.25
    matrix[1, 1] = ca.sqrt(x[0]) + ca.atan2(x[1], x[2]) * 2
    function = ca.Function("f", [x, unused], [matrix], ["x", "u"], ["A"])
    assert c_function("test", function.name(), function, "", "", None).unused_inputs == ("u",)
    compiled = compile_function(function, tmp_path)
    pointer = ctypes.POINTER(ctypes.c_double)
    compiled.argtypes, compiled.restype = [pointer] * 3, None
    point, out = np.array([0.7, -1.3, 2.1]), np.full(6, np.nan)
    compiled(point.ctypes.data_as(pointer), np.zeros(2).ctypes.data_as(pointer), out.ctypes.data_as(pointer))
    expected = np.asarray(ca.densify(function(point, np.zeros(2))))
    assert expected[0, 0] == 0.0 and expected[1, 0] == 0.0
    assert_relative(out.reshape(3, 2), expected, rtol=1e-15)


def test_zero_entries_are_written_as_literals_after_the_computed_ones(tmp_path):
    """Outputs that are the literal 0.0 are written as `y[k] = 0.0;` after the computed ones (no
    register holds the zero; CasADi folds -0.0 to 0.0 in its graphs); a joint angle only the trig
    prologue reads is not loaded into a register, its sine comes from the prologue."""
    x = ca.SX.sym("x", 2)
    function = ca.Function("f", [x], [ca.vertcat(0.0, -0.0, ca.sin(x[0]) * x[1], 0.0)], ["x"], ["y"])
    statements = [statement.text for statement in translate(function).statements]
    assert statements[-3:] == ["y[0] = 0.0;", "y[1] = 0.0;", "y[3] = 0.0;"]
    assert not any(re.fullmatch(r"w\d+ = (0\.0|x\[0\]);", text) for text in statements)
    assert any(re.fullmatch(r"w\d+ = sine\[0\];", text) for text in statements)
    compiled = compile_function(function, tmp_path)
    pointer = ctypes.POINTER(ctypes.c_double)
    compiled.argtypes, compiled.restype = [pointer] * 2, None
    out = np.full(4, np.nan)
    compiled(np.array([0.3, 2.0]).ctypes.data_as(pointer), out.ctypes.data_as(pointer))
    assert list(out[[0, 1, 3]]) == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(out[2], np.sin(0.3) * 2.0, rtol=2e-16)


def test_operations_without_a_c_translation_are_refused():
    x = ca.SX.sym("x")
    with pytest.raises(UnsupportedOperation, match="'floor'"):
        translate(ca.Function("f", [x], [ca.floor(x)], ["x"], ["y"]))


def test_a_source_the_strict_flags_reject_raises_compile_error(generated, tmp_path):
    folder = tmp_path / "planar1"
    shutil.copytree(generated["planar1"], folder)
    with (folder / "planar1_dynamics.c").open("a") as source:
        source.write("int planar1_unused(int x) { int y; return x; }\n")
    with pytest.raises(CompileError, match="unused variable"):
        CompiledDynamics.load(folder, build_dir=tmp_path / "build")
    assert list((tmp_path / "build").iterdir()) == []


@pytest.mark.parametrize("name, runtime_parameters, drives",
                         [(name, False, False) for name in ROBOTS] + [("wam7", True, False), ("wam7", False, True)])
def test_the_committed_generated_folders_are_up_to_date(name, runtime_parameters, drives):
    """generated/ must be regenerated (python -m gen NAME) whenever the generator changes."""
    assert check(build_model(load(name), runtime_parameters=runtime_parameters, drives=drives), COMMITTED) == []
