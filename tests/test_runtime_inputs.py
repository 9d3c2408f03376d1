"""The runtime's files and commands against hostile input (issue 22), case by case:

- every reader (experiment, sweep and its base, runs.csv, CSV log, excitation, CSV reference,
  the experiment's robot and controller model, robot files) refuses a FIFO, a directory,
  /dev/zero, a symbolic-link loop and a non-UTF-8 name with one line, without blocking;
  the commands that read them (run, sweep, identify, collect, excite) exit 2 with one line
  and write nothing;
- output stays under --out: names like '../..', absolute paths, NUL or 300 characters are
  refused; a diverging plant writes no MUJOCO_LOG.TXT;
- values a user can type: lo > hi, a negative std, a q of 1e308, a non-physical payload, a
  log header naming column q999999999, case2's baselines' plots; a Cartesian reference's NaN or
  huge radius, a path out of the arm's reach, an unknown plane field, a posture of 100000 angles,
  a period below a sample (each before the inverse kinematics runs);
- runs that tell the truth: an unbounded run and one that reaches a joint limit exit 3 with
  one line (0 with --allow-unbounded), a diverged one exits 3, gains not certified in the loop
  as built warn (exit 2 with --require-as-built), `gains = "design"` with a missing field fails
  before the design; the README's experiment files are bounded (test_readme.py runs them);
- identification: a sign-flipped, zero or mis-scaled torque, q in degrees, a fit the generator
  would refuse, collect at a joint limit.
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import wamrc.design.lmi
from gen.files import write_atomically
from gen.robot import RobotFileError, load
from runtime_files import REASONS, SPECIAL_PATHS, deadline, run_command, special_path, tree
from wamrc.design.stability import Implementation, LoopSpec, computed_torque_radius, sampled_state_matrix
from wamrc.control.gains import RepetitiveGains
from wamrc.experiments import sweep as sweeping
from wamrc.experiments.runner import resolve, simulate
from wamrc.experiments.schema import EXPERIMENTS_DIR, ExperimentError, load_experiment, parse_experiment, safe_name
from wamrc.experiments.verdict import EXIT_UNBOUNDED, certificates, findings
from wamrc.identification.excitation import ExcitationError, FourierExcitation, load_excitation
from wamrc.identification.log import LogError, log_text, read_log
from wamrc.identification.robot_file import FILES_DIR

SHORT = {"duration": 0.2, "reference": {"trajectory": "B"}, "controller": {"law": "rc"}}
SWEEP = 'experiment = "thesis_B_rc"\nduration = 0.2\n[[controller]]\nname = "CT"\nlaw = "ct"\n'
LOG = log_text(np.arange(4) * 1e-3, np.zeros((4, 1)), np.ones((4, 1)))


def excitation_text(offset6: float = 0.0, amplitude: float = 0.0) -> str:
    offsets = (0.0, 0.0, 0.0, 1.0, 0.0, offset6, 0.0)
    return FourierExcitation("wam7", 1.0, offsets, ((amplitude,),) * 7, ((0.0,),) * 7).to_toml("test")


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def resolve_document(document: dict, folder: Path):
    return resolve(parse_experiment(copy.deepcopy(document), folder / "experiment.toml"))


READERS = {
    "experiment": (lambda path, folder: load_experiment(path), ExperimentError, "file"),
    "sweep": (lambda path, folder: sweeping.load_sweep(path), ExperimentError, "file"),
    "sweep's base": (lambda path, folder: sweeping.load_sweep(write(folder, "s.toml", f"experiment = "
                                                                                 f"{json.dumps(str(path))}\n")),
                     ExperimentError, "experiment"),
    "runs.csv": (lambda path, folder: sweeping.read_rows(path), ExperimentError, "file"),
    "log": (lambda path, folder: read_log(path), LogError, "file"),
    "excitation": (lambda path, folder: load_excitation(path), ExcitationError, "file"),
    "CSV reference": (lambda path, folder: resolve_document({**SHORT, "reference": {"csv": str(path), "period": 1.0}},
                                                            folder), ExperimentError, "reference.csv"),
    "reference excitation": (lambda path, folder: resolve_document({**SHORT, "reference": {"excitation": str(path)}},
                                                                   folder), ExperimentError, "reference.excitation"),
    "controller model": (lambda path, folder: resolve_document({**SHORT, "controller": {"model": str(path)}}, folder),
                         ExperimentError, "controller.model"),
    "experiment's robot": (lambda path, folder: resolve_document({**SHORT, "robot": str(path)}, folder),
                           ExperimentError, "robot"),
    "robot file": (lambda path, folder: load(path), RobotFileError, "file"),
}


@pytest.mark.parametrize("reader, kind", [(reader, kind) for reader in READERS for kind in SPECIAL_PATHS
                                          if (reader, kind) != ("sweep's base", "non_utf8_name")])
def test_every_reader_refuses_special_paths_in_one_line(reader, kind, tmp_path):
    """A FIFO, a directory, /dev/zero, a symbolic-link loop, a non-UTF-8 name: one line naming
    the field and the reason, at once (a FIFO or /dev/zero would block or exhaust memory). (A
    sweep file cannot name a non-UTF-8 base: TOML strings are Unicode.)"""
    read, error_type, field = READERS[reader]
    path = special_path(kind, tmp_path)
    with deadline(20), pytest.raises(error_type) as error:
        read(path, tmp_path)
    message = str(error.value)
    assert "\n" not in message and f": {field}: " in message and REASONS[kind] in message, message


COMMANDS = {
    "run": lambda path, out: ("run", path, "--out", out),
    "sweep": lambda path, out: ("sweep", path, "--scheduler", "serial", "--out", out),
    "identify --data": lambda path, out: ("identify", "--robot", "wam7", "--data", path, "--out", out / "id.toml"),
    "identify --robot": lambda path, out: ("identify", "--robot", path, "--data", path, "--out", out / "id.toml"),
    "collect --excitation": lambda path, out: ("collect", "--excitation", path, "--out", out / "run.csv"),
    "excite --robot": lambda path, out: ("excite", "--robot", path, "--out", out / "exc.toml"),
}


@pytest.mark.parametrize("kind", ("fifo", "dev_zero"))
@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_refuses_a_fifo_and_dev_zero_and_writes_nothing(command, kind, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with deadline(60):
        status, stdout, stderr = run_command(*COMMANDS[command](special_path(kind, tmp_path), out))
    assert status == 2 and stderr.count("\n") == 1 and REASONS[kind] in stderr, stderr
    assert stderr.startswith(f"python -m wamrc {command.split()[0]}: error: ") and not list(out.iterdir())


@pytest.mark.parametrize("command", ["excite", "collect", "identify"])
def test_an_output_file_that_is_a_fifo_or_a_folder_is_refused_first(command, tmp_path):
    """The file commands' --out: a FIFO (which an atomic rename would replace: a device or FIFO is
    never replaced) or a folder is one line before any work."""
    for target, reason in ((special_path("fifo", tmp_path), "exists and is a FIFO, not a file"),
                           (tmp_path, "is a folder, not a file")):
        arguments = {"excite": ("excite",), "collect": ("collect", "--excitation", "x.toml"),
                     "identify": ("identify", "--robot", "wam7", "--data", "x.csv")}[command]
        status, _, stderr = run_command(*arguments, "--out", target)
        assert status == 2 and stderr.count("\n") == 1 and reason in stderr, stderr
    with pytest.raises(FileExistsError, match="exists and is a FIFO, not a file to replace"):
        write_atomically(tmp_path / "fifo.toml", "text")


@pytest.mark.parametrize("name, reason", [
    ("../..", "is not a folder name"), ("/etc/elsewhere", "is not a folder name"), ("a\0b", "is not a folder name"),
    ("x" * 300, "must have at most 64 characters"), (".hidden", "is not a folder name"), ("", "non-empty string"),
])
def test_names_that_would_leave_the_output_folder_are_refused(name, reason):
    with pytest.raises(ExperimentError, match=f"experiment.toml: name: .*{reason}"):
        parse_experiment({**SHORT, "name": name}, Path("experiment.toml"))
    assert safe_name(name) == safe_name(safe_name(name)) and "/" not in safe_name(name)


def test_run_writes_only_under_out_and_replaces_its_folder(tmp_path):
    """'../..' is refused before anything is written; a good run replaces OUT/NAME whole (a stale
    file in it is gone) and leaves nothing else, in OUT or beside it."""
    escape = write(tmp_path, "escape.toml", 'name = "../.."\nduration = 0.2\n[reference]\ntrajectory = "B"\n')
    out = tmp_path / "a" / "out"
    status, _, stderr = run_command("run", escape, "--out", out)
    assert status == 2 and stderr.count("\n") == 1 and tree(tmp_path) == {"escape.toml"}
    good = write(tmp_path, "good.toml", 'duration = 0.2\n[reference]\ntrajectory = "B"\n')
    (out / "good").mkdir(parents=True)
    (out / "good" / "stale.txt").write_text("old")
    status, stdout, stderr = run_command("run", good, "--out", out)
    assert status == 0 and stderr == "", stderr
    assert tree(tmp_path) == {"escape.toml", "good.toml", "a", "a/out", "a/out/good",
                              *(f"a/out/good/{name}" for name in ("metrics.json", "metrics.csv", "position.png",
                                                                   "error.png", "nu.png", "torque.png"))}
    document = json.loads((out / "good" / "metrics.json").read_text())
    assert document["verdict"] == {"trusted": True, "findings": []} and document["certificates"]
    assert document["resolved"]["late_from_s"] == pytest.approx(0.15)
    (tmp_path / "file").write_text("")
    status, _, stderr = run_command("run", good, "--out", tmp_path / "file")
    assert status == 2 and "--out: exists and is not a folder" in stderr


@pytest.mark.parametrize("options, text, message", [
    (("--generated", "/nonexistent"), "", "--generated: /nonexistent/manifest.json: missing"),
    (("--engine", "python"), "[imperfections]\nsaturation = true\n", "imperfections.saturation: torque saturation is "
                                                                     "in the C controller only"),
])
def test_run_options_the_rollout_cannot_honour_are_one_line(options, text, message, tmp_path):
    path = write(tmp_path, "e.toml", 'duration = 0.1\n[reference]\ntrajectory = "B"\n' + text)
    status, _, stderr = run_command("run", path, "--out", tmp_path / "out", *options)
    assert status == 2 and stderr.count("\n") == 1 and message in stderr, stderr
    assert tree(tmp_path) == {"e.toml"}


def test_a_diverging_plant_exits_3_in_one_line_and_writes_no_mujoco_log(tmp_path, monkeypatch):
    """The thesis' gains at 4 ms with one sample of delay (issue 22): the certificate of that loop
    warns (radius 1.15), the rollout diverges: exit 3 and, with --require-as-built, exit 2 before
    it runs. MuJoCo's own warning (and its MUJOCO_LOG.TXT in the working directory) is silenced."""
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, "slow.toml", 'duration = 1.0\nsample_time = 0.004\n[reference]\ntrajectory = "B"\n'
                                        '[controller]\nlaw = "rc"\n[imperfections]\nactuator_delay = 1\n')
    status, _, stderr = run_command("run", path, "--out", tmp_path / "out")
    lines = stderr.splitlines()
    assert status == EXIT_UNBOUNDED and len(lines) == 2, stderr
    assert lines[0].startswith(f"python -m wamrc run: warning: {path}: controller.gains: RC (KP = -8900")
    assert "spectral radius 1.151501 in the loop as built (Ts = 0.004 s, latency 1 sample" in lines[0]
    assert lines[1].startswith("python -m wamrc run: unbounded: slow: MuJoCo reported bad accelerations")
    assert tree(tmp_path) == {"slow.toml"}
    status, _, stderr = run_command("run", path, "--out", tmp_path / "out", "--require-as-built")
    assert status == 2 and stderr.count("\n") == 1 and "(--require-as-built)" in stderr


def test_a_run_at_a_joint_limit_exits_3_unless_allowed(tmp_path):
    """Joint 6 held at its upper limit (1.6 rad): the verdict names it in one line, exit 3; with
    --allow-unbounded the same line is a warning and the exit 0; metrics.json records it."""
    offsets = ", ".join(f'{{ period = 1.0, offset = {o} }}' for o in (0, 0, 0, 0, 0, 1.6, 0))
    path = write(tmp_path, "limit.toml", f'duration = 0.3\n[reference]\njoint = [{offsets}]\n[controller]\nlaw = "ct"\n')
    for flags, status, word in (((), EXIT_UNBOUNDED, "unbounded"), (("--allow-unbounded",), 0, "warning")):
        code, stdout, stderr = run_command("run", path, "--out", tmp_path / "out", *flags)
        assert code == status and stderr == (f"python -m wamrc run: {word}: limit: joint 6 at its position limit for "
                                             f"300 samples (exit {status})\n"), stderr
        assert "verdict: joint 6 at its position limit for 300 samples" in stdout
    document = json.loads((tmp_path / "out" / "limit" / "metrics.json").read_text())
    assert document["verdict"]["findings"] == ["joint 6 at its position limit for 300 samples"]
    assert document["summary"]["joint_limit_samples"] == 300


def test_an_unbounded_rollout_is_named_by_its_peak_error():
    """findings() reads the steady-state peak error against BOUND (and the supervisor's fault)."""
    rollout = simulate(resolve(parse_experiment({**SHORT, "duration": 0.1})))
    assert findings(rollout) == []
    rollout.q[-1, 2] += 0.5  # a 0.5 rad error at the last sample
    assert findings(rollout) == ["not bounded: steady-state peak |e| = 0.5 rad >= 0.1 rad (from 0.05 s)"]
    rollout.info["fault"] = 4
    assert findings(rollout)[0] == "the controller's supervisor latched fault 4"


def test_the_summary_reports_the_window_after_the_learning_transient():
    """e_late and e_peak_late are the steady window's second half: from 38.5 s of a 60 s run whose
    steady window starts at 17 s; here 0.15 s of a 0.2 s run (steady from 0.1 s)."""
    rollout = simulate(resolve(parse_experiment(SHORT)))
    summary = rollout.summary()
    assert rollout.late_from == pytest.approx(0.15)
    late = int(round(0.15 / 1e-3))
    assert summary["e_late"] == pytest.approx(np.abs(rollout.error[late:]).sum() * 1e-3, rel=1e-12)
    assert summary["e_peak_late"] == np.abs(rollout.error[late:]).max()


def test_certificates_name_the_loop_as_built_of_each_gain_set():
    """Per distinct gain set: the RC's sampled check and CT's error loop in the experiment's own
    loop (1 ms, exact velocity: the thesis' gains certified)."""
    spec = parse_experiment({**SHORT, "controller": {"law": ["rc", "ct", "ct", "ct", "ct", "ct", "ct"]}})
    rc, ct = certificates(resolve(spec))
    assert (rc.law, rc.joints, ct.law, ct.joints) == ("rc", (1,), "ct", (2, 3, 4, 5, 6, 7))
    assert rc.stable and ct.stable and rc.radius == pytest.approx(0.999777, abs=1e-6)


@pytest.mark.parametrize("kp, kd, implementation", [
    (64.0, 16.0, Implementation.thesis()), (11280.0, 303.0, Implementation(sample_time=1e-3)),
    (11280.0, 303.0, Implementation(latency=1, velocity="exact", sample_time=4e-3)),
    (11280.0, 303.0, Implementation(latency=2, velocity="filtered", velocity_cutoff=100.0, sample_time=2e-3)),
])
def test_computed_torques_radius_is_an_eigenvalue_of_the_sampled_loop(kp, kd, implementation):
    """CT's error loop is the repetitive loop's without its repetitive element (Krc = 0, KP = -KP,
    KD = -KD): its radius is the largest modulus of the dense state matrix's eigenvalues away from
    the decoupled RC memory (wamrc.design.stability.sampled_state_matrix, an independent build)."""
    ts = implementation.sample_time or 1e-3
    loop = LoopSpec(wc=20 * math.pi, delay=40 * ts, sample_time=ts)
    matrix = sampled_state_matrix(RepetitiveGains(-kp, -kd, 0.0), loop, implementation).toarray()
    eigenvalues = np.linalg.eigvals(matrix)
    radius = computed_torque_radius(kp, kd, ts, implementation)
    assert np.min(np.abs(np.abs(eigenvalues) - radius)) <= 1e-9


def test_design_with_a_missing_field_fails_before_the_design(monkeypatch):
    """gains = "design" on a robot file without efforts, with saturation: the missing effort is
    named at once; the LMI is never called. A bad design option likewise."""
    def never(*args, **kwargs):
        raise AssertionError("the LMI ran")

    monkeypatch.setattr(wamrc.design.lmi, "design_gains", never)
    document = {**SHORT, "robot": "planar2",
                "reference": {"joint": [{"period": 1.0, "amplitude": 0.1}, {"period": 1.0}]},
                "controller": {"law": "rc", "gains": "design", "design": {"method": "as-built"}},
                "imperfections": {"saturation": True}}
    with pytest.raises(ExperimentError, match="imperfections.saturation: link.1..effort is missing in planar2.toml"):
        resolve(parse_experiment(document))
    document["imperfections"] = {"encoder_counts": 4096}
    with pytest.raises(ExperimentError, match="imperfections.encoder_counts: link.1..transmission is missing"):
        resolve(parse_experiment(document))
    document["imperfections"], document["controller"]["design"] = {}, {"method": "as-built", "input_weight": 1e-4,
                                                                        "beta": 100.0}
    with pytest.raises(ExperimentError, match="controller.gains: design: beta: beta L = "):
        resolve(parse_experiment(document))


@pytest.mark.parametrize("change, message", [
    ({"reference": {"joint": [{"period": 1.0, "offset": 1e308}] * 2}}, "offset: must be at most 1e+50 in magnitude"),
    ({"reference": {"joint": [{"period": 1.0, "offset": 1e40}] * 2}}, "reference: joint 1 reaches 1e+40 at t = 0 s, "
                                                                      "beyond 10000 rad or m"),
    ({"reference": {"joint": [{"period": 1e-300, "amplitude": 1.0}] * 2}}, "reference: its values overflow"),
    ({"reference": {"joint": [{"period": 1.0, "offset": 10 ** 400}] * 2}}, "offset: must be at most 1e+50 in "
                                                                           "magnitude, got an integer of 401 digits"),
    ({"reference": {"joint": [{"period": 1.0, "harmonics": [[10 ** 9, 1.0, 0.0]]}] * 2}}, "k must be an integer"),
    ({"duration": 1e6}, "duration: 1e+06 s at 0.001 s is 1e+09 samples of 2 joints, more than"),
    ({"reference": {"joint": [{"period": 1e6}] * 2}}, "reference.period: L_Ref = 1e+06 s gives the RC a delay of "
                                                       "1e+09 samples, more than the 20000"),
    ({"imperfections": {"actuator_delay": 2 ** 40}}, "actuator_delay: must be at most 1000"),
    ({"imperfections": {"payload": {"mass": 1.0, "inertia": [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]}}},
     "payload.inertia: violates the triangle inequality"),
    ({"imperfections": {"payload": {"mass": 1.0, "inertia": [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]}}},
     "payload.inertia: not positive semi-definite"),
    ({"controller": {"law": "rc", "gains": "design", "design": {"method": "as built"}}},
     "controller.gains: design: method: 'as built' is not one of"),
])
def test_values_a_user_can_type_are_one_line(change, message):
    """The issue's tracebacks, now one line each (on planar2: no joint limits to stop a 1e308 q)."""
    document = {**SHORT, "robot": "planar2", "reference": {"joint": [{"period": 1.0}, {"period": 1.0}]}, **change}
    with pytest.raises(ExperimentError) as error:
        resolve(parse_experiment(document, Path("bad.toml")))
    assert message in str(error.value) and "\n" not in str(error.value), str(error.value)


def test_a_non_physical_payload_in_a_sweep_is_refused_before_any_run(tmp_path):
    sweep = write(tmp_path, "payload.toml", SWEEP + '[sample]\n"payload.com" = { normal = [0.0, 0.1] }\n'
                                                   '[imperfections.payload]\nmass = 1.0\n'
                                                   'inertia = [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]\n')
    status, _, stderr = run_command("sweep", sweep, "--scheduler", "serial", "--out", tmp_path / "out")
    assert status == 2 and stderr.count("\n") == 1 and "imperfections.payload.inertia: violates" in stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sample, message", [
    ('period_mismatch = { uniform = [0.2, 0.1] }', "sample.period_mismatch.uniform: needs two finite numbers lo <= hi"),
    ('period_mismatch = { normal = [0.0, -0.1] }', "sample.period_mismatch.normal: needs a standard deviation >= 0"),
    ('period_mismatch = { normal = [0.0, 1.0] }', "(CT) draws imperfections.period_mismatch: must be at"),
    ('description = { uniform = [0, 1] }', "sample.description: cannot be sampled"),
    ('"payload.mass" = { uniform = [1e400, 1] }', "sample.payload.mass.uniform[0]: must be a finite number, got inf"),
])
def test_sweep_distributions_are_checked_before_any_run(sample, message, tmp_path):
    sweep = write(tmp_path, "sweep.toml", SWEEP + "[sample]\n" + sample + "\n")
    status, _, stderr = run_command("sweep", sweep, "--runs", "3", "--scheduler", "serial", "--out", tmp_path / "out")
    assert status == 2 and stderr.count("\n") == 1 and message in stderr, stderr
    assert not (tmp_path / "out").exists()


def test_a_constant_uniform_draw_with_a_negative_zero_is_a_constant(tmp_path):
    """uniform = [0.0, -0.0] (found by the fuzz: numpy's uniform refuses high - low = -0.0)."""
    sweep = sweeping.load_sweep(write(tmp_path, "zero.toml", SWEEP + "[sample]\nposition_noise = { uniform = "
                                                                     "[0.0, -0.0] }\n"))
    work = sweeping.tasks(sweep, 2, 0)
    sweeping.check_draws(sweep, work)
    assert {document["imperfections"]["position_noise"] for document, *_ in work} == {0.0}


def test_a_sweep_resumes_past_a_torn_last_row_and_refuses_a_foreign_one(tmp_path):
    sweep = sweeping.load_sweep(write(tmp_path, "small.toml", SWEEP))
    out = tmp_path / "out"
    rows = sweeping.run_sweep(sweep, 2, 0, out, "serial")
    text = (out / "runs.csv").read_text()
    (out / "runs.csv").write_text(text[:-20])  # the last row cut short, as by a kill mid-write
    assert len(sweeping.read_rows(out / "runs.csv")) == 1
    assert repr(sweeping.run_sweep(sweep, 2, 0, out, "serial")) == repr(rows)
    (out / "runs.csv").write_text(text + "not,a,row,of,this,sweep\n")
    with pytest.raises(ExperimentError, match=r"runs.csv: line 4: not a row of this sweep"):
        sweeping.run_sweep(sweep, 2, 0, out, "serial")


def test_shipped_names_are_listed_and_run_lists_only_experiments():
    status, stdout, _ = run_command("run", "--help")
    assert status == 0 and "thesis_B_rc" in stdout and "sweep_wam_b" not in stdout
    status, _, stderr = run_command("run", "sweep_wam_b")
    assert status == 2 and "is a shipped sweep file, not an experiment: run it with python -m wamrc sweep" in stderr
    status, _, stderr = run_command("run", "thesis_C")
    shipped = ", ".join(sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml") if not p.stem.startswith("sweep_")))
    assert status == 2 and f"No such file or directory (give an experiment file, or a shipped one: {shipped})" in stderr
    status, _, stderr = run_command("collect", "--robot", "wam8", "--excitation", "x.toml", "--out", "never.csv")
    assert status == 2 and "No such file or directory (give a robot file, or a shipped robot: panda" in stderr


@pytest.mark.parametrize("controller", ["pd", "ct-rc"])
def test_case2_plots_its_baselines(controller, tmp_path):
    status, _, stderr = run_command("case2", "--controller", controller, "--duration", "0.05", "--out", tmp_path)
    assert status == 0 and stderr == "", stderr
    assert (tmp_path / f"A_{controller}_D0_d0=0_d1=0" / "torque.png").stat().st_size > 0


def test_a_log_header_naming_a_huge_joint_is_refused_at_once(tmp_path):
    path = write(tmp_path, "huge.csv", LOG.replace("t,q1,tau1", "t,q1,tau1,q999999999"))
    with deadline(5), pytest.raises(LogError, match="header: column 'q999999999': at most 256 joints"):
        read_log(path)


def test_a_diverging_collection_and_options_are_one_line(tmp_path):
    """Bad options are one line and exit 2; a collection whose loop diverges (CT at KP = 1e9 s^-2
    sampled at 1 kHz) is one `unbounded` line and exit 3, like `run`; nothing is written."""
    excitation = write(tmp_path, "exc.toml", excitation_text())
    status, _, stderr = run_command("collect", "--excitation", excitation, "--out", tmp_path / "o.csv",
                                    "--periods", "1", "--kp", "1e9", "--kd", "1e5")
    assert status == EXIT_UNBOUNDED and stderr.count("\n") == 1, stderr
    assert stderr.startswith(f"python -m wamrc collect: unbounded: {tmp_path / 'o.csv'}: MuJoCo reported bad "
                             "accelerations") and stderr.endswith("nothing written (exit 3)\n")
    for option in (("--periods", "1000000000"), ("--position-noise", "-1"), ("--kp", "nan"), ("--seed", "-1")):
        status, _, stderr = run_command("collect", "--excitation", excitation, "--out", tmp_path / "o.csv", *option)
        assert status == 2 and stderr.count("\n") == 1, (option, stderr)
    status, _, stderr = run_command("collect", "--excitation", excitation, "--out", tmp_path)
    assert status == 2 and "--out: is a folder, not a file" in stderr
    assert tree(tmp_path) == {"exc.toml"}


def test_collect_warns_when_a_joint_reaches_its_limit(tmp_path):
    """The excitation holds joint 6 at its upper limit: one warning line names the joint, the log is
    written (the user decides)."""
    excitation = write(tmp_path, "limit.toml", excitation_text(offset6=1.6))
    status, _, stderr = run_command("collect", "--excitation", excitation, "--out", tmp_path / "run.csv",
                                    "--periods", "1")
    assert status == 0 and stderr.count("\n") == 1, stderr
    assert stderr.startswith(f"python -m wamrc collect: warning: {tmp_path / 'run.csv'}: joint 6 at its position "
                             "limit for ")
    assert "the logged torque lacks the limit's" in stderr and (tmp_path / "run.csv").is_file()


def test_excite_refuses_what_would_exhaust_memory(tmp_path):
    for option, message in ((("--harmonics", "1000"), "--harmonics: 1000 harmonics of 7 joints make a constraint "
                                                       "matrix of"), (("--period", "1e308"), "--period: at most"),
                            (("--seed", "-3"), "--seed: must be")):
        status, _, stderr = run_command("excite", "--out", tmp_path / "exc.toml", *option)
        assert status == 2 and stderr.count("\n") == 1 and message in stderr, stderr
    assert tree(tmp_path) == set()


@pytest.mark.parametrize("arguments, message", [
    (("--period", "1e308"), "delay: L / Ts = inf samples, more than the 20000"),
    (("--sample-time", "1e-300"), "more than the 20000 the sampled check handles"),
    (("--latency", "100000000"), "latency: 100000000 must be a whole number of samples from 0 to 1000"),
    (("--gains=1e308,1,1",), "gains: "),
])
def test_design_values_are_one_line(arguments, message):
    status, _, stderr = run_command("design", *arguments)
    assert status == 2 and stderr.count("\n") == 1 and message in stderr, stderr


# ---------------------------------------------------------------- identification


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    """8 s of the simulated WAM with friction (MuJoCo's inverse dynamics, 0.5 % torque noise), and
    the same data as a user might get them wrong: one torque column sign-flipped, all zero on one
    joint, in mN m, q in degrees."""
    from wamrc.identification.synthetic import fourier_trajectory, mujoco_torque

    robot = load(FILES_DIR / "wam7_friction.toml")
    t, q, qd, qdd = fourier_trajectory(robot, 8.0, 1000.0, 3)
    tau = mujoco_torque(robot, q, qd, qdd)
    tau += np.random.default_rng(1).normal(size=tau.shape) * 0.005 * np.array([link.effort for link in robot.links])
    folder = tmp_path_factory.mktemp("logs")
    flipped, zero = tau.copy(), tau.copy()
    flipped[:, 2] *= -1.0
    zero[:, 5] = 0.0
    cases = {"good": (q, tau), "flipped": (q, flipped), "zero": (q, zero), "mNm": (q, 1000.0 * tau),
             "degrees": (np.degrees(q), tau)}
    return {name: write(folder, f"{name}.csv", log_text(t, q_, tau_, None)) for name, (q_, tau_) in cases.items()}


def identify_command(log: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    return run_command("identify", "--robot", "wam7_friction", "--data", log, "--out", out, *extra)


@pytest.mark.parametrize("case, phrase", [
    ("flipped", "tau3: the torque does not fit a physical model: the identified file leaves 1"),
    ("zero", "tau6: zero in every sample: nothing to fit"),
])
def test_identify_refuses_what_it_cannot_honestly_fit(case, phrase, logs, tmp_path):
    """A sign-flipped column is not "not excited": only physically impossible parameters fit it (the
    identified file explains none of that joint's torque: 116 %, least squares 54 %), with a warning
    naming the sign; a zero column is refused before the fit. Exit 2, nothing written."""
    status, _, stderr = identify_command(logs[case], tmp_path / "id.toml")
    errors = [line for line in stderr.splitlines() if ": error: " in line]
    assert status == 2 and len(errors) == 1 and phrase in errors[0] and "excite" not in errors[0], stderr
    assert all(": warning: " in line for line in stderr.splitlines() if line not in errors)
    if case == "flipped":
        assert "tau3: correlation -1.00 with the robot file's torque on this motion (a sign-flipped column?)" in stderr
    assert tree(tmp_path) == set()


def test_identify_warns_of_q_in_degrees(logs, tmp_path):
    """q in degrees: one warning per joint outside its limits, one per joint whose torque least
    squares cannot fit; the file is written (the fit is honest, if poor)."""
    status, _, stderr = identify_command(logs["degrees"], tmp_path / "id.toml")
    lines = stderr.splitlines()
    assert status == 0 and all(": warning: " in line for line in lines), stderr
    assert sum("(degrees, or another zero?)" in line for line in lines) == 7
    assert "least squares leaves" in stderr and (tmp_path / "id.toml").is_file()


def test_identify_warns_of_torque_in_another_unit_and_fits(logs, tmp_path):
    status, stdout, stderr = identify_command(logs["mNm"], tmp_path / "id.toml")
    assert status == 0 and "wrote" in stdout
    assert stderr.count("\n") == 7 and "tau1: RMS " in stderr and "another unit (mN m?)" in stderr, stderr
    status, _, stderr = identify_command(logs["good"], tmp_path / "good.toml")
    assert status == 0 and stderr == "", stderr


def test_identify_never_writes_a_file_the_generator_refuses(logs, tmp_path, monkeypatch):
    """A rotor inertia the SDP left at -1e-12 of the largest (its solver's tolerance) is written as
    0; one at -0.1 (the generator would refuse it; the fit check, which would refuse it first,
    relaxed) is an error, nothing written."""
    import wamrc.identification.identify as identify

    original = identify.consistent_estimate

    def with_rotor_inertia(value):
        def estimate(*args, **kwargs):
            pi = original(*args, **kwargs)
            pi[70 + 6] = value * np.abs(pi[70:77]).max()  # link 7's rotor inertia
            return pi
        return estimate

    monkeypatch.setattr(identify, "consistent_estimate", with_rotor_inertia(-1e-12))
    status, _, stderr = identify_command(logs["good"], tmp_path / "id.toml")
    assert status == 0 and load(tmp_path / "id.toml").links[6].rotor_inertia == 0.0
    monkeypatch.setattr(identify, "consistent_estimate", with_rotor_inertia(-0.1))
    status, _, stderr = identify_command(logs["good"], tmp_path / "never.toml", "--max-residual", "100")
    assert status == 2 and stderr.count("\n") == 1, stderr
    assert "never.toml: link[7].rotor_inertia: the identified parameters are not a valid robot file (must not be " \
           "negative" in stderr and not (tmp_path / "never.toml").exists()
    os.remove(tmp_path / "id.toml")


CARTESIAN = ('duration = 0.2\n[reference.cartesian]\nshape = "circle"\ncenter = [0.669, 0.0, 0.258]\nradius = 0.1\n'
             'normal = [1.0, 0.0, 0.0]\nperiod = 1.0\nposture = [0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0]\n'
             '[controller]\nlaw = "ct"\n')


@pytest.mark.parametrize("line, message", [
    ("radius = nan", "reference.cartesian.radius: must be a finite number, got nan"),
    ("radius = -inf", "reference.cartesian.radius: must be a finite number"),
    ("radius = 1e308", "reference.cartesian.radius: must be at most 1e+50 in magnitude"),
    ("radius = 0.0", "reference.cartesian.radius: must be positive"),
    ("radius = 1e40", "reference.cartesian: the path comes 1e+40 m from the base, beyond the 0.9568 m"),
    (f"center = [{10 ** 400}, 0.0, 0.0]", "reference.cartesian.center[0]: must be at most 1e+50 in magnitude, got "
                                           "an integer of 401 digits"),
    ("center = [1e49, 0.0, 0.0]", "reference.cartesian: the path comes 1e+49 m from the base"),
    ('center = ["x", 0.0, 0.0]', "reference.cartesian.center[0]: must be a finite number, got 'x'"),
    ("normal = [0.0, 0.0, 0.0]", "reference.cartesian.normal: must not be zero"),
    ("normal = [0.0, nan, 1.0]", "reference.cartesian.normal[1]: must be a finite number"),
    ('plane = "xy"', "reference.cartesian.plane: unknown field"),
    ('shape = "spiral"', "reference.cartesian.shape: unknown value 'spiral'"),
    ("shape = 3", "reference.cartesian.shape: unknown value 3"),
    ("period = 1e-300", "reference.cartesian.period: 1e-300 s is shorter than one sample (0.001 s)"),
    ("period = 1.0005", "reference.cartesian.period: L_Ref = 1.0005 s is not a whole number of samples"),
    ("period = 1e6", "reference.cartesian.period: L_Ref = 1e+06 s gives the RC a delay of 1e+09 samples"),
    ("posture = [0.0, nan, 0.0, 1.5, 0.0, 0.9, 0.0]", "reference.cartesian.posture[1]: must be a finite number"),
    (f"posture = [{', '.join(['0.0'] * 100_000)}]", "reference.cartesian.posture: needs 7 joint angles, got 100000"),
    ("posture = [0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 1e40]", "posture: joint 7: 1e+40 is beyond 10000 rad or m"),
    ("posture = [0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 3.5]", "posture: joint 7: 3.5 rad is outside its limits"),
])
def test_hostile_cartesian_references_are_one_line_before_the_inverse_kinematics(line, message, tmp_path, monkeypatch):
    """[reference.cartesian] values a user can type: one line naming the field, before the
    inverse kinematics runs (each replaces the line of the good file with the same key, or is
    added)."""
    import wamrc.experiments.cartesian

    def never(*args, **kwargs):
        raise AssertionError("the inverse kinematics ran")

    monkeypatch.setattr(wamrc.experiments.cartesian, "joint_reference", never)
    key = line.split(" =")[0]
    lines = [text for text in CARTESIAN.splitlines() if not text.startswith(f"{key} =")]
    lines.insert(lines.index("[reference.cartesian]") + 1, line)
    path = write(tmp_path, "hostile.toml", "\n".join(lines) + "\n")
    with deadline(60), pytest.raises(ExperimentError) as error:
        resolve(load_experiment(path))
    assert message in str(error.value) and "\n" not in str(error.value), str(error.value)


def test_run_refuses_a_hostile_cartesian_reference_with_exit_2_and_writes_nothing(tmp_path):
    path = write(tmp_path, "hostile.toml", CARTESIAN.replace("radius = 0.1", "radius = nan"))
    status, _, stderr = run_command("run", path, "--out", tmp_path / "out")
    assert status == 2 and stderr.count("\n") == 1, stderr
    assert stderr.startswith("python -m wamrc run: error: ") and "reference.cartesian.radius: must be a finite" in stderr
    assert tree(tmp_path) == {"hostile.toml"}
