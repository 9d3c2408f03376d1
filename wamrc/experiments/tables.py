"""`python -m wamrc tables`: Case 2's Tables 2-5 and Figs. 14-34 (thesis section 5.5), rerun on
the MuJoCo plant, each number printed beside the thesis' own, and a summary of which of the
thesis' conclusions hold here.

Tables (metrics of Table 1: int |e_i| dt and int |u_i| dt over [17, 60] s and [0, 60] s):
- Table 2: trajectory A, joint 2, D0, the 7 friction rows (d0, d1);
- Table 3: trajectory A, joint 2, no friction, descriptions D0-D3;
- Table 4: trajectory B, joints 1-3, D0, the 7 friction rows;
- Table 5: trajectory B, joints 1-3, no friction, descriptions D0-D3.
That is 20 distinct experiments per controller (the D0 / no-friction run is shared), run in
parallel worker processes. The thesis' plant was Gazebo/ODE with a KDL linearisation, ours is
MuJoCo with the generated model, so the numbers are compared for their conclusions only
(errata: Tables 4 and 5 even disagree with each other on the shared run). tables.md and the
checks of the thesis' conclusions are that reproduction, RC against the thesis' CT (64/16).

Baselines (baselines.md, baselines.csv, and the second part of summary.md): the same 20
experiments with the controllers of `VARIANTS` — the thesis' RC, its PD part alone (Krc = 0),
CT at its stiffness with r'' feed-forward (KP = -Kbar1 = 11,280, KD = 303 on the joints the RC
runs), the thesis' CT, and the as-built design of wamrc.design.lmi as RC and as CT at its
stiffness — with the feedback effort int |u - r''|, the RMS of u above 50 Hz and the peak
torque beside the tables' metrics, every joint of the arm, and every run where a joint
reaches its position range, its continuous torque or its velocity limit (the thesis' loop
has no saturation, so these are where a real arm would saturate). Sensing is the thesis'
(MuJoCo's exact q, qd, no latency, 1 ms); the loop as built is in Case 1's baselines and, for
the WAM on trajectory B, in the robustness study (wamrc.experiments.robustness).
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from gen.files import atomic_writer, write_atomically
from gen.robot import load
from wamrc.cli import check_output_folder, input_error, progress_bar
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.experiments.case2 import (
    METRICS,
    SIMULATION_OPTIONS,
    Experiment,
    Rollout,
    add_plant_arguments,
    load_generated,
    run,
)
from wamrc.experiments.figures import COLORS, label_axes, new_figure, save_figure
from wamrc.experiments.metrics import HIGH_FREQUENCY, STEADY_STATE_FROM, format_metric
from wamrc.experiments.outputs import SIGNALS
from wamrc.experiments.thesis_tables import CASE2_TABLES as THESIS
from wamrc.experiments.thesis_tables import Row
from wamrc.plant.simulator import PlantOptions

FRICTION_ROWS = ((0.0, 0.0), (0.0, 0.01), (0.0, 0.1), (0.01, 0.0), (0.01, 0.01), (0.1, 0.0), (0.1, 0.1))
DESCRIPTION_ROWS = ("D0", "D1", "D2", "D3")
COLUMNS = METRICS
"""(quantity, window start [s]) of the tables' column pairs, each RC then CT."""
COLUMN_TITLES = {("e", 17.0): "∫17-60 abs(e)", ("u", 17.0): "∫17-60 abs(u)", ("e", 0.0): "∫0-60 abs(e)",
                 ("u", 0.0): "∫0-60 abs(u)"}
MAX_DURATION = 600.0
"""s per rollout (the tables run 120)."""
FIGURE_JOINTS = (0, 1, 2)
"""Joints whose signals are kept for the figures (the thesis plots joints 1-3)."""


@dataclass(frozen=True)
class TableSpec:
    """One of Tables 2-5: its trajectory, the joints it reports (1-based) and its rows, friction
    pairs (d0, d1) [N m s/rad] with description D0 or descriptions with no friction."""

    number: int
    trajectory: str
    joints: tuple[int, ...]
    rows: tuple[Row, ...]
    caption: str

    def experiment(self, row: Row, controller: str, duration: float,
                   gains: RepetitiveGains = THESIS_GAINS) -> Experiment:
        """The experiment behind `row` of this table for `controller` (wamrc.experiments.case2
        CONTROLLERS) with the RC gains `gains`."""
        extra = dict(gains=(gains.kp, gains.kd, gains.krc))
        if isinstance(row, str):
            return Experiment(self.trajectory, controller, row, (0.0, 0.0), duration, **extra)
        return Experiment(self.trajectory, controller, "D0", row, duration, **extra)


TABLES = (
    TableSpec(2, "A", (2,), FRICTION_ROWS, "trajectory A, friction (model-structure error), D0"),
    TableSpec(3, "A", (2,), DESCRIPTION_ROWS, "trajectory A, parametric error, no friction"),
    TableSpec(4, "B", (1, 2, 3), FRICTION_ROWS, "trajectory B, friction (model-structure error), D0"),
    TableSpec(5, "B", (1, 2, 3), DESCRIPTION_ROWS, "trajectory B, parametric error, no friction"),
)

# Figs. 14-34: (first figure number, trajectory, description, friction, signals, joints 1-based)
FIGURES = (
    (14, "A", "D0", (0.0, 0.0), ("position", "error", "nu", "torque"), (2,)),
    (18, "A", "D0", (0.1, 0.1), ("position", "error", "nu", "torque"), (2,)),
    (22, "A", "D3", (0.0, 0.0), ("position", "error", "nu", "torque"), (2,)),
    (26, "B", "D0", (0.0, 0.0), ("error",), (1, 2, 3)),
    (29, "B", "D0", (0.1, 0.1), ("error",), (1, 2, 3)),
    (32, "B", "D3", (0.0, 0.0), ("error",), (1, 2, 3)),
)


def experiments(duration: float) -> list[Experiment]:
    """Every distinct experiment of Tables 2-5, both controllers, in a fixed order."""
    unique: dict[Experiment, None] = {}
    for table in TABLES:
        for row in table.rows:
            for controller in ("rc", "ct"):
                unique[table.experiment(row, controller, duration)] = None
    return list(unique)


@dataclass(frozen=True)
class Variant:
    """One controller of the baseline tables: its label, case2 controller and RC gains."""

    label: str
    controller: str
    gains: RepetitiveGains = THESIS_GAINS


def variants(as_built: RepetitiveGains) -> tuple[Variant, ...]:
    """The baselines' controllers, the thesis' RC and CT first (the reproduction), with the
    as-built design's gains `as_built` (wamrc.design.lmi.DesignSpec.as_built)."""
    k1, k2, _ = THESIS_GAINS.kbar
    a1, a2, _ = as_built.kbar
    return (Variant("RC, thesis gains", "rc"), Variant("CT, thesis (64/16)", "ct"),
            Variant("PD part of the thesis RC (Krc = 0)", "pd"),
            Variant(f"CT at the thesis RC's stiffness ({-k1:.5g}/{-k2:.4g}, r'')", "ct-rc"),
            Variant("RC, as-built design", "rc", as_built),
            Variant(f"CT at the as-built RC's stiffness ({-a1:.5g}/{-a2:.4g}, r'')", "ct-rc", as_built))


def as_built_gains() -> RepetitiveGains:
    """The as-built design at the thesis' settings (1 kHz and 500 Hz, latency 1, difference)."""
    from wamrc.design.lmi import DesignSpec, design_gains

    return design_gains(DesignSpec.as_built()).gains


def baseline_experiments(duration: float, table_variants: tuple[Variant, ...]) -> list[Experiment]:
    """Every distinct experiment of Tables 2-5 for every variant beyond the reproduction's."""
    reproduction = set(experiments(duration))
    unique: dict[Experiment, None] = {}
    for table in TABLES:
        for row in table.rows:
            for variant in table_variants:
                experiment = table.experiment(row, variant.controller, duration, variant.gains)
                if experiment not in reproduction:
                    unique[experiment] = None
    return list(unique)


def _figure_experiment(experiment: Experiment) -> bool:
    """A reproduction run (thesis RC or CT) that one of Figs. 14-34 shows."""
    return (experiment.controller in ("rc", "ct")
            and experiment.gains == (THESIS_GAINS.kp, THESIS_GAINS.kd, THESIS_GAINS.krc)
            and any((experiment.trajectory, experiment.description, experiment.friction) == (t, d, f)
                    for _, t, d, f, _, _ in FIGURES))


@dataclass
class Result:
    """What a worker sends back: metrics per joint and, for figure runs, joints 1-3 signals."""

    experiment: Experiment
    metrics: dict[str, list[float]]
    wall_time: float
    cpu_time: float
    samples_at_joint_limits: int
    rollout: Rollout | None
    limits: dict[str, list[int]] | None = None


def _run_one(job: tuple[Experiment, PlantOptions, str | None]) -> Result:
    experiment, options, generated = job
    robot = load("wam7")
    rollout = run(experiment, robot, plant_options=options, generated=generated)
    kept = None
    if _figure_experiment(experiment):
        columns = list(FIGURE_JOINTS)
        kept = replace(rollout, reference=rollout.reference[:, columns], q=rollout.q[:, columns],
                       qd=rollout.qd[:, columns], nu=rollout.nu[:, columns], tau=rollout.tau[:, columns],
                       q_measured=None, qd_measured=None, tau_applied=None, effort=None,
                       reference_acceleration=None)
    return Result(experiment, rollout.metrics(), rollout.wall_time, rollout.info["cpu_time_s"],
                  rollout.info["samples_at_joint_limits"], kept, rollout.info["limits"])


def run_all(jobs: list[Experiment], options: PlantOptions, generated: str | None, processes: int,
            label: str) -> dict[Experiment, Result]:
    """Run `jobs` on `processes` worker processes (1: in this process), with a progress bar."""
    work = [(experiment, options, generated) for experiment in jobs]
    results = {}
    with progress_bar(len(work), label) as progress:
        if processes == 1:
            for item in work:
                result = _run_one(item)
                results[result.experiment] = result
                progress.update()
        else:
            with multiprocessing.get_context("spawn").Pool(processes) as pool:
                for result in pool.imap_unordered(_run_one, work):
                    results[result.experiment] = result
                    progress.update()
    return results


def ours(results: dict[Experiment, Result], table: TableSpec, joint: int, row: Row,
         duration: float) -> tuple[float, ...]:
    """Our 8 numbers of one table row, in the thesis' column order."""
    values = []
    for quantity, start in COLUMNS:
        for controller in ("rc", "ct"):
            metrics = results[table.experiment(row, controller, duration)].metrics
            values.append(metrics[f"{quantity}_{start:g}"][joint - 1])
    return tuple(values)


def _row_label(row: Row) -> str:
    return row if isinstance(row, str) else f"{row[0]:g}, {row[1]:g}"


def markdown_tables(results: dict[Experiment, Result], duration: float, options: PlantOptions) -> str:
    """tables.md: Tables 2-5, every cell ours beside the thesis'."""
    lines = ["# Case 2: Tables 2-5 on the MuJoCo plant", "",
             "Each cell: **ours** / thesis; ∫a-b abs(x) is the integral of abs(x) dt from a s to b s "
             "(b = the run's duration). e in rad s, u (= nu) in rad/s. "
             f"Plant: MuJoCo, {describe_plant(options)}.", ""]
    for table in TABLES:
        lines += [f"## Table {table.number}: {table.caption}", ""]
        first = "description" if isinstance(table.rows[0], str) else "d0, d1"
        for joint in table.joints:
            lines += [f"Joint {joint}:", ""]
            header = [first] + [f"{COLUMN_TITLES[c]} {controller}" for c in COLUMNS for controller in ("RC", "CT")]
            lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            for row in table.rows:
                mine = ours(results, table, joint, row, duration)
                thesis = THESIS[table.number][joint][row]
                cells = [f"**{format_metric(m, COLUMNS[i // 2][0])}** / {format_metric(t, COLUMNS[i // 2][0])}"
                         for i, (m, t) in enumerate(zip(mine, thesis))]
                lines.append(f"| {_row_label(row)} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def describe_plant(options: PlantOptions) -> str:
    """The plant's integrator and step, for the reports."""
    return f"{options.integrator} integrator, {options.timestep * 1e6:g} us step, controller every 1 ms"


def write_csv(path: Path, results: dict[Experiment, Result], duration: float) -> None:
    """tables.csv: one line per cell of Tables 2-5 (ours and the thesis')."""
    with atomic_writer(path) as stream:
        writer = csv.writer(stream)
        writer.writerow(["table", "trajectory", "joint", "row", "quantity", "window_s", "controller", "ours", "thesis"])
        for table in TABLES:
            for joint in table.joints:
                for row in table.rows:
                    mine = ours(results, table, joint, row, duration)
                    thesis = THESIS[table.number][joint][row]
                    for i, (m, t) in enumerate(zip(mine, thesis)):
                        quantity, start = COLUMNS[i // 2]
                        writer.writerow([table.number, table.trajectory, joint, _row_label(row), quantity,
                                         f"{start:g}-{duration:g}", ("RC", "CT")[i % 2], f"{m:.6g}", t])


@dataclass
class Check:
    """One conclusion of the thesis, evaluated on our numbers and on the thesis' own."""

    claim: str
    holds: bool
    evidence: str
    thesis_holds: bool | None
    thesis_evidence: str


Lookup = Callable[[TableSpec, int, Row, str, str], float]
"""value(table, joint, row, controller, column key "e_17" | "u_17" | "e_0" | "u_0")."""
_THESIS_INDEX = {"e_17": 0, "u_17": 2, "e_0": 4, "u_0": 6}


def our_lookup(results: dict[Experiment, Result], duration: float) -> Lookup:
    """The `Lookup` of our numbers."""
    def value(table: TableSpec, joint: int, row: Row, controller: str, key: str) -> float:
        return results[table.experiment(row, controller, duration)].metrics[key][joint - 1]
    return value


def thesis_lookup(table: TableSpec, joint: int, row: Row, controller: str, key: str) -> float:
    """The `Lookup` of the thesis' printed numbers."""
    return THESIS[table.number][joint][row][_THESIS_INDEX[key] + (controller == "ct")]


def _claims(value: Lookup) -> list[tuple[str, bool, str]]:
    """(claim, holds, evidence) of every checked conclusion, from one source of numbers."""
    claims = []
    for table in TABLES:
        kind = "friction" if table.number in (2, 4) else "parametric error"
        for joint in table.joints:
            where = f"Table {table.number}, joint {joint}"
            rc = np.array([value(table, joint, row, "rc", "e_17") for row in table.rows])
            ct = np.array([value(table, joint, row, "ct", "e_17") for row in table.rows])
            rc_range, ct_range = np.ptp(rc), np.ptp(ct)
            claims.append((
                f"{where}: RC's steady-state error hardly varies with {kind}, unlike CT's "
                "(range of RC's ∫17-60 abs(e) over the rows < 10 % of CT's range)",
                bool(rc_range < 0.1 * ct_range),
                f"RC {rc.min():.3g}-{rc.max():.3g}, CT {ct.min():.3g}-{ct.max():.3g}"))
            claims.append((
                f"{where}: CT's steady-state error grows with {kind} (last row above the first)",
                bool(ct[-1] > ct[0]),
                f"CT {ct[0]:.3g} ({_row_label(table.rows[0])}) -> {ct[-1]:.3g} ({_row_label(table.rows[-1])})"))
            ratio = ct / rc
            claims.append((
                f"{where}: RC's steady-state error is below CT's in every row",
                bool((rc < ct).all()), f"CT/RC of ∫17-60 abs(e) {ratio.min():.3g}-{ratio.max():.3g}"))
            effort = np.array([value(table, joint, row, "rc", "u_0") / value(table, joint, row, "ct", "u_0")
                               for row in table.rows])
            claims.append((
                f"{where}: similar control effort (RC/CT of ∫0-60 abs(u) within 0.9-1.1 in every row)",
                bool(((effort > 0.9) & (effort < 1.1)).all()), f"RC/CT {effort.min():.3f}-{effort.max():.3f}"))
    a, b = TABLES[0], TABLES[2]
    ct_a, ct_b = value(a, 2, (0.0, 0.0), "ct", "e_17"), value(b, 2, (0.0, 0.0), "ct", "e_17")
    claims.append(("CT's joint-2 error (D0, no friction) is larger on trajectory B (joints 2 and 3 periodic) "
                   "than on A", bool(ct_b > ct_a), f"CT ∫17-60 abs(e2): A {ct_a:.3g}, B {ct_b:.3g}"))
    return claims


def conclusions(results: dict[Experiment, Result], duration: float) -> list[Check]:
    """The thesis' conclusions (sections 5.5.3-5.5.7), on our numbers and on the thesis'."""
    ours_claims, thesis_claims = _claims(our_lookup(results, duration)), _claims(thesis_lookup)
    checks = [Check(claim, holds, evidence, thesis_holds, thesis_evidence)
              for (claim, holds, evidence), (_, thesis_holds, thesis_evidence) in zip(ours_claims, thesis_claims)]
    limits = {e.name: r.samples_at_joint_limits for e, r in sorted(results.items(), key=lambda item: item[0].name)
              if r.samples_at_joint_limits}  # sorted: the workers finish in any order
    checks.append(Check("No run reaches a joint limit (the thesis chose references far from them)", not limits,
                        "runs at a limit (samples): " + (", ".join(f"{k} ({v})" for k, v in limits.items()) or "none"),
                        None, "not reported"))
    return checks


def summary_markdown(checks: list[Check], results: dict[Experiment, Result], integrator_check: str,
                     baselines: str = "") -> str:
    """summary.md: every checked conclusion on our numbers and the thesis', the run costs, and
    the `baselines` section (`baselines_summary`)."""
    held = sum(check.holds for check in checks)
    walls = [r.wall_time for r in results.values()]
    cpus = [r.cpu_time for r in results.values()]
    lines = ["# Case 2: which of the thesis' conclusions hold on the MuJoCo plant", "",
             f"{held} of {len(checks)} checks hold on our numbers (the column 'thesis' applies the same test to "
             f"the thesis' own Tables 2-5). Rollouts: {len(results)}, each of 60,000 controller samples and "
             f"600,000 plant steps; per rollout {min(cpus):.2f}-{max(cpus):.2f} s CPU, "
             f"{min(walls):.2f}-{max(walls):.2f} s wall (parallel workers on a shared machine).", "",
             "These checks are the thesis' comparison as it made it: its RC, whose PD part has KP = 11,280 and "
             "KD = 303, against CT with KP = 64, KD = 16, with exact q and qd and no latency. What they rest on "
             "(RC against its own PD part and against CT at its stiffness) is in the second part of this file "
             "when the baselines were run.", "",
             "Differences from the thesis' setup that matter when reading the numbers: the plant is the "
             "generated model itself (MuJoCo agrees with it to 1e-15), so CT with D0 and no friction is "
             "limited only by the 1 ms zero-order hold (and the plant integrator, see below), where the "
             "thesis' Gazebo/ODE plant and KDL linearisation disagreed; friction is exactly eq. 169 on every "
             "joint with the WAM's transmission ratios; D1-D3 scale the COM and the COM inertia tensor of every "
             "link of the AC-02 WAM (our robot file), not of the thesis' URDF.", "",
             "| ours | thesis | claim | our numbers | thesis' numbers |", "|---|---|---|---|---|"]

    def verdict(value: bool | None) -> str:
        return "n/a" if value is None else ("yes" if value else "**no**")

    for check in checks:
        lines.append(f"| {verdict(check.holds)} | {verdict(check.thesis_holds)} | {check.claim} | "
                     f"{check.evidence} | {check.thesis_evidence} |")
    lines += ["", "## Integrator check", "", integrator_check, ""]
    if baselines:
        lines += [baselines, ""]
    return "\n".join(lines)


def baselines_summary(results: dict[Experiment, Result], duration: float, table_variants: tuple[Variant, ...],
                      robot) -> str:
    """The second part of summary.md: the baseline checks, the limit flags of every run and
    every joint of the arm."""
    checks = baseline_checks(results, duration, table_variants)
    flags = limit_flags(results, robot)
    checks.append(Check("No run reaches a joint's position range, continuous torque or velocity limit",
                        not flags, f"{len(flags)} of {len(results)} runs do (listed below)", None, "n/a"))
    lines = ["# At equal stiffness: what the repetitive element contributes", "",
             f"{sum(c.holds for c in checks)} of {len(checks)} checks hold. All these numbers are for the "
             "thesis' sensing (exact q and qd from MuJoCo, no latency, Ts = 1 ms); with the WAM's encoder, a "
             "differenced or filtered velocity and one sample of latency see Case 1's baselines (`python -m wamrc "
             "case1`, baselines.md) and, for the WAM on trajectory B at 1 kHz and 500 Hz, the robustness study "
             "(`python -m wamrc robustness`, robustness.md). The thesis' comparison (above) sets an RC whose PD part has KP = 11,280, KD = 303 "
             "against CT with KP = 64, KD = 16; here each RC also meets its own PD part (what the repetitive "
             "element adds) and CT at its stiffness with r'' (what stiffness and feed-forward add).", "",
             "| ours | claim | our numbers |", "|---|---|---|"]
    for check in checks:
        lines.append(f"| {'yes' if check.holds else '**no**'} | {check.claim} | {check.evidence} |")
    lines += ["", "## Runs that reach a limit", ""]
    lines += [f"- {name}: {text}" for name, text in flags.items()] or ["none"]
    lines += ["", all_joints_markdown(results, duration, table_variants, flags)]
    return "\n".join(lines)


BASELINE_COLUMNS = (("e_17", "∫17-60 abs(e)"), ("u_0", "∫0-60 abs(u)"), ("feedback_0", "∫0-60 abs(u - r'')"),
                    ("u_hf", f"RMS u > {HIGH_FREQUENCY:g} Hz"), ("tau_peak", "max abs(tau) [N m]"))
"""The baseline tables' metrics (wamrc.experiments.runner.Rollout.metrics): key and title."""


def _variant_value(results: dict[Experiment, Result], table: TableSpec, variant: Variant, row: Row,
                   duration: float, key: str, joint: int) -> float:
    return results[table.experiment(row, variant.controller, duration, variant.gains)].metrics[key][joint - 1]


def baselines_markdown(results: dict[Experiment, Result], duration: float, table_variants: tuple[Variant, ...],
                       options: PlantOptions) -> str:
    """baselines.md: Tables 2-5 with every variant, one line per (row, controller)."""
    lines = ["# Case 2: Tables 2-5 with baselines at equal stiffness", "",
             "Every controller on the joints the thesis' RC runs (joint 2 for A, all for B; the other joints "
             "CT 64/16): the thesis' RC, its PD part alone (Kbar3 = Krc = 0, no r''), CT at its stiffness "
             "with r'' feed-forward, the thesis' CT (the reproduction rows), and the as-built design "
             "(wamrc.design.lmi) with CT at its stiffness. Sensing as in the thesis: MuJoCo's exact q and "
             "qd, no latency, 1 ms (the loop as built: Case 1's baselines and `python -m wamrc robustness`). ∫0-60 abs(u - r'') is "
             f"the feedback effort; the RMS of u above {HIGH_FREQUENCY:g} Hz is over 17-60 s. "
             f"Plant: MuJoCo, {describe_plant(options)}.", ""]
    for table in TABLES:
        lines += [f"## Table {table.number}: {table.caption}", ""]
        first = "description" if isinstance(table.rows[0], str) else "d0, d1"
        for joint in table.joints:
            lines += [f"Joint {joint}:", "", f"| {first} | controller | "
                      + " | ".join(title for _, title in BASELINE_COLUMNS) + " |",
                      "|---|---|" + "---|" * len(BASELINE_COLUMNS)]
            for row in table.rows:
                for variant in table_variants:
                    cells = [_format_baseline(_variant_value(results, table, variant, row, duration, key, joint), key)
                             for key, _ in BASELINE_COLUMNS]
                    lines.append(f"| {_row_label(row)} | {variant.label} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def _format_baseline(value: float, key: str) -> str:
    return f"{value:.3e}" if key == "e_17" else f"{value:.4g}"


def write_baselines_csv(path: Path, results: dict[Experiment, Result], duration: float,
                        table_variants: tuple[Variant, ...]) -> None:
    """baselines.csv: one line per (run, joint) for every joint of the arm: the run, the
    controller, every metric, and the samples at the joint's position / effort / velocity limit."""
    keys = ("e_17", "u_17", "e_0", "u_0", "feedback_0", "u_hf", "tau_peak")
    labels = {(v.controller, (v.gains.kp, v.gains.kd, v.gains.krc)): v.label for v in table_variants}
    with atomic_writer(path) as stream:
        writer = csv.writer(stream)
        writer.writerow(["experiment", "trajectory", "controller", "kp", "kd", "krc", "description", "d0", "d1",
                         "joint", *keys, "samples_at_position_limit", "samples_over_effort",
                         "samples_over_velocity"])
        for experiment in sorted(results, key=lambda e: e.name):
            result = results[experiment]
            label = labels.get((experiment.controller, experiment.gains), experiment.controller)
            for j in range(len(result.metrics["e_17"])):
                limits = result.limits or {}
                writer.writerow([experiment.name, experiment.trajectory, label, *(f"{g:.7g}" for g in experiment.gains),
                                 experiment.description, f"{experiment.friction[0]:g}", f"{experiment.friction[1]:g}",
                                 j + 1, *(f"{result.metrics[key][j]:.6g}" for key in keys),
                                 *(limits.get(kind, [0] * 7)[j] for kind in ("position", "effort", "velocity"))])


def limit_flags(results: dict[Experiment, Result], robot) -> dict[str, str]:
    """For every run where some joint reaches a limit: which joints, which limit, how long and
    the peak torque against the continuous torque, e.g. "joint 6: position 1,234 samples"."""
    flags = {}
    for experiment, result in sorted(results.items(), key=lambda item: item[0].name):
        limits = result.limits or {}
        parts = []
        for j, link in enumerate(robot.links):
            for kind in ("position", "effort", "velocity"):
                count = limits.get(kind, [0] * robot.ndof)[j]
                if count:
                    detail = (f" (peak {result.metrics['tau_peak'][j]:.3g} N m > {link.effort:g})"
                              if kind == "effort" else "")
                    parts.append(f"joint {j + 1} {kind} {count} samples{detail}")
        if parts:
            flags[experiment.name] = "; ".join(parts)
    return flags


def baseline_checks(results: dict[Experiment, Result], duration: float,
                    table_variants: tuple[Variant, ...]) -> list[Check]:
    """The comparisons the baselines make possible, per table and joint (ours only): what the
    repetitive element contributes (RC vs its PD part), what stiffness and feed-forward
    contribute (CT at the RC's stiffness vs CT 64/16), RC vs CT at equal stiffness, the
    feedback effort at equal stiffness, and the as-built design against the thesis' RC."""
    by = {(v.controller, v.gains): v for v in table_variants}
    rc, ct, pd, stiff = (by[(c, THESIS_GAINS)] for c in ("rc", "ct", "pd", "ct-rc"))
    as_built = next(v for v in table_variants if v.controller == "rc" and v.gains != THESIS_GAINS)
    as_built_stiff = next(v for v in table_variants if v.controller == "ct-rc" and v.gains != THESIS_GAINS)
    checks = []
    for table in TABLES:
        for joint in table.joints:
            where = f"Table {table.number}, joint {joint}"

            def values(variant: Variant, key: str = "e_17") -> np.ndarray:
                return np.array([_variant_value(results, table, variant, row, duration, key, joint)
                                 for row in table.rows])

            e = {v: values(v) for v in (rc, ct, pd, stiff, as_built, as_built_stiff)}
            for claim, (mine, mine_name), (other, other_name) in (
                    ("the repetitive element: RC's ∫17-60 abs(e) below its PD part's",
                     (e[rc], "RC"), (e[pd], "PD part")),
                    ("stiffness and r'': CT at the RC's stiffness below CT 64/16",
                     (e[stiff], "CT at RC stiffness"), (e[ct], "CT 64/16")),
                    ("equal stiffness: the thesis' RC below CT at its stiffness",
                     (e[rc], "RC"), (e[stiff], "CT at its stiffness")),
                    ("the as-built design's RC below the thesis' RC",
                     (e[as_built], "as-built RC"), (e[rc], "thesis RC")),
                    ("equal stiffness: the as-built RC below CT at its stiffness",
                     (e[as_built], "as-built RC"), (e[as_built_stiff], "CT at its stiffness"))):
                ratio = other / mine
                checks.append(Check(f"{where}: {claim}, in every row", bool((mine < other).all()),
                                    f"{other_name} / {mine_name} = {ratio.min():.3g}-{ratio.max():.3g}",
                                    None, "n/a"))
            effort = values(rc, "feedback_0") / values(stiff, "feedback_0")
            checks.append(Check(f"{where}: equal stiffness: RC's feedback effort ∫0-60 abs(u - r'') within 0.5-2 of "
                                "CT's at its stiffness, in every row", bool(((effort > 0.5) & (effort < 2.0)).all()),
                                f"RC/CT {effort.min():.3g}-{effort.max():.3g}", None, "n/a"))
    return checks


def all_joints_markdown(results: dict[Experiment, Result], duration: float, table_variants: tuple[Variant, ...],
                        flags: dict[str, str]) -> str:
    """Every joint of the arm: ∫17-60 abs(e) of joints 1-7 per run, and the runs' limit flags."""
    ndof = len(next(iter(results.values())).metrics["e_17"])
    lines = ["## Every joint of the arm", "",
             "∫17-60 abs(e_j) [rad s] of every joint, for every run of Tables 2-5 and every controller "
             "(the tables report only joint 2, or joints 1-3); limits: the joints that reach their position "
             "range, continuous torque (`effort` of the robot file) or velocity limit, in samples.", "",
             "| trajectory | row | controller | " + " | ".join(f"joint {j + 1}" for j in range(ndof)) + " | limits |",
             "|---|---|---|" + "---|" * (ndof + 1)]
    seen = set()
    for table in TABLES:
        for row in table.rows:
            for variant in table_variants:
                experiment = table.experiment(row, variant.controller, duration, variant.gains)
                if experiment in seen:
                    continue
                seen.add(experiment)
                values = results[experiment].metrics["e_17"]
                lines.append(f"| {table.trajectory} | {_row_label(row)} | {variant.label} | "
                             + " | ".join(f"{v:.3g}" for v in values) + f" | {flags.get(experiment.name, '')} |")
    return "\n".join(lines)


def integrator_check(results: dict[Experiment, Result], duration: float, options: PlantOptions,
                     generated: str | None, processes: int) -> str:
    """Rerun Table 3's D0 and D3 rows with RK4 at the same 100 us step and compare."""
    table = TABLES[1]
    jobs = [table.experiment(row, controller, duration) for row in ("D0", "D3") for controller in ("rc", "ct")]
    rk4 = run_all(jobs, replace(options, integrator="RK4"), generated, processes, "tables: RK4 check")
    lines = ["Table 3 rows D0 and D3 (joint 2) rerun with RK4 at the same 100 us step "
             f"(the tables above use {options.integrator}):", "",
             f"| experiment | column | {options.integrator} | RK4 | relative difference |", "|---|---|---|---|---|"]
    for experiment in jobs:
        for quantity, start in COLUMNS:
            key = f"{quantity}_{start:g}"
            default, accurate = results[experiment].metrics[key][1], rk4[experiment].metrics[key][1]
            lines.append(f"| {experiment.name} | {COLUMN_TITLES[(quantity, start)]} | {default:.6g} | {accurate:.6g} | "
                         f"{abs(default - accurate) / abs(accurate):.2e} |")
    return "\n".join(lines)


def plot_figures(results: dict[Experiment, Result], duration: float, out_dir: Path) -> list[Path]:
    """Figs. 14-34 as PNG: RC and CT of one experiment per figure, full run and last 3 s."""
    paths = []
    for first, trajectory, description, friction, signals, joints in FIGURES:
        number = first
        runs = {c.upper(): results[Experiment(trajectory, c, description, friction, duration)].rollout
                for c in ("rc", "ct")}
        for joint in joints:
            for signal in signals:
                paths.append(_plot(runs, signal, joint, number, trajectory, description, friction, out_dir))
                number += 1
    return paths


def _plot(runs: dict[str, Rollout], signal: str, joint: int, number: int, trajectory: str,
          description: str, friction: tuple[float, float], out_dir: Path) -> Path:
    ylabel, extract = SIGNALS[signal]
    column = FIGURE_JOINTS.index(joint - 1)
    title = (f"Fig. {number}: trajectory {trajectory}, joint {joint}, {signal}; linearisation {description}, "
             f"plant D0, d0 = {friction[0]:g}, d1 = {friction[1]:g} N m s/rad")
    figure, axes = new_figure(rows=2, title=title, size=(10.0, 7.0), sharex=False)
    any_run = next(iter(runs.values()))
    tail = any_run.time >= any_run.time[-1] - 3.0
    for ax, window, subtitle in ((axes[0], slice(None), "whole run"), (axes[1], tail, "last 3 s (steady state)")):
        for label, rollout in runs.items():
            ax.plot(rollout.time[window], extract(rollout)[window, column], color=COLORS[label],
                    linewidth=0.8, label=label)
        if signal == "position":
            ax.plot(any_run.time[window], any_run.reference[window, column], color=COLORS["reference"],
                    linewidth=0.8, linestyle="--", label="reference")
        label_axes(ax, "time t [s]", ylabel.replace(" [", f" (joint {joint}) ["), title=subtitle)
    return save_figure(figure, out_dir / f"fig{number}.png")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time per rollout [s] (default 60)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes (default %(default)s)")
    add_plant_arguments(parser)
    parser.add_argument("--no-integrator-check", action="store_true",
                        help="skip rerunning Table 3's D0 and D3 rows with RK4")
    parser.add_argument("--no-baselines", action="store_true",
                        help="only the reproduction (thesis RC vs CT): skip the baselines' 80 rollouts")
    parser.add_argument("--out", type=Path, default=Path("results/tables"), help="output folder")


def main(args: argparse.Namespace) -> int:
    if not STEADY_STATE_FROM < args.duration <= MAX_DURATION:
        raise input_error("tables", f"--duration must exceed {STEADY_STATE_FROM:g} s (the steady-state "
                          f"columns start there) and be at most {MAX_DURATION:g} s, got {args.duration:g}")
    if not 1 <= args.jobs <= 1024:
        raise input_error("tables", f"--jobs must be from 1 to 1024, got {args.jobs}")
    check_output_folder("tables", args.out)
    robot = load("wam7")
    load_generated(robot, args.generated, "tables")  # checked (and compiled) once, before the workers
    args.out.mkdir(parents=True, exist_ok=True)
    options = replace(SIMULATION_OPTIONS, integrator=args.integrator)
    reproduction = experiments(args.duration)
    table_variants: tuple[Variant, ...] = ()
    jobs = list(reproduction)
    if not args.no_baselines:
        from wamrc.design.lmi import DesignError

        try:
            table_variants = variants(as_built_gains())
        except DesignError as error:
            raise input_error("tables", f"the as-built design of the baselines failed: {error}") from None
        jobs += baseline_experiments(args.duration, table_variants)
    every = run_all(jobs, options, args.generated, args.jobs, "tables")
    results = {experiment: every[experiment] for experiment in reproduction}
    write_atomically(args.out / "tables.md", markdown_tables(results, args.duration, options))
    write_csv(args.out / "tables.csv", results, args.duration)
    figures = plot_figures(results, args.duration, args.out / "figures")
    check_text = ("(skipped)" if args.no_integrator_check or options.integrator == "RK4"
                  else integrator_check(results, args.duration, options, args.generated, args.jobs))
    checks = conclusions(results, args.duration)
    baselines = ""
    if table_variants:
        write_atomically(args.out / "baselines.md", baselines_markdown(every, args.duration, table_variants, options))
        write_baselines_csv(args.out / "baselines.csv", every, args.duration, table_variants)
        baselines = baselines_summary(every, args.duration, table_variants, robot)
    write_atomically(args.out / "summary.md", summary_markdown(checks, results, check_text, baselines))
    print((args.out / "tables.md").read_text())
    print(f"{sum(c.holds for c in checks)} of {len(checks)} of the thesis' conclusions hold; "
          f"wrote {args.out}/tables.md, tables.csv, summary.md"
          + (", baselines.md, baselines.csv" if table_variants else "") + f" and {len(figures)} figures")
    return 0
