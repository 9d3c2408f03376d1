"""`python -m gen.bench` keeps working: a short run of our side of the harness (the Pinocchio
C++ side takes ~4 minutes to compile, so it is left to the benchmark itself) on every function
of the default folder, the trace derivation and the drive model, and a short run
of the from-Python table (Pinocchio's Python binding needs no compilation). No timing is
asserted — only that the harness builds, runs, and prints its table with the manifest's
operation counts and callgrind instruction counts, and that the from-Python table checks the
numbers before printing a row per function."""

from __future__ import annotations

import math
import subprocess
import sys
import types

import pytest

import gen.bench as bench
from gen.model import build_model
from gen.opcount import count_operations
from gen.robot import load


def test_bench_runs_and_prints_the_table(tmp_path):
    command = [sys.executable, "-m", "gen.bench", "--robots", "wam7", "--random-ndof", "--skip-pinocchio",
               "--skip-generation", "--calls", "2000", "--repeats", "1", "--states", "10",
               "--valgrind-calls", "200", "--skip-python", "--skip-scale", "--build-dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines() if line.startswith("wam7")]
    functions = ["inverse_dynamics", "mass_matrix", "coriolis", "gravity", "bias", "coriolis_matrix", "regressor",
                 "base_regressor"]
    assert [(row[0], row[1]) for row in rows] == (
        [("wam7", f) for f in functions] + [("wam7_trace", f) for f in functions[:5]]
        + [("wam7_drives", f) for f in functions[:2]])
    for row in rows:
        model = build_model(load("wam7"), drives=row[0] == "wam7_drives",
                            derivation="trace" if row[0] == "wam7_trace" else "recursive")
        counts = count_operations(model.functions[row[1]])
        assert row[2] == f"{counts['mul']}/{counts['add']}"
    assert all(row[4:6] == ["-", "-"] and float(row[6]) > 0 for row in rows), "callgrind instruction counts missing"


def test_bench_prints_the_scale_table(tmp_path):
    command = [sys.executable, "-m", "gen.bench", "--skip-runtime", "--skip-generation", "--scale-ndof", "3", "8",
               "--max-statements", "200", "--max-unit-statements", "2000", "--scale-calls", "100",
               "--scale-valgrind-calls", "20", "--repeats", "1", "--states", "10", "--skip-python"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines() if line[:3].strip().isdigit()]
    costs = {int(row[0]): row for row in rows if len(row) == 9}
    assert sorted(costs) == [3, 8] and all(float(value) > 0 for row in costs.values() for value in row[1:])
    assert int(costs[8][3]) <= 200, "the largest C function has at most --max-statements statements"
    units = [row for row in rows if len(row) == 6]
    assert all(int(row[2]) > 0 and float(row[3]) >= 0 and float(row[4]) >= 0 and float(row[5]) > 0 for row in units)
    for ndof in ("3", "8"):
        files = [row[1] for row in units if row[0] == ndof]
        assert len(files) == int(costs[int(ndof)][4]) and files[0] == f"chain{ndof}_dynamics.c"
        assert {f"chain{ndof}_{term}.c" for term in ("coriolis_matrix", "regressor", "base_regressor")} <= set(files)
        assert sum(int(row[2]) for row in units if row[0] == ndof) == int(costs[int(ndof)][2])
    assert "chain8_regressor_2.c" in [row[1] for row in units], "a unit over --max-unit-statements continues"
    run_times = [row for row in rows if len(row) == 5]
    assert [(row[0], row[1]) for row in run_times] == [
        (n, quantity) for n in ("3", "8") for quantity in ("inverse_dynamics", "mass_matrix", "coriolis", "gravity")]
    assert all(float(row[3]) > 0 and float(row[4]) > 0 for row in run_times)


def test_bench_prints_the_python_table(tmp_path):
    command = [sys.executable, "-m", "gen.bench", "--python-only", "--python-robots", "planar2",
               "--python-calls", "200", "--python-repeats", "1", "--python-states", "50",
               "--build-dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "planar2: max relative difference of ours to Pinocchio and CasADi" in result.stdout
    rows = [line.split() for line in result.stdout.splitlines() if line.startswith("planar2 ")]
    assert [row[1] for row in rows] == ["mass_matrix", "coriolis", "gravity", "bias", "inverse_dynamics",
                                        "coriolis_matrix", "regressor"]
    assert all(len(row) >= 14 and all(math.isfinite(float(value)) for value in row[2:14]) for row in rows), \
        "a timing column is missing or not a number (timings are printed, never judged, by the tests)"


def test_agreement_is_required_of_the_timed_functions_only(monkeypatch, capsys):
    """A drive model's regressors hold its friction, which Pinocchio's rnea has not: the check
    before timing refuses a difference beyond AGREEMENT in a timed function (ours or the peer's)
    and prints, but passes over, one in a function that is not timed."""
    agreement = {"mass_matrix": 1e-16, "regressor": 1e-4, "peer.mass_matrix": 1e-16, "peer.regressor": 1e-4}
    monkeypatch.setattr(bench, "check_agreement", lambda harness: agreement)
    harness = types.SimpleNamespace(model_source="robot file x.toml")
    bench.check_before_timing(harness, "x_drives", ("mass_matrix",))
    assert "regressor 1.0e-04" in capsys.readouterr().out
    for timed in (("mass_matrix", "regressor"), bench.QUANTITIES):
        with pytest.raises(RuntimeError, match="x_drives: a side differs"):
            bench.check_before_timing(harness, "x_drives", timed)
    agreement["regressor"] = 1e-16
    with pytest.raises(RuntimeError):  # the peer's regressor alone
        bench.check_before_timing(harness, "x_drives", ("regressor",))
