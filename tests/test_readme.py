"""The README stays true: its Python examples run, and its shell snippets name real commands."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PYTHON_BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)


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
