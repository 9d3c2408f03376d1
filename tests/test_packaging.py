"""Installed like any Python package: output goes to the working directory, compiled libraries
and generated code the runtime needs go to the per-user cache (never into the installation),
concurrent first uses share one valid cache entry, and bad folders give one line and status 2.

The wheel itself is built, installed into a fresh virtual environment and run from an empty
folder by .ci/wheel-check (it needs the package registry, so it is not a unit test)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import platformdirs
import pytest

import gen
from gen.__main__ import GENERATED_DIR
from gen.__main__ import main as gen_main
from gen.cache import CACHE_VARIABLE, CacheError, cache_dir, cache_root, generator_fingerprint
from gen.emit import emit
from gen.emit.c_code import TEMPLATES_DIR
from gen.emit.folder import compare_folders
from gen.model import build_model
from gen.robot import load
from wamrc.__main__ import main as wamrc_main
from wamrc.dynamics import compiled
from wamrc.dynamics.generated import GeneratedCodeError, find_generated

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "generated"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    """An empty per-user cache of this test."""
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_pyproject_lists_every_package_folder():
    """The package list is explicit (gen.templates is mapped from templates/): a new
    sub-package must be added there, or the wheel would silently lack it."""
    setuptools = PYPROJECT["tool"]["setuptools"]
    found = {".".join(path.parent.relative_to(ROOT).parts)
             for top in ("gen", "wamrc") for path in (ROOT / top).rglob("__init__.py")}
    found |= {"gen.robots", "gen.templates"}
    assert set(setuptools["packages"]) == found
    assert setuptools["package-dir"] == {"gen.templates": "templates"}
    assert TEMPLATES_DIR == ROOT / "templates"


def test_package_data_covers_every_file_the_packages_read():
    """Every non-Python file in gen/, wamrc/ and templates/ matches a package-data pattern."""
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]
    folders = {"gen": ROOT / "gen", "wamrc": ROOT / "wamrc", "gen.templates": ROOT / "templates"}
    for package, folder in folders.items():
        shipped = {path for pattern in patterns[package] for path in folder.glob(pattern)}  # setuptools' globs
        data = {path for path in folder.rglob("*")
                if path.is_file() and path.suffix != ".py" and "__pycache__" not in path.parts}
        assert data <= shipped, f"not in the wheel: {sorted(map(str, data - shipped))}"


def test_the_version_is_written_once():
    project = PYPROJECT["project"]
    assert "version" not in project and project["dynamic"] == ["version"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "gen.__version__"}
    manifest = json.loads((COMMITTED / "wam7" / "manifest.json").read_text())
    assert manifest["generator"]["version"] == gen.__version__


def test_gen_writes_generated_of_the_working_directory(tmp_path, monkeypatch, capsys):
    assert GENERATED_DIR == compiled.GENERATED_DIR == Path("generated")  # where the runtime looks
    monkeypatch.chdir(tmp_path)
    assert gen_main(["planar1"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "wrote generated/planar1"
    assert compare_folders(COMMITTED / "planar1", tmp_path / "generated" / "planar1") == []
    assert gen_main(["planar1", "--check"]) == 0


def test_the_cache_is_platformdirs_or_the_environment_variable(tmp_path, monkeypatch):
    monkeypatch.delenv(CACHE_VARIABLE, raising=False)
    assert cache_root() == Path(platformdirs.user_cache_dir("wamrc"))
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path / "mine"))
    assert cache_dir("compiled") == tmp_path / "mine" / "compiled" and (tmp_path / "mine" / "compiled").is_dir()


def test_a_cache_that_cannot_be_created_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    """A regular file where the cache should be (chmod cannot stop root, a file can)."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder\n")
    monkeypatch.setenv(CACHE_VARIABLE, str(blocker / "cache"))
    with pytest.raises(CacheError, match=rf"^{blocker / 'cache' / 'compiled'}: cannot create the cache directory "
                                         rf"\(Not a directory\); set {CACHE_VARIABLE} to a writable folder$"):
        cache_dir("compiled")
    out = tmp_path / "results"
    with pytest.raises(SystemExit) as stop:
        wamrc_main(["case2", "--duration", "0.01", "--generated", str(COMMITTED / "wam7_params"), "--out", str(out)])
    stderr = capsys.readouterr().err
    assert stop.value.code == 2
    assert stderr == f"python -m wamrc case2: error: {blocker / 'cache' / 'compiled'}: cannot create the cache directory " \
                     f"(Not a directory); set {CACHE_VARIABLE} to a writable folder\n"
    assert not out.exists() and blocker.read_text() == "not a folder\n"


def test_the_cache_of_generated_code_is_keyed_by_the_generators_code(tmp_path, monkeypatch):
    """Code an older generator wrote into the cache (same version number, other code: an upgrade
    or another commit) is never reused: one changed template byte changes the key."""
    from gen.emit import c_code

    templates = tmp_path / "templates"
    shutil.copytree(TEMPLATES_DIR, templates)
    real = generator_fingerprint()
    generator_fingerprint.cache_clear()
    try:
        monkeypatch.setattr(c_code, "TEMPLATES_DIR", templates)
        same = generator_fingerprint()
        generator_fingerprint.cache_clear()
        (templates / "dynamics.c.j2").write_text((templates / "dynamics.c.j2").read_text() + "\n")
        changed = generator_fingerprint()
    finally:
        generator_fingerprint.cache_clear()
    assert same == real and changed != same
    assert same.startswith(f"{gen.__version__}-")


def test_the_runtime_uses_generated_of_the_working_directory(cache, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert find_generated(load("wam7"), runtime_parameters=True) == Path("generated/wam7_params")
    assert capsys.readouterr().err == "" and not cache.exists()


def test_elsewhere_the_runtime_generates_the_code_into_the_cache_once(cache, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    robot = load("wam7")
    folder = find_generated(robot, runtime_parameters=True)
    assert folder == cache / "generated" / f"{generator_fingerprint()}-{robot.sha256[:16]}" / "wam7_params"
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (f"wamrc: no generated/wam7_params in the working directory: generating it from wam7.toml "
                    f"into {folder} (once; later runs reuse it)")
    assert compare_folders(COMMITTED / "wam7_params", folder) == []
    assert find_generated(robot, runtime_parameters=True) == folder
    assert capsys.readouterr().err == ""
    assert sorted(path.name for path in folder.parent.iterdir()) == ["wam7_params"]


BARRIER = """
import pathlib, sys, time
go = pathlib.Path(sys.argv[1])
{setup}
while not go.exists():
    time.sleep(0.001)
{work}
"""


def _run_together(tmp_path: Path, setup: str, work: str, environment: dict[str, str]) -> list[str]:
    """Start two processes that run `setup`, wait for one signal, then run `work` at the same
    moment; return their stdouts."""
    go = tmp_path / "go"
    script = BARRIER.format(setup=setup, work=work)
    processes = [subprocess.Popen([sys.executable, "-c", script, str(go)], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=environment) for _ in range(2)]
    go.touch()
    outputs = [process.communicate(timeout=300) for process in processes]
    for process, (_, stderr) in zip(processes, outputs):
        assert process.returncode == 0, stderr
    return [stdout for stdout, _ in outputs]


def test_two_first_uses_of_the_generated_code_share_one_valid_folder(cache, tmp_path):
    setup = "from gen.robot import load\nfrom wamrc.dynamics.generated import cached_generated\nrobot = load('wam7')"
    work = "print(cached_generated(robot, True))"
    first, second = _run_together(tmp_path, setup, work, dict(os.environ))
    assert first == second
    folder = Path(first.strip())
    assert compare_folders(COMMITTED / "wam7_params", folder) == []
    assert sorted(path.name for path in folder.parent.iterdir()) == ["wam7_params"]  # no staging left


def test_two_first_builds_of_a_library_share_one_valid_file(cache, tmp_path):
    setup = (f"import numpy as np\nfrom wamrc.dynamics.compiled import CompiledDynamics\n"
             f"folder = {str(COMMITTED / 'wam7')!r}")
    work = "dynamics = CompiledDynamics.load(folder)\nprint(dynamics.library_path, *dynamics.gravity(np.ones(7)))"
    outputs = [stdout.split() for stdout in _run_together(tmp_path, setup, work, dict(os.environ))]
    assert outputs[0] == outputs[1]
    library = Path(outputs[0][0])
    assert [path.name for path in (cache / "compiled").iterdir()] == [library.name]  # no partial file left
    from wamrc.dynamics.compiled import CompiledDynamics

    reloaded = CompiledDynamics.load(COMMITTED / "wam7")
    assert reloaded.library_path == library
    np.testing.assert_array_equal(reloaded.gravity(np.ones(7)), np.array(outputs[0][1:], dtype=float))


def _stale_copy(tmp_path: Path, change) -> Path:
    folder = tmp_path / "wam7_params"
    shutil.copytree(COMMITTED / "wam7_params", folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    change(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def _another_robot(tmp_path: Path) -> Path:
    return emit(build_model(load("planar2"), runtime_parameters=True), tmp_path)


def _older_generator(tmp_path: Path) -> Path:
    return _stale_copy(tmp_path, lambda manifest: manifest["generator"].update(version="0.0.1"))


def _another_robot_file(tmp_path: Path) -> Path:
    return _stale_copy(tmp_path, lambda manifest: manifest["robot"].update(sha256="0" * 64))


def _not_json(tmp_path: Path) -> Path:
    folder = _stale_copy(tmp_path, lambda manifest: None)
    (folder / "manifest.json").write_text("{")
    return folder


@pytest.mark.parametrize("make, message", [
    (_another_robot, "{folder}/manifest.json: robot.name: generated for 'planar2', not 'wam7'; generate wam7's "
                     "code with `python -m gen wam7 --runtime-parameters --out DIR` and pass DIR/wam7_params"),
    (_older_generator, "{folder}/manifest.json: generator.version: '0.0.1', but this is gen {version}; "
                       "regenerate with `python -m gen wam7 --runtime-parameters --out {parent}`"),
    (_another_robot_file, "{folder}/manifest.json: robot.sha256: generated from a different version of wam7.toml; "
                          "regenerate with `python -m gen wam7 --runtime-parameters --out {parent}`"),
    (lambda tmp_path: COMMITTED / "wam7", "{folder}/manifest.json: runtime_parameters: false, but the run-time-"
                                          "parameter variant is needed: `python -m gen wam7 --runtime-parameters "
                                          "--out DIR` and pass DIR/wam7_params"),
    (_not_json, "{folder}/manifest.json: not a manifest of `python -m gen` (JSONDecodeError("),
    (lambda tmp_path: tmp_path / "nowhere", "{folder}/manifest.json: missing; generate it with `python -m gen wam7 "
                                            "--runtime-parameters --out DIR` and pass DIR/wam7_params"),
], ids=["another robot", "older generator", "another robot file", "baked parameters", "not JSON", "missing"])
def test_a_wrong_generated_folder_is_a_one_line_error(make, message, tmp_path, cache, capsys):
    folder = make(tmp_path)
    expected = message.format(folder=folder, parent=folder.parent, version=gen.__version__)
    with pytest.raises(GeneratedCodeError) as error:
        find_generated(load("wam7"), runtime_parameters=True, folder=folder)
    assert str(error.value).startswith(expected)
    out = tmp_path / "results"
    with pytest.raises(SystemExit) as stop:
        wamrc_main(["case2", "--duration", "0.01", "--generated", str(folder), "--out", str(out)])
    stderr = capsys.readouterr().err
    assert stop.value.code == 2
    assert stderr.startswith(f"python -m wamrc case2: error: --generated: {expected}") and stderr.count("\n") == 1
    assert not out.exists() and not cache.exists()
