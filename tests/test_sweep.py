"""Monte Carlo sweeps on Dask: the same rows as a serial run (bit for bit), nothing lost when a
worker dies, resume after an interruption, replayable runs. Small: 1 s rollouts, few runs."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from figure_check import assert_png_of
from matplotlib.figure import Figure

from wamrc.experiments import sweep as sweeping
from wamrc.experiments.runner import evaluate
from wamrc.experiments.schema import ExperimentError, parse_experiment

SWEEP = """
experiment = "thesis_B_rc"
duration = {duration}

[imperfections]
encoder_counts = 4096
velocity_cutoff = 100.0
position_noise = 1e-5

[[controller]]
name = "CT"
law = "ct"

[[controller]]
name = "RC"
law = "rc"

[sample]
parameter_scale = {{ uniform = [0.7, 1.3] }}
"payload.mass" = {{ uniform = [0.0, 1.0] }}
period_mismatch = {{ normal = [0.0, 0.01] }}
"""


@pytest.fixture
def sweep_file(tmp_path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SWEEP.format(duration=1.0))
    return path


def rows_by_key(rows):
    return {(row["run"], row["controller"]): {k: v for k, v in row.items() if k != "diverged_at"} for row in rows}


def serial(sweep_file: Path, out: Path, runs: int = 3):
    return sweeping.run_sweep(sweeping.load_sweep(sweep_file), runs, 5, out, "serial")


def test_dask_local_cluster_equals_serial_bit_for_bit(sweep_file, tmp_path):
    expected = serial(sweep_file, tmp_path / "serial")
    on_dask = sweeping.run_sweep(sweeping.load_sweep(sweep_file), 3, 5, tmp_path / "dask", None, workers=2)
    assert rows_by_key(on_dask) == rows_by_key(expected)
    assert len(expected) == 6 and len({row["seed"] for row in expected}) == 3


def test_a_killed_worker_loses_nothing(sweep_file, tmp_path):
    from dask.distributed import Client, LocalCluster

    expected = serial(sweep_file, tmp_path / "serial", runs=6)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=50) as cluster, Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        out = tmp_path / "dask"
        result = {}
        thread = threading.Thread(target=lambda: result.update(rows=sweeping.run_sweep(
            sweeping.load_sweep(sweep_file), 6, 5, out, cluster.scheduler_address)))
        thread.start()
        runs = out / "runs.csv"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not runs.is_file() or len(runs.read_text().splitlines()) < 2):
            time.sleep(0.01)
        finished_at_kill = len(runs.read_text().splitlines()) - 1
        os.kill(pids[0], signal.SIGKILL)
        thread.join(timeout=300)
    assert finished_at_kill < 12, "the sweep ended before the worker was killed"
    assert rows_by_key(result["rows"]) == rows_by_key(expected)


def test_an_interrupted_sweep_resumes_without_rerunning_finished_runs(sweep_file, tmp_path, monkeypatch):
    expected = serial(sweep_file, tmp_path / "reference", runs=3)
    original, calls = sweeping.rollout_task, []

    def interrupted(*args):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append(args[1:3])
        return original(*args)

    monkeypatch.setattr(sweeping, "rollout_task", interrupted)
    out = tmp_path / "resumed"
    with pytest.raises(KeyboardInterrupt):
        sweeping.run_sweep(sweeping.load_sweep(sweep_file), 3, 5, out, "serial")
    assert len(sweeping.read_rows(out / "runs.csv")) == 4
    calls.clear()
    monkeypatch.setattr(sweeping, "rollout_task", lambda *args: (calls.append(args[1:3]), original(*args))[1])
    rows = sweeping.run_sweep(sweeping.load_sweep(sweep_file), 3, 5, out, "serial")
    assert len(calls) == 2
    assert rows_by_key(rows) == rows_by_key(expected)
    with pytest.raises(ExperimentError, match="holds the runs of another sweep or seed"):
        sweeping.run_sweep(sweeping.load_sweep(sweep_file), 3, 6, out, "serial")


def test_every_run_replays_alone_from_its_row(sweep_file, tmp_path):
    sweep = sweeping.load_sweep(sweep_file)
    rows = serial(sweep_file, tmp_path / "serial", runs=2)
    controllers = dict(sweep.controllers)
    for row in rows:
        document = sweeping.experiment_document(sweep, controllers[row["controller"]], 5, row["run"])
        assert document["imperfections"]["seed"] == row["seed"]
        metrics = evaluate(parse_experiment(document))
        assert metrics["e_ss"] == row["e_ss"] and metrics["tau_ratio"] == row["tau_ratio"]


def assert_summary_is_the_runs(out: Path) -> None:
    """summary.csv and summary.md hold, per controller and metric, numpy's mean and 5/50/95th
    percentiles of runs.csv's finite values (to their printed digits), the run count and the
    bounded share; every metric has its box plot and histogram, PNGs of their figure size."""
    runs = sweeping.read_rows(out / "runs.csv")
    with (out / "summary.csv").open() as stream:
        summary = list(csv.DictReader(stream))
    text = (out / "summary.md").read_text()
    controllers = sorted({row["controller"] for row in runs})
    assert len(summary) == len(controllers) * len(sweeping.METRICS)
    for line in summary:
        mine = [row for row in runs if row["controller"] == line["controller"]]
        values = np.array([row[line["metric"]] for row in mine])
        values = values[np.isfinite(values)]
        expected = [values.mean(), *np.percentile(values, [5, 50, 95])]
        assert int(line["runs"]) == len(mine)
        assert float(line["bounded_share"]) == pytest.approx(np.mean([row["bounded"] for row in mine]), rel=1e-4)
        np.testing.assert_allclose([float(line[key]) for key in ("mean", "p5", "p50", "p95")], expected, rtol=1e-5)
        assert (f"| {line['controller']} | {len(mine)} | " in text and
                " | ".join(f"{v:.4g}" for v in expected) in text), line
    for metric in sweeping.METRICS:
        for kind in ("box", "hist"):
            assert_png_of(out / "figures" / f"{kind}_{metric}.png", Figure(figsize=(8, 4.5)))


def test_draws_are_per_run_and_the_command_writes_the_summary(sweep_file, tmp_path):
    sweep = sweeping.load_sweep(sweep_file)
    first, second = (sweeping.experiment_document(sweep, dict(sweep.controllers)["RC"], 5, run) for run in (0, 1))
    scale = first["imperfections"]["parameter_scale"]
    assert len(scale) == 70 and 0.7 <= min(scale) and max(scale) <= 1.3
    assert scale != second["imperfections"]["parameter_scale"]
    out = tmp_path / "cli"
    done = subprocess.run([sys.executable, "-m", "wamrc", "sweep", str(sweep_file), "--runs", "2", "--seed", "5",
                           "--scheduler", "serial", "--out", str(out)], capture_output=True, text=True, check=True)
    assert "| RC | 2 |" in done.stdout
    assert_summary_is_the_runs(out)
    bad = tmp_path / "bad.toml"
    bad.write_text(SWEEP.format(duration=1.0).replace("uniform = [0.7, 1.3]", "triangle = [0.7, 1.3]"))
    failed = subprocess.run([sys.executable, "-m", "wamrc", "sweep", str(bad), "--scheduler", "serial"],
                            capture_output=True, text=True)
    assert failed.returncode == 2 and "sample.parameter_scale: must be {uniform" in failed.stderr


def test_robustness_study_short(tmp_path):
    """The study's command at 0.5 s per rollout (the 60 s study is `python -m wamrc robustness`):
    every metric table has every condition for every controller, the baselines among them (the
    thesis RC's PD part and CT at its stiffness, CT at the as-built design's), with the feedback
    effort and the RMS above 50 Hz; the certificates of the conditions' loops; the mismatch
    crossings against CT 64/16 and CT at the RC's stiffness."""
    from wamrc.experiments import robustness

    out = tmp_path / "robustness"
    done = subprocess.run([sys.executable, "-m", "wamrc", "robustness", "--duration", "0.5", "--scheduler", "serial",
                           "--out", str(out)], capture_output=True, text=True, check=True)
    assert "wrote" in done.stdout
    names = ["CT 64/16", "RC thesis", "PD of RC thesis", "CT 11280/303", "RC LMI", "RC as-built", "CT 10985/163"]
    table = (out / "robustness.md").read_text()
    sections = table.split("\n## ")[1:]
    assert len(sections) == len(robustness.METRIC_TITLES) + 1  # + the certificates
    assert "Feedback effort Σ_j ∫0-T abs(u_j - r''_j) dt" in sections[3] and "RMS of u above 50 Hz" in sections[4]
    with (out / "robustness.csv").open() as stream:
        values = {(row["condition"], row["controller"]): row for row in csv.DictReader(stream)}
    for section, metric in zip(sections, robustness.METRIC_TITLES):
        header = next(line for line in section.splitlines() if line.startswith("| condition |"))
        assert header == "| condition | " + " | ".join(names) + " |"
        assert section.count("\n| ") == len(robustness.CONDITIONS) + 1
        for condition, *_ in robustness.CONDITIONS:  # every cell is the CSV's number, ✗ where not bounded
            line = next(line for line in section.splitlines() if line.startswith(f"| {condition} |"))
            cells = [cell.strip() for cell in line.strip("|").split("|")[1:]]
            for name, cell in zip(names, cells, strict=True):
                row = values[(condition, name)]
                number = float(row[metric])
                text = f"{number:.3g}" if math.isfinite(number) else "diverged"
                assert cell == (text if row["bounded"] == "True" else f"✗ {text}"), (metric, condition, name)
    certificates = sections[-1]
    assert certificates.startswith("Certificates of the loops as built")
    assert "| Ts = 0.002 s, latency 1 sample, backward-difference velocity | 1 | as built: encoder, differenced qd" \
        in certificates
    assert "| Ts = 0.001 s, latency 0 samples, exact velocity | 0.091-1 | payload 2 kg |" in certificates
    rows = (out / "robustness.csv").read_text().splitlines()
    assert rows[0] == "condition,controller,e_ss,e_peak,tau_ratio,u_0,feedback,u_hf,bounded"
    assert len(rows) == 1 + len(names) * (len(robustness.CONDITIONS) + len(robustness.MISMATCHES))
    assert (out / "figures" / "mismatch.png").is_file() and (out / "figures" / "feedback.png").is_file()
    mismatch = (out / "mismatch.md").read_text()
    assert "- RC thesis against CT 11280/303, task period longer" in mismatch
    assert "- RC as-built against CT 10985/163, task period shorter" in mismatch


def test_rounding_report_names_what_the_last_bits_change():
    """robustness.rounding_markdown on made-up rows: a 2 % move, a bounded verdict that flips and
    an RC-against-CT comparison that swaps are each reported."""
    from wamrc.control.gains import THESIS_GAINS
    from wamrc.experiments import robustness

    laws = (robustness.Contender("CT", {"law": "ct", "gains": "thesis"}),
            robustness.Contender("RC", {"law": "rc", "gains": "thesis"}, THESIS_GAINS),
            robustness.Contender("CT at RC", {"law": "ct", "gains": "thesis"}, baseline_of="RC"))
    metrics = dict(e_peak=1e-3, tau_ratio=0.5, u_0=1.0, feedback=1.0, u_hf=1.0)

    def row(e_ss: float, bounded: bool = True) -> dict:
        return {"e_ss": e_ss, "bounded": bounded, **metrics}

    nominal = {"a": (1.0, 0.5, 0.8), "b": (1.0, 0.5, 0.8), **{f"{m:+g} %": (1.0, 0.5, 0.8) for m in robustness.MISMATCHES}}
    rows = {(condition, law.name): row(e) for condition, values in nominal.items() for law, e in zip(laws, values)}
    rows.update({(*key, "1"): dict(value) for key, value in rows.items()})
    rows[("a", "RC", "1")] = row(0.51)
    rows[("a", "CT at RC", "1")] = row(0.4)
    rows[("b", "RC", "1")] = row(0.5, bounded=False)
    text = robustness.rounding_markdown(rows, laws, ["a", "b"], 1)
    assert "| a | 0 % | 2 % | 50 % |" in text  # |0.51 - 0.5| / 0.51 and |0.4 - 0.8| / 0.8
    assert "| b | 0 % | ✗ | 0 % |" in text
    assert "Bounded verdicts that change: b, RC." in text
    assert "RC-against-CT comparisons (steady-state ∫abs(e)) that change: a: RC against CT at RC." in text
    assert "Mismatch crossings that change: none." in text
