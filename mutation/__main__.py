"""`python -m mutation MODULE [--limit N] [--keep DIR]`: mutation-test one module of
mutation/targets.py and update the committed report.

The repository's tracked files are copied into a scratch folder (the working tree is never
mutated); there
- the module's Python files go through mutmut (its mutants, each run against the tests that
  cover the mutated function; one worker; `mutmut` 3.x from the package registry);
- its C files and C templates go through mutation.c_mutator, one mutant at a time against the
  module's tests (pytest, no xdist), a mutant killed when a test fails or times out.
The results go to mutation/results/MODULE.json (every mutant and its status) and the report
mutation/REPORT.md is rewritten from every results file and mutation/equivalent.toml (the
argument for each surviving mutant judged equivalent). --limit N (the first N C mutants) and
--only GLOB (the Python mutants whose name matches) make a smoke run: its score is not the
module's, and it is written only with --write.
Run it under `nice -n 10`: it takes one core for minutes to hours (REPORT.md gives each module's
time).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mutation.c_mutator import mutants as c_mutants
from mutation.report import RESULTS, write_report
from mutation.targets import TARGETS, Target

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gen", "wamrc")


def scratch_copy(destination: Path) -> Path:
    """The repository's tracked and untracked-but-not-ignored files, copied to `destination`."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                            capture_output=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file() and not name.startswith("mutation/results/"):
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    return destination


def _environment(path: Path) -> dict[str, str]:
    environment = dict(os.environ, PYTHONPATH=str(path))
    environment.pop("PYTEST_XDIST_AUTO_NUM_WORKERS", None)
    return environment


def run_python(target: Target, copy: Path, only: str | None) -> list[dict]:
    """mutmut on the target's Python files in `copy`; every mutant's name, status and diff."""
    # a src layout: mutmut's processes import the packages from mutants/src only (with the
    # packages at the copy's root, a process whose sys.path starts with its cwd imports those)
    source = copy / "src"
    source.mkdir()
    for package in PACKAGES:
        (copy / package).rename(source / package)
    shutil.copytree(copy / "templates", source / "templates")  # gen.emit.c_code looks beside gen/
    config = {
        "source_paths": ["src"],
        "only_mutate": [f"src/{path}" for path in target.python_files],
        "also_copy": ["templates", "generated", "tests", "examples", "docs"],
        "pytest_add_cli_args": ["-q", "-m", "not slow"],
        "pytest_add_cli_args_test_selection": list(target.tests),
    }
    lines = ["", "[tool.mutmut]"] + [f"{key} = {json.dumps(value)}" for key, value in config.items()]
    with (copy / "pyproject.toml").open("a") as file:
        file.write("\n".join(lines) + "\n")
    # made before mutmut starts: a PYTHONPATH folder missing at start-up stays unsearched (the
    # import system caches its absence), and the tests would import the installed packages
    (copy / "mutants" / "src").mkdir(parents=True)
    environment = _environment(copy / "mutants" / "src")
    command = [sys.executable, "-P", "-m", "mutmut", "run", "--max-children", "1", *([only] if only else [])]
    subprocess.run(command, cwd=copy, env=environment, check=False)
    listing = subprocess.run([sys.executable, "-P", "-m", "mutmut", "results", "--all", "true"], cwd=copy,
                             env=environment, capture_output=True, text=True, check=True).stdout
    results = []
    for line in listing.splitlines():
        name, _, status = line.strip().rpartition(": ")
        if not name or (only is not None and status == "not checked"):
            continue
        diff = subprocess.run([sys.executable, "-P", "-m", "mutmut", "show", name], cwd=copy, env=environment,
                              capture_output=True, text=True).stdout if status != "killed" else ""
        results.append({"name": name, "kind": "python", "status": status,
                        "diff": "\n".join(diff.splitlines()[1:]).strip()})
    return results




def run_c(target: Target, copy: Path, limit: int | None) -> list[dict]:
    """Every C mutant of the target's C files against its tests, in `copy`."""
    results = []
    environment = _environment(copy)
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
               "-m", "not slow", *target.tests]
    for path in target.c_files:
        original = (copy / path).read_text()
        sites = c_mutants(path, original)[:limit] if limit is not None else c_mutants(path, original)
        for number, mutant in enumerate(sites, 1):
            (copy / path).write_text(mutant.apply(original))
            start = time.perf_counter()
            try:
                completed = subprocess.run(command, cwd=copy, env=environment, capture_output=True,
                                           timeout=target.timeout)
                status = "survived" if completed.returncode == 0 else "killed"
            except subprocess.TimeoutExpired:
                status = "killed"  # a mutant that hangs the tests is caught (a timeout)
            finally:
                (copy / path).write_text(original)
            print(f"[{number}/{len(sites)}] {mutant.name}: {status} ({time.perf_counter() - start:.0f} s)",
                  flush=True)
            results.append({"name": mutant.name, "kind": "c", "status": status,
                            "diff": f"line {mutant.line}: {mutant.original} -> {mutant.replacement}"})
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mutation", description=__doc__.split("\n\n")[0])
    parser.add_argument("module", choices=sorted(TARGETS))
    parser.add_argument("--limit", type=int, default=None, help="only the first N C mutants (smoke run)")
    parser.add_argument("--only", default=None, metavar="GLOB",
                        help="only the Python mutants whose mutmut name matches GLOB, e.g. 'gen.recursive.x_rnea*' (smoke run)")
    parser.add_argument("--write", action="store_true", help="write the results of a --limit run too")
    parser.add_argument("--keep", type=Path, default=None, help="scratch folder to use and keep (default: a temporary one)")
    args = parser.parse_args(argv)
    target = TARGETS[args.module]
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"mutation-{args.module}-") as temporary:
        copy = scratch_copy(args.keep or Path(temporary))
        results = []
        if target.python_files:
            results += run_python(target, copy, args.only)
        if target.c_files:
            results += run_c(target, copy, args.limit)
    elapsed = time.perf_counter() - start
    killed = sum(result["status"] == "killed" for result in results)
    print(f"{args.module}: {killed} of {len(results)} mutants killed in {elapsed:.0f} s")
    smoke = args.limit is not None or args.only is not None
    if not smoke or args.write:
        record = {"module": args.module, "python_files": list(target.python_files), "c_files": list(target.c_files),
                  "tests": list(target.tests), "seconds": round(elapsed), "smoke": smoke,
                  "mutants": results}
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / f"{args.module}.json").write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {write_report()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
