"""The documentation site (docs/) stays true and complete:

- every shell transcript (a code block whose lines start with `$ `) runs, command by command, in a
  scratch folder, and prints the output lines the page shows ("..." stands for lines left out);
- every `python -m gen|wamrc ...` line in any code block names a real command with options its
  --help lists; the setup blocks are what CI runs;
- every public module, class and function of gen and wamrc has a docstring (the API reference
  is generated from them);
- the site builds with warnings as errors and nitpicky references, and its Python examples pass
  the doctest builder (slow: `python -m pytest -m slow tests/test_docs.py`; .ci/run builds it too).
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import gen
import wamrc
from gen.__main__ import main as gen_main
from wamrc.__main__ import main as wamrc_main

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(path for path in DOCS.rglob("*.md") if "_build" not in path.parts)
MAINS = {"gen": gen_main, "wamrc": wamrc_main}
BUILD = [sys.executable, "-m", "sphinx", "-W", "-n", "--keep-going", "-q"]
"""The docs' build command (+ -b BUILDER docs OUT): warnings are errors, references are checked."""


def code_blocks(path: Path) -> list[tuple[str, list[str], int]]:
    """(info string, lines, first line number) of every fenced code block of a page."""
    blocks, info, lines, start = [], None, [], 0
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.startswith("```"):
            if info is None:
                info, lines, start = line[3:].strip(), [], number + 1
            else:
                blocks.append((info, lines, start))
                info = None
        elif info is not None:
            lines.append(line)
    return blocks


def transcripts() -> list[tuple[str, list[tuple[str, list[str]]]]]:
    """Every shell transcript of the docs: (page:line, [(command, expected output lines)])."""
    found = []
    for page in PAGES:
        for info, lines, start in code_blocks(page):
            if info not in ("", "console") or not lines or not lines[0].startswith("$ "):
                continue
            steps: list[tuple[str, list[str]]] = []
            for line in lines:
                if line.startswith("$ "):
                    steps.append((line[2:].split("  #")[0].strip(), []))
                else:
                    steps[-1][1].append(line)
            found.append((f"{page.relative_to(DOCS)}:{start}", steps))
    return found


TRANSCRIPTS = transcripts()


def example_robot_data(name: str) -> Path:
    """A file of example-robot-data's robots (installed with the test extras)."""
    import pinocchio

    return Path(pinocchio.__file__).parents[4] / "share" / "example-robot-data" / "robots" / name


def stage_realtime_example(folder: Path) -> None:
    """examples/realtime/ (its sources) and the generated/wam7/ it builds against."""
    shutil.copytree(ROOT / "examples" / "realtime", folder / "examples" / "realtime",
                    ignore=shutil.ignore_patterns("build"))
    shutil.copytree(ROOT / "generated" / "wam7", folder / "generated" / "wam7")


STAGED = {
    "panda.urdf": lambda folder: shutil.copy(example_robot_data("panda_description/urdf/panda.urdf"), folder),
    "examples/realtime": stage_realtime_example,
}
"""What the transcripts naming these use, put into their scratch folder first."""


def test_the_docs_have_transcripts():
    pages = {where.split(":")[0] for where, _ in TRANSCRIPTS}
    assert {"getting-started.md", "bring-your-own-robot.md"} <= pages


def run_transcript(steps: list[tuple[str, list[str]]], folder: Path) -> None:
    """Run each command in `folder`; AssertionError unless it exits 0 and prints the expected
    lines in order (other lines may come between them)."""
    for name, stage in STAGED.items():
        if any(name in command for command, _ in steps):
            stage(folder)
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    for command, expected in steps:
        result = subprocess.run(command, shell=True, cwd=folder, capture_output=True, text=True, timeout=600,
                                env=environment)
        assert result.returncode == 0, f"$ {command}\n{result.stdout}\n{result.stderr}"
        printed = [line.rstrip() for line in result.stdout.splitlines()]
        position = 0
        for line in (line.rstrip() for line in expected if line.strip() != "..."):
            assert line in printed[position:], f"$ {command}: the page shows {line!r}; it printed:\n{result.stdout}"
            position = printed.index(line, position) + 1


@pytest.mark.parametrize("steps", [steps for _, steps in TRANSCRIPTS], ids=[where for where, _ in TRANSCRIPTS])
def test_transcript_runs_and_prints_what_the_page_shows(steps, tmp_path):
    run_transcript(steps, tmp_path)


@pytest.mark.parametrize("steps", [
    [("echo one; echo two", ["two", "one"])],      # out of order
    [("echo one", ["...", "three"])],              # not printed
    [("false", [])],                               # fails
])
def test_a_wrong_transcript_fails(steps, tmp_path):
    with pytest.raises(AssertionError):
        run_transcript(steps, tmp_path)


def test_a_transcript_may_leave_lines_out(tmp_path):
    run_transcript([("echo one; echo two; echo three", ["one", "...", "three"])], tmp_path)


def command_texts(page: Path) -> list[str]:
    """The shell lines of a page's sh/console/plain code blocks (continuation lines joined,
    `$ ` prompts dropped, comments cut) and its inline `python -m ...` code spans."""
    texts = re.findall(r"`(python -m (?:gen|wamrc)\b[^`]*)`", page.read_text())
    for info, lines, _ in code_blocks(page):
        if info not in ("", "sh", "console"):
            continue
        pending = ""
        for line in lines:
            text = pending + line.removeprefix("$ ").split("  #")[0].strip()
            if text.endswith("\\"):
                pending = text[:-1] + " "
                continue
            pending = ""
            texts.append(text)
    return texts


def command_lines() -> dict[tuple[str, ...], set[str]]:
    """Every `python -m gen ...` / `python -m wamrc SUBCOMMAND ...` the docs show:
    {(module, subcommand...): the --options named}."""
    commands: dict[tuple[str, ...], set[str]] = {}
    for page in PAGES:
        for text in command_texts(page):
            for part in text.split("&&"):
                match = re.search(r"python -m ((?:gen|wamrc)(?:\.[a-z_.]+)?)(?![\w.])(.*)", part)
                if not match:
                    continue
                module, rest = match.groups()
                words = rest.split()
                if module == "wamrc" and (not words or words[0].startswith("-") or words[0] == "COMMAND"):
                    continue
                key = (module, words[0].rstrip(":,.;)")) if module == "wamrc" else (module,)
                commands.setdefault(key, set()).update(re.findall(r"--[a-z][a-z-]*", rest))
    return commands


COMMANDS = command_lines()


def test_the_docs_show_the_commands():
    assert {("gen",), ("wamrc", "design"), ("wamrc", "case1"), ("wamrc", "case2"), ("wamrc", "run"),
            ("wamrc", "sweep"), ("wamrc", "identify")} <= set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS), ids=[" ".join(c) for c in sorted(COMMANDS)])
def test_command_in_the_docs_is_real_with_real_options(command, capsys):
    """`python -m MODULE [SUBCOMMAND] --help` exits 0 and lists every option the docs give it."""
    if command[0] in MAINS:
        with pytest.raises(SystemExit) as stop:
            MAINS[command[0]]([*command[1:], "--help"])
        assert stop.value.code == 0
        usage = capsys.readouterr().out
    else:  # another module's own command line, e.g. python -m wamrc.results
        result = subprocess.run([sys.executable, "-m", *command, "--help"], cwd=ROOT, capture_output=True, text=True,
                                timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert result.returncode == 0, result.stderr
        usage = result.stdout
    missing = sorted(option for option in COMMANDS[command] if option not in usage)
    assert not missing, f"{' '.join(command)}: the docs name options its --help does not list: {missing}"


def test_the_setup_commands_are_what_ci_runs():
    page = (DOCS / "getting-started.md").read_text()
    ci, setup = (ROOT / ".ci" / "run").read_text(), (ROOT / ".ci" / "setup").read_text()
    assert "bash .ci/setup && python -m pytest -n 2" in page and "python -m pytest -n 2 -q" in ci
    assert 'pip install -e ".[test]"' in page and 'pip install --quiet -e ".[test]"' in setup


def public_modules() -> list[str]:
    """Every module of gen and wamrc whose dotted name has no part starting with '_' ("__main__" included)."""
    names = ["gen", "wamrc"]
    for package in (gen, wamrc):
        names += [info.name for info in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
    return [name for name in names if not any(part.startswith("_") and part != "__main__"
                                              for part in name.split("."))]


def undocumented(module_name: str) -> list[str]:
    """The module itself, and its public classes, functions and methods defined in it, that have no docstring."""
    module = importlib.import_module(module_name)
    missing = [] if (module.__doc__ or "").strip() else [module_name]
    for name, value in vars(module).items():
        if name.startswith("_") or getattr(value, "__module__", None) != module_name:
            continue
        if inspect.isclass(value) or inspect.isfunction(value):
            if not (value.__doc__ or "").strip():
                missing.append(f"{module_name}.{name}")
        if inspect.isclass(value):
            missing += [f"{module_name}.{name}.{attribute}" for attribute, member in vars(value).items()
                        if not attribute.startswith("_") and inspect.isfunction(member)
                        and not (member.__doc__ or "").strip()]
    return missing


def test_the_api_reference_covers_every_module():
    assert len(public_modules()) > 80
    listed = (DOCS / "api" / "index.md").read_text()
    assert "   gen\n" in listed and "   wamrc\n" in listed and ":recursive:" in listed


@pytest.mark.parametrize("module", public_modules())
def test_every_public_object_has_a_docstring(module):
    assert not undocumented(module), f"no docstring: {undocumented(module)}"


def test_the_docstring_check_sees_a_missing_docstring(tmp_path, monkeypatch):
    (tmp_path / "docless_example.py").write_text('"""A module."""\n\ndef documented():\n    """Yes."""\n\n'
                                                 'def bare():\n    pass\n\nclass Thing:\n    """A thing."""\n'
                                                 '    def method(self):\n        pass\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert undocumented("docless_example") == ["docless_example.bare", "docless_example.Thing.method"]


@pytest.mark.slow
def test_the_site_builds_without_warnings(tmp_path):
    """The one command of docs/conf.py, both builders in turn (they share the autosummary stubs of
    docs/api/_generated): no warning (-W), every internal reference resolves (-n), and the doctest
    builder runs every {testcode}/{doctest} block against its {testoutput}."""
    for builder in ("html", "doctest"):
        result = subprocess.run([*BUILD, "-b", builder, "-d", str(tmp_path / "doctrees"), str(DOCS),
                                 str(tmp_path / builder)], cwd=ROOT, capture_output=True, text=True, timeout=1800,
                                env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert result.returncode == 0, result.stderr[-4000:] + result.stdout[-2000:]
        assert "WARNING" not in result.stderr and "ERROR" not in result.stderr, result.stderr
    assert (tmp_path / "html" / "api" / "_generated" / "wamrc.results.html").is_file()
    assert "0 failures in tests" in (tmp_path / "doctest" / "output.txt").read_text()
