"""One JSON format for every results table the documentation shows, so its numbers cannot drift.

A results file is written by a named command, never by hand, and carries a header saying where
its numbers came from::

    {
      "schema": "wamrc-results/1",
      "command": "python -m wamrc.results operations",   # the command that rewrites this file
      "title": "...", "notes": "...",
      "header": {
        "date": "2026-12-22T01:02:03+00:00",            # UTC, when it was written
        "commit": "577f218...",                          # git HEAD of the checkout ("+dirty" if modified)
        "machine": {"cpu": "AMD EPYC", "cores": 2, "system": "Linux 6.8 x86_64"},
        "generator": "0.1.0-0123456789ab"                # gen.cache.generator_fingerprint(), or null
      },
      "columns": ["robot", "function", "mul", "add"],
      "rows": [["wam7", "inverse_dynamics", 360, 288], ...]
    }

`generator` is set for figures of generated code (operation counts, timings of the emitted C):
it is the fingerprint of the generator's own code and templates that the cache keys generated
code by, so :func:`problems` reports a file as stale when the generator changed since the file
was written (``tests/test_results.py`` fails on it, naming the command that rewrites the file).
The docs render a file as a table with the ``results-table`` directive (``docs/_ext/wamrc_docs.py``).

Commands: ``python -m wamrc.results operations [--out FILE]`` writes the operation counts of
every shipped generated folder; ``python -m wamrc.results check [FILE ...]`` lists stale files
(exit 1 if any).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

SCHEMA = "wamrc-results/1"
KEYS = ("schema", "command", "title", "notes", "header", "columns", "rows")
HEADER_KEYS = ("date", "commit", "machine", "generator")
ROOT = Path(__file__).resolve().parents[1]
DOCS_RESULTS = ROOT / "docs" / "results"


class ResultsError(ValueError):
    """A results file that does not follow the current schema (the message names the file and field)."""


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo on Linux, else platform.processor())."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit(root: Path | None = None) -> str | None:
    """HEAD of the git checkout at `root` (default: this package's), with "+dirty" when tracked
    files are modified; None outside git."""
    root = root or ROOT
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit + ("+dirty" if dirty else "")


def current_header(generated_code: bool) -> dict:
    """The header of a file written now: date, commit, machine, and the generator's fingerprint
    if the figures are of generated code (else None)."""
    from gen.cache import generator_fingerprint

    return {
        "date": datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat(),
        "commit": git_commit(),
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(),
                    "system": f"{platform.system()} {platform.release()} {platform.machine()}"},
        "generator": generator_fingerprint() if generated_code else None,
    }


def write(path: Path, *, command: str, title: str, columns: list[str], rows: list[list],
          generated_code: bool, notes: str = "") -> dict:
    """Write a results file (the header made now) and return its content."""
    if any(len(row) != len(columns) for row in rows):
        raise ResultsError(f"{path}: every row needs {len(columns)} cells ({', '.join(columns)})")
    data = {"schema": SCHEMA, "command": command, "title": title, "notes": notes,
            "header": current_header(generated_code), "columns": list(columns), "rows": [list(r) for r in rows]}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    return data


def read(path: Path) -> dict:
    """A results file's content, checked against the current schema (ResultsError otherwise)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ResultsError(f"{path}: not a readable JSON file ({error})") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise ResultsError(f"{path}: schema {found!r}, the current one is {SCHEMA!r}; "
                           f"rewrite it with its command")
    missing = [key for key in KEYS if key not in data] + [f"header.{key}" for key in HEADER_KEYS
                                                           if key not in data.get("header", {})]
    if missing:
        raise ResultsError(f"{path}: missing {', '.join(missing)}; rewrite it with `{data.get('command')}`")
    if any(not isinstance(row, list) or len(row) != len(data["columns"]) for row in data["rows"]):
        raise ResultsError(f"{path}: a row does not have {len(data['columns'])} cells")
    return data


def problems(path: Path) -> list[str]:
    """Why the results file at `path` is stale ([] if current): its schema, or a generator
    fingerprint other than the current generator's."""
    from gen.cache import generator_fingerprint

    try:
        data = read(path)
    except ResultsError as error:
        return [str(error)]
    recorded = data["header"]["generator"]
    if recorded is not None and recorded != generator_fingerprint():
        return [f"{path}: written by generator {recorded}, the current one is {generator_fingerprint()}; "
                f"rewrite it with `{data['command']}`"]
    return []


def format_cell(value) -> str:
    """A cell as the table shows it: integers with thousands separators, floats with 4 significant
    digits, None as an em dash."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def provenance(data: dict) -> str:
    """One line saying who wrote the file: command, date, commit, machine and generator."""
    header = data["header"]
    machine = header["machine"]
    line = (f"Written by `{data['command']}` on {header['date'][:10]} at commit "
            f"{(header['commit'] or 'unknown')[:12]}, {machine['cpu']} ({machine['cores']} cores)")
    if header["generator"]:
        line += f", generator {header['generator']}"
    return line + "."


# --- the operation counts of the shipped generated folders ------------------------------------

FUNCTIONS = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "bias", "coriolis_matrix", "regressor",
             "base_regressor", "friction", "forward_dynamics", "mass_matrix_inverse", "inverse_dynamics_derivatives",
             "forward_dynamics_derivatives", "link_poses", "tool_pose", "tool_jacobian", "tool_jacobian_local",
             "tool_jacobian_dot_qd")
"""The table's function order: gen.model's QUANTITIES, TERMS and EXTENSIONS (tests/test_results.py
checks it covers every function a manifest records)."""


def operation_rows(generated: Path) -> list[list]:
    """[folder, function, mul, add, neg, sin, cos] of every function in every generated/*/manifest.json."""
    rows = []
    for manifest in sorted(Path(generated).glob("*/manifest.json")):
        operations = json.loads(manifest.read_text())["operations"]
        for function in FUNCTIONS:
            if function in operations:
                counts = operations[function]
                rows.append([manifest.parent.name, function, counts["mul"], counts["add"], counts["neg"],
                             counts["sin"], counts["cos"]])
    return rows


def write_operations(out: Path, generated: Path) -> dict:
    """Write the operation-count table of the generated folders under `generated`."""
    return write(out, command="python -m wamrc.results operations", generated_code=True,
                 title="Operations per call after CSE, as recorded in each generated folder's manifest.json",
                 notes="mul counts x*y and x^2, add counts x+y, x-y and 2x, neg the sign flips (free in "
                       "fused C arithmetic); see gen/opcount.py.",
                 columns=["folder", "function", "mul", "add", "neg", "sin", "cos"], rows=operation_rows(generated))


def main(argv: list[str] | None = None) -> int:
    """`python -m wamrc.results operations|check`: write the operation counts, or list stale files."""
    parser = argparse.ArgumentParser(prog="python -m wamrc.results", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    operations = commands.add_parser("operations", help="write the operation counts of generated/*/")
    operations.add_argument("--out", type=Path, default=DOCS_RESULTS / "operations.json")
    operations.add_argument("--generated", type=Path, default=ROOT / "generated",
                            help="the folder holding the generated folders (default: the checkout's)")
    check = commands.add_parser("check", help="list results files that are stale (exit 1 if any)")
    check.add_argument("files", nargs="*", type=Path)
    args = parser.parse_args(argv)
    if args.command == "operations":
        data = write_operations(args.out, args.generated)
        print(f"{args.out}: {len(data['rows'])} rows")
        return 0
    files = args.files or sorted(DOCS_RESULTS.glob("*.json"))
    stale = [problem for path in files for problem in problems(path)]
    print("\n".join(stale) if stale else f"{len(files)} results files, all current")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
