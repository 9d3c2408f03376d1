"""The README stays true: its Python examples run, and its shell snippets name real commands
with options those commands have."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from gen.__main__ import main as gen_main
from wamrc.__main__ import main as wamrc_main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PYTHON_BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)
MAINS = {"gen": gen_main, "wamrc": wamrc_main}


def shell_commands() -> dict[tuple[str, ...], set[str]]:
    """Every `python -m gen ...` / `python -m wamrc SUBCOMMAND ...` line of the README's shell and
    plain code blocks (continuation lines joined): {(module, subcommand...): the --options named}."""
    commands: dict[tuple[str, ...], set[str]] = {}
    fence, pending = None, ""
    for line in README.splitlines():
        if line.startswith("```"):
            fence = line[3:].strip() if fence is None else None
            continue
        if fence not in ("", "sh"):
            continue
        text = pending + line.split("  #")[0].strip()
        if text.endswith("\\"):
            pending = text[:-1] + " "
            continue
        pending = ""
        match = re.match(r"python -m (gen|wamrc)\b(.*)", text)
        if match:
            module, rest = match.groups()
            words = rest.split()
            key = (module,) if module == "gen" else (module, words[0])
            commands.setdefault(key, set()).update(re.findall(r"--[a-z][a-z-]*", rest))
    return commands


COMMANDS = shell_commands()


def test_the_readme_shows_the_commands():
    assert {("gen",), ("wamrc", "case2"), ("wamrc", "excite"), ("wamrc", "collect"), ("wamrc", "identify")} <= set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS), ids=[" ".join(c) for c in sorted(COMMANDS)])
def test_shell_snippet_is_a_real_command_with_real_options(command, capsys):
    """`python -m MODULE [SUBCOMMAND] --help` exits 0 and lists every option the README gives it."""
    with pytest.raises(SystemExit) as stop:
        MAINS[command[0]]([*command[1:], "--help"])
    assert stop.value.code == 0
    usage = capsys.readouterr().out
    missing = sorted(option for option in COMMANDS[command] if option not in usage)
    assert not missing, f"{' '.join(command)}: the README names options its --help does not list: {missing}"


def test_the_readme_has_python_examples():
    assert len(PYTHON_BLOCKS) >= 2


@pytest.mark.parametrize("source", PYTHON_BLOCKS, ids=[f"block{i}" for i in range(len(PYTHON_BLOCKS))])
def test_python_example_runs(source):
    result = subprocess.run([sys.executable, "-c", source], cwd=ROOT, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr


def test_the_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/setup && python -m pytest -n 2" in README
    assert "bash .ci/setup" in ci and "python -m pytest -n 2" in ci


EXPERIMENT_BLOCKS = [block for block in re.findall(r"```toml\n(.*?)```", README, flags=re.DOTALL)
                     if "\n[reference]" in block]


def test_the_readme_has_experiment_files():
    assert EXPERIMENT_BLOCKS


@pytest.mark.parametrize("text", EXPERIMENT_BLOCKS, ids=[f"experiment{i}" for i in range(len(EXPERIMENT_BLOCKS))])
def test_readme_experiment_runs_bounded(text, tmp_path):
    """Each experiment file of the README, run verbatim (`python -m wamrc run`): bounded, no joint at
    its limit, its gains certified in its loop as built (no warning), exit 0."""
    path = tmp_path / "example.toml"
    path.write_text(text)
    result = subprocess.run([sys.executable, "-m", "wamrc", "run", str(path), "--out", str(tmp_path / "out")],
                            cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    assert "verdict: bounded, no joint at its limit" in result.stdout
