"""`python -m gen` through subprocess: writing (a summary line per file), --check, determinism
across processes, bad robot files (one-line `error: file: field: reason`, exit 2, nothing
written, no traceback), physically odd ones (one `warning:` line each, exit 0; --strict: exit
2, nothing written) and output folders that cannot be written (one line, exit 2)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

import gen.emit
import gen.emit.folder
from gen.__main__ import main
from gen.emit import DEFAULT_QUANTITIES, file_names
from gen.model import EXTENSIONS, FORWARD_DYNAMICS, KINEMATICS, QUANTITIES, TERMS
from gen.robot import load, shipped_robots

ROBOTS = Path(__file__).parent / "robots"

VALID = """\
name = "twolink"
convention = "standard"
gravity = [0.0, -9.81, 0.0]

[[link]]
joint = "revolute"
a = 0.5
alpha = "pi/2"
d = 0.1
theta = 0
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.01, 0.02, 0.02, 0.0, 0.0, 0.0]

[[link]]
joint = "prismatic"
a = 0.0
alpha = 0
d = 0.2
theta = 0
mass = 1.0
com = [0.0, 0.0, -0.1]
inertia = [0.003, 0.003, 0.001, 0.0, 0.0, 0.0]
"""

# (case, text replaced in VALID, replacement, field named, phrase of the reason)
BAD_FILES = [
    ("missing field", "mass = 2.0\n", "", "link[1].mass", "missing"),
    ("wrong type", "a = 0.5", 'a = "half"', "link[1].a", "must be a number, got str"),
    ("unknown joint type", 'joint = "prismatic"', 'joint = "helical"', "link[2].joint", "unknown value 'helical'"),
    ("negative mass", "mass = 1.0", "mass = -1.0", "link[2].mass", "must not be negative"),
    ("indefinite inertia", "[0.01, 0.02, 0.02, 0.0, 0.0, 0.0]", "[0.01, 0.02, 0.02, 0.03, 0.0, 0.0]",
     "link[1].inertia", "not positive semi-definite"),
    ("NaN", "d = 0.1", "d = nan", "link[1].d", "must be finite, got nan"),
    ("overflowing length", "d = 0.1", "d = 1e154", "link[1].d", "must be at most 1e+50 in magnitude"),
    ("bad name", 'name = "twolink"', 'name = "Two-Link"', "name", "not a C identifier"),
]


def run_gen(*args: str | Path, hash_seed: str = "random") -> subprocess.CompletedProcess:
    environment = dict(os.environ, PYTHONHASHSEED=hash_seed)
    return subprocess.run([sys.executable, "-m", "gen", *map(str, args)], capture_output=True, text=True, env=environment)


def test_usage():
    result = run_gen("--help")
    assert result.returncode == 0
    words = " ".join(result.stdout.split())
    assert words.startswith("usage: python -m gen [-h] [--out DIR] [--check] [--runtime-parameters] [--drives] "
                            "[--derivation {recursive,trace}] [--precision {double,float}] [--strict] [--tip LINK] "
                            "[--base LINK] [--lock JOINT=VALUE] [--remove LINK] [--tool LINK] [--convention {standard,modified}] "
                            "[--name NAME] [--exact-right-angles] [--coulomb-width W] [--explain] NAME|FILE")
    assert "exit status: 0 written or up to date; 1 --check found differences; 2 bad robot file" in words


def test_writes_a_robot_file_and_checks_it(tmp_path):
    robot = tmp_path / "twolink.toml"
    robot.write_text(VALID)
    out = tmp_path / "out"
    result = run_gen(robot, "--out", out)
    assert (result.returncode, result.stderr) == (0, "")
    first, *summary = result.stdout.splitlines()
    assert first == f"wrote {out / 'twolink'}"
    assert [line.split()[0] for line in summary] == file_names("twolink")
    for line in summary:
        name, size, unit = line.split()[:3]
        assert (int(size), unit) == ((out / "twolink" / name).stat().st_size, "bytes")
    assert "Operations: " in summary[file_names("twolink").index("twolink_gravity.casadi")]
    assert sorted(p.name for p in (out / "twolink").iterdir()) == sorted(file_names("twolink"))
    result = run_gen(robot, "--out", out, "--check")
    assert (result.returncode, result.stdout) == (0, f"{out / 'twolink'} is up to date\n")
    header = out / "twolink" / "twolink_dynamics.h"
    header.write_text(header.read_text().replace("TWOLINK_NDOF 2", "TWOLINK_NDOF 3"))
    result = run_gen(robot, "--out", out, "--check")
    assert result.returncode == 1
    assert result.stderr.splitlines()[0] == f"stale: {header}"
    robot.write_text(VALID.replace("mass = 1.0", "mass = 1.5"))
    result = run_gen(robot, "--out", out, "--check")
    assert result.returncode == 1
    stale = {line for line in result.stderr.splitlines() if line.startswith("stale: ")}
    geometric = [f"twolink_{quantity}.casadi" for quantity in ("regressor", "base_regressor", *KINEMATICS)]  # massless
    assert stale == {f"stale: {out / 'twolink' / name}" for name in file_names("twolink") if name not in geometric}


def test_check_fails_when_the_folder_is_missing(tmp_path):
    result = run_gen("planar1", "--out", tmp_path, "--check")
    assert result.returncode == 1
    assert result.stderr.splitlines()[0] == f"missing: {tmp_path / 'planar1'}"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flags", [(), ("--runtime-parameters",)], ids=["numeric", "runtime-parameters"])
def test_two_processes_write_identical_bytes(flags, tmp_path):
    """Also across string-hash seeds: nothing may depend on set or dict-of-str iteration order."""
    for out, seed in (("first", "1"), ("second", "2")):
        assert run_gen("wam7", "--out", tmp_path / out, *flags, hash_seed=seed).returncode == 0
    name = "wam7_params" if flags else "wam7"
    first, second = tmp_path / "first" / name, tmp_path / "second" / name
    assert sorted(p.name for p in first.iterdir()) == sorted(file_names(name))
    for path in first.iterdir():
        assert path.read_bytes() == (second / path.name).read_bytes(), path.name


@pytest.mark.parametrize("case, old, new, field, reason", BAD_FILES, ids=[case[0] for case in BAD_FILES])
def test_bad_robot_files_give_one_line_and_exit_2(case, old, new, field, reason, tmp_path):
    assert old in VALID
    robot = tmp_path / "bad.toml"
    robot.write_text(VALID.replace(old, new, 1))
    out = tmp_path / "out"
    result = run_gen(robot, "--out", out)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.startswith(f"error: {robot}: {field}: ") and reason in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not out.exists()


def test_a_missing_robot_file_is_a_one_line_error(tmp_path):
    result = run_gen(tmp_path / "nowhere.toml", "--out", tmp_path / "out")
    assert result.returncode == 2
    assert result.stderr == (f"error: {tmp_path / 'nowhere.toml'}: file: No such file or directory (give a robot "
                             f"file, or a shipped robot: {', '.join(shipped_robots())})\n")


def test_an_output_folder_that_is_a_file_is_a_one_line_error(tmp_path):
    robot = tmp_path / "twolink.toml"
    robot.write_text(VALID)
    not_a_folder = tmp_path / "out"
    not_a_folder.write_text("a file, not a folder\n")
    for out in (not_a_folder, not_a_folder / "sub"):
        result = run_gen(robot, "--out", out)
        assert (result.returncode, result.stdout) == (2, "")
        assert result.stderr.startswith(f"error: {out}: ") and result.stderr.count("\n") == 1
        assert "Traceback" not in result.stderr
    assert not_a_folder.read_text() == "a file, not a folder\n"


def test_permission_denied_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    """Tests may run as root, which chmod cannot stop, so the refusal is simulated where the
    staging folder is created."""
    def refuse(prefix: str, dir: Path) -> str:
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))

    monkeypatch.setattr(gen.emit.folder.tempfile, "mkdtemp", refuse)
    assert main(["planar1", "--out", str(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == (
        "", f"error: {tmp_path}: Permission denied (choose a writable folder with --out DIR)\n")
    assert list(tmp_path.iterdir()) == []


def test_odd_robot_data_warn_and_strict_refuses(tmp_path):
    """A physically inconsistent link (triangle inequality) and a probable unit mistake (gravity
    in cm/s^2): one warning line each, exit 0, the folder written; --strict: the first as the
    one error line, exit 2, nothing written."""
    robot = tmp_path / "twolink.toml"
    robot.write_text(VALID.replace("[0.003, 0.003, 0.001, 0.0, 0.0, 0.0]", "[0.001, 0.001, 0.003, 0.0, 0.0, 0.0]")
                     .replace("[0.0, -9.81, 0.0]", "[0.0, -981.0, 0.0]"))
    result = run_gen(robot, "--out", tmp_path / "out")
    assert result.returncode == 0 and result.stdout.startswith("wrote ")
    assert result.stderr.splitlines() == [
        f"warning: {robot}: gravity: magnitude 981 m/s^2 is not about 9.81 (a unit mistake?)",
        f"warning: {robot}: link[2].inertia: violates the triangle inequality (principal moments "
        "[0.001, 0.001, 0.003]: the largest exceeds the sum of the other two)",
    ]
    result = run_gen(robot, "--out", tmp_path / "strict", "--strict")
    assert (result.returncode, result.stdout) == (2, "")
    assert result.stderr == f"error: {robot}: gravity: magnitude 981 m/s^2 is not about 9.81 (a unit mistake?)\n"
    assert not (tmp_path / "strict").exists()


@pytest.mark.parametrize("path", sorted((ROBOTS / "bad").glob("*.toml")), ids=lambda path: path.stem)
def test_every_bad_fixture_is_one_error_line_and_nothing_written(path, tmp_path, capsys):
    out = tmp_path / "out" / "nested"
    assert main([str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith(f"error: {path}: ") and captured.err.count("\n") == 1
    assert len(captured.err) < len(str(path)) + 400
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("path", sorted((ROBOTS / "odd").glob("*.toml")), ids=lambda path: path.stem)
def test_every_odd_fixture_warns_and_strict_refuses(path, tmp_path, capsys):
    assert main([str(path), "--out", str(tmp_path / "strict"), "--strict"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith(f"error: {path}: ") and captured.err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
    assert main([str(path), "--out", str(tmp_path / "out")]) == 0
    warnings = capsys.readouterr().err.splitlines()
    assert warnings and all(line.startswith(f"warning: {path}: ") for line in warnings)
    singular = any("moves no mass or inertia" in line for line in warnings)  # no forward dynamics then
    quantities = [quantity for quantity in DEFAULT_QUANTITIES if not (singular and quantity in FORWARD_DYNAMICS)]
    assert sorted(p.name for p in (tmp_path / "out" / "odd").iterdir()) == sorted(file_names("odd", quantities))


@pytest.mark.parametrize("kind", ["file", "symlink to a file", "symlink to a folder", "dangling symlink"])
def test_an_output_entry_that_is_not_a_folder_is_refused_before_writing(kind, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    entry, aside = out / "planar1", tmp_path / "aside"
    if kind == "file":
        entry.write_text("a file\n")
    elif kind == "dangling symlink":
        entry.symlink_to(aside)
    else:
        aside.mkdir() if kind.endswith("folder") else aside.write_text("a file\n")
        entry.symlink_to(aside)
    assert main(["planar1", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    what = "a symbolic link" if "symlink" in kind else "not a folder"
    assert captured.err == f"error: {entry}: exists and is {what}; refusing to replace it\n"
    assert os.listdir(out) == ["planar1"] and entry.is_symlink() == ("symlink" in kind)
    assert not aside.exists() or aside.is_file() or list(aside.iterdir()) == []


def test_a_failed_write_leaves_no_output_folder(tmp_path, monkeypatch, capsys):
    """The folders --out names that did not exist are removed again when writing fails."""
    def full_disk(path: Path, data: bytes) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(gen.emit, "_write", full_disk)
    assert main(["planar1", "--out", str(tmp_path / "new" / "out")]) == 2
    assert capsys.readouterr().err.endswith(": No space left on device\n")
    assert list(tmp_path.iterdir()) == []


def test_drives_and_trace_derivation_folders(tmp_path):
    """--drives writes NAME_drives with the friction term (the file gives friction here);
    --derivation trace writes NAME_trace with the thesis' four quantities; --drives on a file
    without drive data is a one-line error (exit 2, nothing written)."""
    robot = ROBOTS / "prismatic_standard.toml"
    result = run_gen(robot, "--drives", "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "prismatic_standard_drives"
    assert sorted(p.name for p in folder.iterdir()) == sorted(file_names(folder.name, [*QUANTITIES, *TERMS, *EXTENSIONS]))
    assert "Regenerate with: python -m gen prismatic_standard.toml --drives" in (folder / f"{folder.name}_dynamics.h").read_text()
    result = run_gen("planar2", "--derivation", "trace", "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "planar2_trace").iterdir()) == sorted(file_names("planar2_trace", QUANTITIES))
    result = run_gen("ur5", "--drives", "--out", tmp_path / "none")
    assert (result.returncode, result.stdout) == (2, "")
    assert result.stderr == (f"error: {load('ur5').source}: link: the drive model (--drives) needs rotor_inertia, "
                             "viscous or coulomb on some link; the file gives none\n")
    assert not (tmp_path / "none").exists()
