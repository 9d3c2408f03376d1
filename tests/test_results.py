"""The docs' results files (docs/results/*.json, wamrc/results.py) are current: of today's schema,
written by the current generator when they are figures of generated code, each shown by a page,
and equal to what their command writes now."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gen.cache import generator_fingerprint
from wamrc import results

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FILES = sorted((DOCS / "results").glob("*.json"))
PAGES = [path for path in DOCS.rglob("*.md") if "_build" not in path.parts]
SHOWN = {match for page in PAGES for match in re.findall(r"```\{results-table\} (\S+)", page.read_text())}


def test_there_are_results_files():
    assert FILES and "results/operations.json" in SHOWN


@pytest.mark.parametrize("path", FILES, ids=[path.name for path in FILES])
def test_results_file_is_current(path):
    """Fails when the file's schema is not the current one, or when it holds figures of generated
    code written by another generator than this checkout's (rewrite it with its command)."""
    assert results.problems(path) == []


@pytest.mark.parametrize("path", FILES, ids=[path.name for path in FILES])
def test_results_file_is_shown_by_a_page(path):
    assert path.relative_to(DOCS).as_posix() in SHOWN


def test_every_results_table_of_the_docs_exists():
    assert all((DOCS / shown).is_file() for shown in SHOWN), SHOWN


def test_operation_counts_are_what_the_generated_folders_record():
    data = results.read(DOCS / "results" / "operations.json")
    assert data["command"] == "python -m wamrc.results operations"
    assert data["rows"] == results.operation_rows(ROOT / "generated")
    assert ["wam7", "inverse_dynamics", 360, 288, 0, 6, 6] in data["rows"]


def test_the_operation_table_has_every_function_a_manifest_records():
    """No function of a generated folder is left out of the table (results.FUNCTIONS covers them)."""
    for manifest in (ROOT / "generated").glob("*/manifest.json"):
        assert set(json.loads(manifest.read_text())["operations"]) <= set(results.FUNCTIONS), manifest


def written(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "table.json"
    results.write(path, command="python -m example", title="An example", columns=["a", "b"], rows=[[1, 2.5]],
                  generated_code=True)
    data = json.loads(path.read_text())
    for key, value in changes.items():
        section, _, field = key.partition("__")
        if field:
            data[section][field] = value
        else:
            data[section] = value
    path.write_text(json.dumps(data))
    return path


def test_a_file_written_now_is_current_and_says_where_it_came_from(tmp_path):
    path = written(tmp_path)
    assert results.problems(path) == []
    header = results.read(path)["header"]
    assert header["generator"] == generator_fingerprint() and header["machine"]["cores"] >= 1
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", header["commit"]) and header["date"].endswith("+00:00")
    line = results.provenance(results.read(path))
    assert "`python -m example`" in line and header["commit"][:12] in line and header["generator"] in line


def test_another_generator_makes_a_file_stale(tmp_path):
    (problem,) = results.problems(written(tmp_path, header__generator="0.0.9-000000000000"))
    assert "written by generator 0.0.9-000000000000" in problem and "`python -m example`" in problem


def test_figures_not_of_generated_code_do_not_depend_on_the_generator(tmp_path):
    assert results.problems(written(tmp_path, header__generator=None)) == []


@pytest.mark.parametrize("changes, message", [
    ({"schema": "wamrc-results/0"}, "schema 'wamrc-results/0', the current one is 'wamrc-results/1'"),
    ({"rows": [[1]]}, "a row does not have 2 cells"),
    ({"header__commit": None}, None),
])
def test_an_old_or_broken_schema_is_reported(tmp_path, changes, message):
    path = written(tmp_path, **changes)
    if message is None:  # a commit may be unknown (outside git); the field must be there
        assert results.problems(path) == []
        data = json.loads(path.read_text())
        del data["header"]["commit"]
        path.write_text(json.dumps(data))
        message = "missing header.commit"
    (problem,) = results.problems(path)
    assert message in problem


def test_rows_must_fit_the_columns(tmp_path):
    with pytest.raises(results.ResultsError, match="every row needs 2 cells"):
        results.write(tmp_path / "x.json", command="c", title="t", columns=["a", "b"], rows=[[1]], generated_code=False)


def test_cells_are_formatted_for_the_table():
    assert [results.format_cell(v) for v in (12345, 0.000123456, None, True, "x")] == \
        ["12,345", "0.0001235", "—", "true", "x"]


def test_the_check_command_exits_1_on_a_stale_file(tmp_path):
    stale = written(tmp_path, header__generator="0.0.9-000000000000")
    result = subprocess.run([sys.executable, "-m", "wamrc.results", "check", str(stale)], capture_output=True,
                            text=True, cwd=ROOT)
    assert result.returncode == 1 and "written by generator" in result.stdout
    result = subprocess.run([sys.executable, "-m", "wamrc.results", "check"], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0 and "all current" in result.stdout
