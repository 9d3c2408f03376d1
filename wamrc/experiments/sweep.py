"""`python -m wamrc sweep SWEEP.toml --runs N [--seed S] [--scheduler ADDRESS]`: Monte Carlo over
sampled imperfections, one Dask task per rollout.

Sweep file:

    experiment = "thesis_B_rc"     # the base experiment: a file (relative to this one) or a shipped name
    duration = 60.0                # optional: overrides the base's duration
    [imperfections]                # optional: fixed imperfections added to the base's
    encoder_counts = 4096

    [[controller]]                 # the compared controllers, each replacing the base's [controller]
    name = "RC thesis"             # (default: the base's controller alone, named "base")
    law = "rc"
    gains = "thesis"

    [sample]                       # imperfections drawn per run: {uniform = [lo, hi]} or {normal = [mean, std]}
    parameter_scale = { uniform = [0.7, 1.3] }   # a vector field is drawn element-wise (10 N values)
    "payload.mass" = { uniform = [0.0, 2.0] }    # a payload field; the rest of the payload is the base's

Run i gets its own seed, numpy.random.SeedSequence([S, i]).generate_state(1)[0]: it draws the
sampled imperfections and seeds the random ones (noise, jitter, missed steps), and every
controller of the run sees the same draws (paired comparison). `--replay I` reruns run I alone
and writes its full output like `python -m wamrc run`.

Execution: a dask.distributed LocalCluster sized to the machine's cores (one single-threaded
worker process per core), or the cluster at `--scheduler tcp://HOST:PORT` (its workers need
wamrc installed), or in this process with `--scheduler serial`. Each row of OUT/runs.csv is
written when its rollout arrives; a rerun with the same sweep and seed into the same OUT skips
the finished rows (an interrupted sweep resumes), a killed worker's tasks are rerun by Dask.
OUT/summary.md and summary.csv hold per-controller mean, p5, p50, p95 of every metric and the
share of bounded runs; OUT/figures/ box plots and histograms.
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import io
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from wamrc.cli import check_output_folder, input_error, progress_bar
from gen.files import MEBIBYTE, UnreadableFile, read_text, shown, write_atomically
from wamrc.experiments.schema import (MAX_NAME_LENGTH, ExperimentError, _Table, load_experiment, parse_experiment,
                                      read_toml, safe_name, shipped_path, shipped_sweeps, spec_to_toml)

METRICS = ("e_ss", "e_peak", "tau_ratio", "u_0", "feedback", "u_hf")
"""The rollout summary metrics (wamrc.experiments.runner.Rollout.summary)."""
COLUMNS = ("run", "controller", "seed", "bounded", "diverged_at", *METRICS)
DISTRIBUTIONS = ("uniform", "normal")


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base experiment document, the controllers, the distributions."""

    base: dict
    controllers: tuple[tuple[str, dict], ...]
    sample: tuple[tuple[str, str, tuple[float, float]], ...]  # (field, distribution, parameters)
    source: Path

    def fingerprint(self, seed: int) -> str:
        """What a resumed sweep must match."""
        text = json.dumps([self.base, self.controllers, self.sample, seed], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


SCALAR_SAMPLES = ("encoder_counts", "velocity_cutoff", "position_noise", "velocity_noise", "period_mismatch",
                  "actuator_delay", "jitter", "missed_steps", "payload.mass")
"""The imperfections a sweep can draw as one number per run (encoder_counts and actuator_delay rounded)."""
VECTOR_SAMPLES = ("parameter_scale", "link_scale", "transmission", "payload.com")
"""The imperfections drawn element-wise: 10 N, N, N and 3 values."""
INTEGER_SAMPLES = ("encoder_counts", "actuator_delay")
MAX_RUNS = 100_000
MAX_CONTROLLERS = 32


def load_sweep(path: Path) -> Sweep:
    """Read and check a sweep file (its base experiment and every controller are resolved once,
    so a bad field fails here, before any task runs; `check_draws` checks every run's draws);
    raises ExperimentError."""
    data = read_toml(path)
    table = _Table(path, data)
    table.known(("experiment", "duration", "imperfections", "controller", "sample"))
    name = table.path("experiment", Path("."))
    if name is None:
        raise ExperimentError(path, "experiment", "missing: the base experiment file or shipped name")
    base_path = path.parent / name
    try:
        base_spec = load_experiment(base_path if base_path.is_file() else name)
    except ExperimentError as error:
        raise ExperimentError(path, "experiment", str(error)) from None
    base = spec_to_toml(base_spec)
    if "duration" in data:
        base["duration"] = table.number("duration", positive=True)
    base["imperfections"] = {**base.get("imperfections", {}), **table.table("imperfections").data}
    parse_experiment(copy.deepcopy(base), path)  # the sweep's own fields, named as the sweep file's
    rows = data.get("controller", [])
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows) or len(rows) > MAX_CONTROLLERS:
        raise ExperimentError(path, "controller", f"must be an array of at most {MAX_CONTROLLERS} [[controller]] "
                                                  "tables")
    controllers = []
    for i, row in enumerate(rows):
        label = row.get("name")
        if not isinstance(label, str) or not label or len(label) > MAX_NAME_LENGTH or not label.isprintable():
            raise ExperimentError(path, f"controller[{i + 1}].name", f"every [[controller]] needs a name of 1 to "
                                                                     f"{MAX_NAME_LENGTH} printable characters, "
                                                                     f"got {shown(label)}")
        controllers.append((label, {key: value for key, value in row.items() if key != "name"}))
    if not controllers:
        controllers = [("base", base["controller"])]
    if len({safe_name(name) for name, _ in controllers}) != len(controllers):
        raise ExperimentError(path, "controller", "the names must be unique (as folder names: "
                                                  f"{[safe_name(name) for name, _ in controllers]})")
    sweep = Sweep(base, tuple(controllers), _distributions(table), path)
    for name, controller in sweep.controllers:
        document = experiment_document(sweep, controller, 0, 0)
        try:
            resolved = _resolve(document, path)
        except ExperimentError as error:
            raise ExperimentError(path, f"controller {name!r}: {error.field}", error.reason) from None
        if controller.get("gains") == "design":  # the LMI once, here, not in every task
            controller = {**controller, "gains": resolved.gains.as_dict()}
            controller.pop("design", None)
            sweep = _with_controller(sweep, name, controller)
    return sweep


def _distributions(table: _Table) -> tuple[tuple[str, str, tuple[float, float]], ...]:
    """The [sample] table: for each drawn imperfection {uniform = [lo, hi]} (lo <= hi) or {normal
    = [mean, std]} (std >= 0)."""
    sample = table.table("sample")
    result = []
    for key, value in sample.data.items():
        if key not in SCALAR_SAMPLES + VECTOR_SAMPLES:
            raise sample.error(shown(key)[1:-1], f"cannot be sampled (expected one of "
                                                 f"{sorted(SCALAR_SAMPLES + VECTOR_SAMPLES)})")
        if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
            raise sample.error(key, f"must be {{uniform = [lo, hi]}} or {{normal = [mean, std]}}, got {shown(value)}")
        kind, parameters = next(iter(value.items()))
        where = _Table(table.source, value, f"sample.{key}.")
        numbers = where.numbers(kind, 2)
        if numbers is None or (kind == "uniform" and not numbers[0] <= numbers[1]):
            raise where.error(kind, f"needs two finite numbers lo <= hi, got {shown(parameters)}")
        if kind == "normal" and not numbers[1] >= 0.0:
            raise where.error(kind, f"needs a standard deviation >= 0, got {shown(parameters)}")
        result.append((key, kind, (numbers[0] + 0.0, numbers[1] + 0.0)))  # + 0.0: no -0.0 (numpy's uniform refuses [0, -0])
    return tuple(result)


def check_draws(sweep: Sweep, work: list[tuple[dict, int, str, int]]) -> None:
    """Every run's experiment checked as the runner will (schema and runner.check; the reference
    and the gains are those of run 0, checked by load_sweep), so that no task fails on its draws;
    ExperimentError naming the run and the field."""
    from gen.robot import load
    from wamrc.experiments.runner import check

    robot = load(sweep.base["robot"])
    for document, run, controller, _ in work:
        try:
            check(parse_experiment(copy.deepcopy(document), sweep.source), robot)
        except ExperimentError as error:
            raise ExperimentError(sweep.source, f"sample: run {run} ({controller}) draws {error.field}",
                                  error.reason) from None


def _with_controller(sweep: Sweep, name: str, controller: dict) -> Sweep:
    controllers = tuple((n, controller if n == name else c) for n, c in sweep.controllers)
    return Sweep(sweep.base, controllers, sweep.sample, sweep.source)


def run_seed(seed: int, run: int) -> int:
    """The seed of run `run` of a sweep seeded with `seed`."""
    return int(np.random.SeedSequence([seed, run]).generate_state(1)[0])


def experiment_document(sweep: Sweep, controller: dict, seed: int, run: int) -> dict:
    """The experiment of one rollout: the base with this controller and run's draws."""
    document = copy.deepcopy(sweep.base)
    document["controller"] = copy.deepcopy(controller)
    document["name"] = safe_name(f"{sweep.source.stem}_run{run}")
    imperfections = document.setdefault("imperfections", {})
    own = run_seed(seed, run)
    imperfections["seed"] = own
    rng = np.random.default_rng(own)
    ndof = len(_robot_links(document["robot"]))
    sizes = {"parameter_scale": 10 * ndof, "link_scale": ndof, "transmission": ndof, "payload.com": 3}
    for key, kind, (a, b) in sweep.sample:
        size = sizes.get(key)
        draw = rng.uniform(a, b, size) if kind == "uniform" else rng.normal(a, b, size)
        value = draw.tolist() if size else float(draw)
        if key.startswith("payload."):
            imperfections.setdefault("payload", {"mass": 0.0})[key.split(".", 1)[1]] = value
        elif key in INTEGER_SAMPLES:
            imperfections[key] = int(round(value))
        else:
            imperfections[key] = value
    return document


def _robot_links(robot: str):
    from gen.robot import load

    return load(robot).links


def _resolve(document: dict, source: Path):
    from wamrc.experiments.runner import resolve

    return resolve(parse_experiment(copy.deepcopy(document), source))


def rollout_task(document: dict, run: int, controller: str, seed: int) -> dict:
    """One rollout (a Dask task: a pure function of its arguments); returns its row."""
    from wamrc.experiments.runner import evaluate

    metrics = evaluate(parse_experiment(copy.deepcopy(document)))
    return {"run": run, "controller": controller, "seed": seed, **metrics}


def tasks(sweep: Sweep, runs: int, seed: int) -> list[tuple[dict, int, str, int]]:
    """(document, run, controller, run seed) of every rollout, runs in order."""
    return [(experiment_document(sweep, controller, seed, run), run, name, run_seed(seed, run))
            for run in range(runs) for name, controller in sweep.controllers]


def execute(work: list[tuple], scheduler: str | None, workers: int | None,
            on_result: Callable[[dict], None], label: str = "sweep",
            task: Callable[..., dict] | None = None) -> None:
    """Run task(*item) (default rollout_task) for every item of `work`, calling on_result(row) as
    each arrives (any order)."""
    task = task or rollout_task
    with progress_bar(len(work), label) as progress:
        if scheduler == "serial":
            for item in work:
                on_result(task(*item))
                progress.update()
            return
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
        client = Client(cluster if cluster is not None else scheduler)
        try:
            futures = [client.submit(task, *item, pure=False) for item in work]
            for future in as_completed(futures):
                on_result(future.result())
                progress.update()
                future.release()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


MAX_RUNS_FILE_BYTES = 256 * MEBIBYTE
"""OUT/runs.csv, read back to resume (a row is ~200 bytes)."""


class RunsFile:
    """OUT/runs.csv, appended row by row (flushed), with OUT/sweep.json naming the sweep it
    belongs to; `done` holds the (run, controller) already there. Both are read back as a
    hostile file is (gen.files: regular files only, size-capped); a last row cut short by a
    killed sweep is dropped (rerun), any other bad row is an ExperimentError naming its line."""

    def __init__(self, out: Path, sweep: Sweep, seed: int, sample_keys: Iterable[str]):
        self.path = out / "runs.csv"
        self.columns = list(COLUMNS) + [f"sample.{key}" for key in sample_keys]
        out.mkdir(parents=True, exist_ok=True)
        header = {"fingerprint": sweep.fingerprint(seed), "sweep": str(sweep.source), "seed": seed}
        record = out / "sweep.json"
        if record.exists() and self.path.exists():
            if _read_record(record).get("fingerprint") != header["fingerprint"]:
                raise ExperimentError(out, "--out", "holds the runs of another sweep or seed: choose another folder")
            text = _read(self.path)
            if not text.endswith("\n"):  # the last row was cut short: drop it, it is rerun
                write_atomically(self.path, text[:text.rfind("\n") + 1])
        else:
            write_atomically(record, json.dumps(header, indent=2) + "\n")
            write_atomically(self.path, ",".join(self.columns) + "\n")
        self.done = {(int(row["run"]), row["controller"]) for row in read_rows(self.path)}
        self._stream = self.path.open("a", newline="")
        self._writer = csv.DictWriter(self._stream, self.columns, extrasaction="ignore")

    def write(self, row: dict) -> None:
        self._writer.writerow({key: repr(value) if isinstance(value, float) else value for key, value in row.items()})
        self._stream.flush()

    def close(self) -> None:
        self._stream.close()


def _read(path: Path) -> str:
    try:
        return read_text(path, MAX_RUNS_FILE_BYTES)
    except UnreadableFile as error:
        raise ExperimentError(path, "file", error.reason) from None


def _read_record(path: Path) -> dict:
    try:
        record = json.loads(_read(path))
    except ValueError as error:
        raise ExperimentError(path, "file", f"not the JSON record of a sweep ({error})") from None
    if not isinstance(record, dict):
        raise ExperimentError(path, "file", "not the JSON record of a sweep")
    return record


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The complete rows of a runs.csv, numbers parsed; ExperimentError naming a bad line."""
    lines = _read(path).splitlines(keepends=True)
    rows = []
    reader = csv.DictReader(line for line in lines if line.endswith("\n"))
    for number, row in enumerate(reader, 2):
        try:
            parsed: dict[str, Any] = dict(row)
            parsed["run"], parsed["seed"] = int(row["run"]), int(row["seed"])
            parsed["bounded"] = row["bounded"] == "True"
            for key in row:
                if key in (*METRICS, "diverged_at") or (key or "").startswith("sample."):
                    parsed[key] = float(row[key]) if row[key] not in ("", None) else math.nan
        except (KeyError, TypeError, ValueError) as error:
            raise ExperimentError(path, f"line {number}", f"not a row of this sweep ({shown(str(error))}): delete the "
                                                          "folder or choose another --out") from None
        rows.append(parsed)
    return rows


def _sampled_scalars(document: dict, sweep: Sweep) -> dict[str, float]:
    values = {}
    imperfections = document["imperfections"]
    for key, _, _ in sweep.sample:
        value = imperfections["payload"][key.split(".", 1)[1]] if key.startswith("payload.") else imperfections[key]
        if not isinstance(value, list):
            values[f"sample.{key}"] = value
    return values


def run_sweep(sweep: Sweep, runs: int, seed: int, out: Path, scheduler: str | None = None,
              workers: int | None = None) -> list[dict]:
    """Run (or resume) the sweep into `out`; returns every row of runs.csv."""
    work = tasks(sweep, runs, seed)
    check_draws(sweep, work)
    scalar_keys = [key for key, _, _ in sweep.sample if key not in VECTOR_SAMPLES]
    runs_file = RunsFile(out, sweep, seed, scalar_keys)
    samples = {(run, name): _sampled_scalars(document, sweep) for document, run, name, _ in work}
    pending = [item for item in work if (item[1], item[2]) not in runs_file.done]
    try:
        execute(pending, scheduler, workers,
                lambda row: runs_file.write({**row, **samples[(row["run"], row["controller"])]}),
                label=f"sweep ({len(pending)} of {len(work)} rollouts)")
    finally:
        runs_file.close()
    return [row for row in read_rows(runs_file.path) if row["run"] < runs]


def statistics(rows: list[dict], controllers: Iterable[str]) -> dict[str, dict[str, dict[str, float]]]:
    """Per controller and metric: mean, p5, p50, p95 over the runs that did not diverge; and the
    share of bounded runs."""
    result = {}
    for name in controllers:
        mine = [row for row in rows if row["controller"] == name]
        bounded = sum(row["bounded"] for row in mine)
        stats = {"runs": {"count": float(len(mine)), "bounded": bounded / len(mine) if mine else math.nan}}
        for metric in METRICS:
            values = np.array([row[metric] for row in mine], dtype=float)
            values = values[np.isfinite(values)]
            stats[metric] = ({"mean": float(values.mean()), **{f"p{p}": float(np.percentile(values, p))
                                                                for p in (5, 50, 95)}}
                             if values.size else {"mean": math.nan, "p5": math.nan, "p50": math.nan, "p95": math.nan})
        result[name] = stats
    return result


def write_summary(rows: list[dict], controllers: list[str], out: Path, title: str) -> Path:
    """summary.md, summary.csv and figures/ (box plots and histograms per metric)."""
    stats = statistics(rows, controllers)
    lines = [f"# {title}", "", f"{len(rows)} rollouts; statistics over the runs that did not diverge; bounded: steady-state "
             "peak |e| below runner.BOUND = 0.1 rad.", "",
             "| controller | runs | bounded | metric | mean | p5 | p50 | p95 |", "|---|---|---|---|---|---|---|---|"]
    table = io.StringIO()
    writer = csv.writer(table, lineterminator="\n")
    writer.writerow(["controller", "runs", "bounded_share", "metric", "mean", "p5", "p50", "p95"])
    for name in controllers:
        s = stats[name]
        for metric in METRICS:
            values = [s[metric][key] for key in ("mean", "p5", "p50", "p95")]
            writer.writerow([name, int(s["runs"]["count"]), f"{s['runs']['bounded']:.4g}", metric,
                             *(f"{v:.6g}" for v in values)])
            lines.append(f"| {name} | {int(s['runs']['count'])} | {100 * s['runs']['bounded']:.0f} % | {metric} | "
                         + " | ".join(f"{v:.4g}" for v in values) + " |")
    write_atomically(out / "summary.csv", table.getvalue())
    write_atomically(out / "summary.md", "\n".join(lines) + "\n")
    _figures(rows, controllers, out / "figures")
    return out / "summary.md"


METRIC_LABELS = {"e_ss": "steady-state sum_j int |e_j| dt [rad s]", "e_peak": "steady-state peak |e| [rad]",
                 "tau_ratio": "peak |tau| / effort", "u_0": "sum_j int |u_j| dt [rad/s]",
                 "feedback": "sum_j int |u_j - r''_j| dt [rad/s]", "u_hf": "RMS of u above 50 Hz, largest joint [rad/s^2]"}


def _figures(rows: list[dict], controllers: list[str], folder: Path) -> None:
    from wamrc.experiments.figures import new_figure, save_figure

    for metric in METRICS:
        data = [[row[metric] for row in rows if row["controller"] == name and math.isfinite(row[metric])]
                for name in controllers]
        if not any(data):
            continue
        figure, (box,) = new_figure(rows=1, title=f"{METRIC_LABELS[metric]}: box plot per controller", size=(8, 4.5))
        box.boxplot([d or [math.nan] for d in data], tick_labels=controllers, whis=(5, 95))
        box.set_ylabel(METRIC_LABELS[metric])
        save_figure(figure, folder / f"box_{metric}.png")
        figure, (hist,) = new_figure(rows=1, title=f"{METRIC_LABELS[metric]}: histogram", size=(8, 4.5))
        for name, values in zip(controllers, data):
            if values:
                hist.hist(values, bins=20, alpha=0.6, label=name)
        hist.set_xlabel(METRIC_LABELS[metric])
        hist.set_ylabel("runs")
        hist.legend()
        save_figure(figure, folder / f"hist_{metric}.png")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", type=Path, metavar="SWEEP.toml",
                        help=f"a sweep file, or a shipped one: {', '.join(shipped_sweeps())}")
    parser.add_argument("--runs", type=int, default=20, help="number of sampled runs N (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="the sweep's seed S (default %(default)s)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="tcp://HOST:PORT of a Dask scheduler, or 'serial' (default: a LocalCluster on this machine)")
    parser.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: the cores)")
    parser.add_argument("--replay", type=int, default=None, metavar="RUN", help="rerun run RUN alone, full output")
    parser.add_argument("--allow-unbounded", action="store_true",
                        help="--replay: exit 0 even if a replayed run is not bounded or reaches a joint limit")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default results/sweep/NAME)")


def main(args: argparse.Namespace) -> int:
    if not 1 <= args.runs <= MAX_RUNS:
        raise input_error("sweep", f"--runs must be from 1 to {MAX_RUNS}, got {args.runs}")
    if not 0 <= args.seed < 2 ** 64:
        raise input_error("sweep", f"--seed must be an integer from 0 to 2^64 - 1, got {args.seed}")
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise input_error("sweep", f"--workers must be from 1 to 1024, got {args.workers}")
    if args.replay is not None and not 0 <= args.replay < MAX_RUNS:
        raise input_error("sweep", f"--replay must be a run from 0 to {MAX_RUNS - 1}, got {args.replay}")
    try:
        path = shipped_path(args.sweep, shipped_sweeps(), "sweep")
        out = args.out or Path("results/sweep") / safe_name(path.stem)
        check_output_folder("sweep", out)
        sweep = load_sweep(path)
        if args.replay is not None:
            return _replay(sweep, args, out)
        rows = run_sweep(sweep, args.runs, args.seed, out, args.scheduler, args.workers)
    except ExperimentError as error:
        raise input_error("sweep", str(error)) from None
    except OSError as error:
        raise input_error("sweep", f"{error.filename or out}: --out: {error.strerror or error}") from None
    summary = write_summary(rows, [name for name, _ in sweep.controllers], out,
                            f"Sweep {safe_name(path.stem)}: {args.runs} runs, seed {args.seed}")
    print(summary.read_text())
    print(f"wrote {out}/runs.csv, summary.md, summary.csv, figures/")
    return 0


def _replay(sweep: Sweep, args: argparse.Namespace, out: Path) -> int:
    """Run `args.replay` of every controller, each written like `python -m wamrc run` into
    OUT/replay_runI/CONTROLLER; the worst exit status (run_file.report)."""
    from wamrc.experiments.outputs import report
    from wamrc.experiments.run_file import controller_label, resolved_document
    from wamrc.experiments.runner import resolve, simulate
    from wamrc.experiments.verdict import EXIT_UNBOUNDED
    from wamrc.plant.closed_loop import DivergedError

    status = 0
    for name, controller in sweep.controllers:
        document = experiment_document(sweep, controller, args.seed, args.replay)
        resolved = resolve(parse_experiment(document, sweep.source))
        try:
            rollout = simulate(resolved)
        except DivergedError as error:
            print(f"python -m wamrc sweep: unbounded: run {args.replay}, {name}: {error}", file=sys.stderr)
            status = EXIT_UNBOUNDED
            continue
        status = max(status, report("sweep", rollout, out / f"replay_run{args.replay}" / safe_name(name),
                                    title=f"run {args.replay}: {name}", controller=controller_label(resolved),
                                    allow_unbounded=args.allow_unbounded,
                                    extra={"resolved": resolved_document(resolved, rollout)}))
    print(f"wrote {out}/replay_run{args.replay}/")
    return status
