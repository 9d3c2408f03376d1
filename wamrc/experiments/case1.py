"""Case 1 of the thesis (section 5.4): the perfectly linearised joint 2 with friction; Table 1.

Plant (eq. 173): the linearised joint x1' = x2, x2' = a x1 + c x2 + b u + f(x) with the friction
acceleration f(x) = -(d0 + d1 |sin(R x1)|) x2 (eq. 172, R = 28.25), (a, c, b) the WAM's joint 2
feedback-linearised through its generated derivatives (wamrc.control.linearised_joint: the
double integrator a = c = 0, b = 1 to rounding, which the thesis assumes), starting at rest, reference eq. 179,
60 s, the 7 (d0, d1) rows of Table 1, for the repetitive (RC, eq. 140) and computed-torque (CT,
eq. 128) controllers. Metrics: int |e| dt and int |u| dt over [17, 60] s and [0, 60] s, with
u = nu, the acceleration input (errata: the tables' "int e dt" mean int |e| dt).

Two ways of simulating:

- `simulate_sampled`: what the thesis says it did (section 5.4.2): forward Euler at 1 ms, the
  controller updated every 1 ms and u held between updates. Integrals are left Riemann sums
  Ts sum_k |.|_k (exact for the held u).
- `simulate_continuous`: the continuous-time loop for a static law (CT), integrated with
  classical fourth-order Runge-Kutta at 1 ms in error coordinates, the integrals of |e| and
  |u| carried as two extra states. Halving the step changes no entry by more than 1e-6 (e)
  or 1e-3 (u), a hundredth of the printed resolution (tests/test_case1.py, slow); scipy's
  DOP853 at rtol 1e-10 agrees to the same level.

Which reproduces Table 1 (`run_repetitive`, `run_computed_torque`, `compare`; asserted entry
by entry in tests/test_case1.py):

- RC columns: forward Euler at 1 ms with the thesis' gains and L = 0.984 s (D = 984 samples;
  L = 0.984137 s gives the same D). 25 of 28 RC entries match to the printed digits; the
  full-horizon int |u| of rows (0.1, 0), (0.01, 0.01), (0.1, 0.1) do not (`UNREPRODUCED`
  gives what was tried, and why the printed values contradict the thesis' other rows). The
  RC numbers are those of the 1 ms discretisation itself: Euler at 0.1 ms gives
  int_17^60 |e| = 0.0025, semi-implicit Euler at 1 ms 0.0020, instead of 0.0028.
- CT columns: only the continuous-time simulation; forward Euler at 1 ms gives
  int_17^60 |e| = 0.0319 at d0 = d1 = 0 instead of 0.0000 (forward Euler's discretisation
  error on the double integrator, which the CT law leaves as a steady periodic error). All 28
  CT entries match, with rows (0, 0.01)/(0.01, 0) and (0, 0.1)/(0.1, 0) swapped in the
  thesis' full-horizon CT columns (errata).

Printed digits: the e columns are printed with 4 decimals; all 28 u entries end in 0
(324,30; 344,20; ...): they are 4 significant digits padded to 2 decimals. The proof is
CT at d = 0, where e = 0 and u = r'' exactly: int_17^60 |r''| dt = 43 * 0.3 (2 pi)^2 (2/pi) =
103.2 pi = 324.2124..., printed 324,20; and int_0^60 |r''| dt = 344.0022, printed 344,00.
So u entries are compared at 0.1, e entries at 0.0001 (`PRINTED_DECIMALS`).

Baselines and the loop as built (`baselines`, `simulate_digital`; the Table 1 reproduction
above is untouched). Table 1 compares an RC with CT at KP = 64, KD = 16; but the thesis' RC is,
without its repetitive state, a PD with KP = -Kbar1 = 11,280 and KD = 303, 176 times stiffer.
So every controller is run in the same digital loop, the joint (eq. 173, 60 s, the 7 friction
rows) integrated by RK4 at 0.5 ms under a zero-order hold of the controller's output, sampled
every Ts with the sensing of `SENSINGS`: "ideal" (the thesis': exact q and q', no latency),
and "as built" at 1 kHz and 500 Hz: the WAM's joint-2 encoder (4096 counts per motor turn
behind R = 28.25: steps of 2 pi / 115,712 rad, rounded to the nearest), the velocity as the
backward difference of the measured angle, and one sample of latency (the same conventions as
wamrc/plant/closed_loop.c). The controllers (`baseline_controllers`): for each RC (the
thesis' gains, the guaranteed-cost LMI gains, the as-built design of wamrc.design.lmi) also
its PD part alone (Kbar3 = Krc = 0: u = -Kbar1 e - Kbar2 e', no r'') and CT at its
stiffness with r'' feed-forward (KP = -Kbar1, KD = -Kbar2), and the thesis' CT (64/16) as the
reproduction row; so each table separates what the repetitive element contributes (RC vs
its PD part) from what stiffness and feed-forward contribute (PD part vs CT at that
stiffness vs CT 64/16). Metrics: int |e| over [17, 60] s, int |u| and the feedback effort
int |u - r''| over [0, 60] s, and the RMS of u above 50 Hz over [17, 60] s
(wamrc.experiments.metrics); a channel whose |q| exceeds DIVERGED is reported as diverged,
with the time.

`python -m wamrc case1 [--gains thesis|lmi|as-built] [--no-baselines] [--out DIR]` writes
table1.md, table1.csv, Figs. 6, 9, 10, 11 (PNG) and baselines.md, baselines.csv to DIR
(default results/case1/); with `--gains lmi` (or as-built) table1.md also holds the RC columns
with that design's gains (wamrc.design.lmi) next to the thesis' gains.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gen.files import atomic_writer, write_atomically
from wamrc.cli import check_output_folder, progress_bar
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.repetitive import (
    SAMPLE_TIME,
    THESIS_CUTOFF,
    THESIS_DELAY,
    Controller,
    RepetitiveController,
    corrected_delay,
    frequency_response,
)
from wamrc.control.linearised_joint import JointPlant, wam_joint_plant
from wamrc.experiments.figures import COLORS, label_axes, new_figure, save_figure
from wamrc.design.stability import Implementation
from wamrc.experiments.metrics import (
    HIGH_FREQUENCY,
    STEADY_STATE_FROM,
    absolute_integral,
    feedback_effort,
    format_metric,
    high_frequency_rms,
)
from wamrc.experiments.thesis_tables import TABLE1 as THESIS_TABLE1
from wamrc.plant.friction import CASE1_TRANSMISSION_RATIO, friction
from wamrc.trajectories import PeriodicReference, case1_reference

HORIZON = 60.0
"""Simulated time [s] (section 5.4.2)."""

ROWS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.0, 0.01), (0.0, 0.1), (0.01, 0.0), (0.1, 0.0), (0.01, 0.01), (0.1, 0.1))
"""The (d0, d1) [1/s] of Table 1's rows, in the thesis' order."""

QUANTITIES = ("e", "u")
WINDOWS = ("17-60", "0-60")
CONTROLLERS = ("RC", "CT")
COLUMNS: tuple[tuple[str, str, str], ...] = tuple(
    (quantity, window, controller) for window in WINDOWS for quantity in QUANTITIES
    for controller in CONTROLLERS)
"""Table 1's 8 columns as (quantity, window, controller), in the thesis' order."""

PRINTED_DECIMALS = {"e": 4, "u": 1}
"""Resolution at which the thesis' entries are compared (module docstring)."""

ERRATA_SWAPS: dict[tuple[str, str, str], dict[tuple[float, float], tuple[float, float]]] = {
    column: {(0.0, 0.01): (0.01, 0.0), (0.01, 0.0): (0.0, 0.01),
             (0.0, 0.1): (0.1, 0.0), (0.1, 0.0): (0.0, 0.1)}
    for column in (("e", "0-60", "CT"), ("u", "0-60", "CT"))}
"""Errata: in the full-horizon CT columns the thesis prints row a's value in row b."""

UNREPRODUCED: dict[tuple[tuple[float, float], tuple[str, str, str]], str] = {
    (row, ("u", "0-60", "RC")): (
        "not reproduced (ours 344.24 / 344.18 / 344.34 for rows (0.1,0) / (0.01,0.01) / "
        "(0.1,0.1), thesis 344.3 / 344.4 / 344.6). The same run matches the other 25 RC entries, "
        "including these rows' 17-60 s int|u|, so the thesis' surplus lies in 0-17 s. Tried, "
        "none reaches the printed values: L = 0.984137 s with a fractional delay, semi-implicit "
        "Euler, Euler at 0.1 ms, trapezoidal quadrature, the metric on u + f or u - f, and every "
        "corner of the gains' printed rounding (KP +-5, KD +-0.5, Krc +-5: changes < 0.002). "
        "The printed rows contradict each other: the friction's effect on int|u| is additive "
        "at d = 0.01 (ours: 344.1749 + 344.1773 - 344.1737 = 344.1785 vs 344.1788 simulated), "
        "and the thesis prints 344.2 for (0,0), (0,0.01) and (0.01,0) but 344.4 for (0.01,0.01)")
    for row in ((0.1, 0.0), (0.01, 0.01), (0.1, 0.1))}
"""Entries we could not reproduce, with what was tried."""

FIGURE_ROW = (0.1, 0.1)
"""The (d0, d1) of Figs. 9-11."""


@dataclass(frozen=True)
class Run:
    """One Case-1 simulation of len(rows) independent joints (channels), recorded on the grid.

    t: (K,) sample times; r: (K,) reference; q, e, u: (K, n_rows) position, error r - q and
    input nu at t; integrals: {(quantity, window): (n_rows,) array} of int |e| and int |u|,
    window "17-60" = [STEADY_STATE_FROM, horizon] and "0-60" = [0, horizon].
    """

    rows: tuple[tuple[float, float], ...]
    t: NDArray[np.float64]
    r: NDArray[np.float64]
    q: NDArray[np.float64]
    e: NDArray[np.float64]
    u: NDArray[np.float64]
    integrals: dict[tuple[str, str], NDArray[np.float64]]


def _coefficients(rows: Sequence[tuple[float, float]]) -> tuple[NDArray[np.float64], ...]:
    table = np.asarray(rows, dtype=float).reshape(-1, 2)
    if np.any(table < 0.0):
        raise ValueError(f"case1: friction coefficients must be non-negative, got {rows!r}")
    return table[:, 0], table[:, 1]


def _row_tuples(d0: NDArray[np.float64],
                d1: NDArray[np.float64]) -> tuple[tuple[float, float], ...]:
    return tuple((float(a), float(b)) for a, b in zip(d0, d1))


def simulate_sampled(controller: Controller, rows: Sequence[tuple[float, float]] = ROWS,
                     reference: PeriodicReference | None = None, horizon: float = HORIZON,
                     sample_time: float = SAMPLE_TIME, ratio: float = CASE1_TRANSMISSION_RATIO,
                     label: str = "case 1", plant: JointPlant | None = None) -> Run:
    """Forward Euler of eq. 173 at `sample_time`, `controller` stepped once per sample.

    `controller` must have one channel per row (e.g. RepetitiveController(gains, len(rows))).
    At step k: e_k = r_k - x1_k, u_k = controller.step(...), x1 += Ts x2, x2 += Ts (x2' + f),
    x2' the linearised joint's acceleration (`plant`, default wam_joint_plant()).
    """
    reference = case1_reference() if reference is None else reference
    plant = wam_joint_plant() if plant is None else plant
    d0, d1 = _coefficients(rows)
    steps = int(round(horizon / sample_time))
    t = np.arange(steps + 1) * sample_time
    r, rd, rdd = reference(t)
    q_log, u_log = np.zeros((steps + 1, d0.size)), np.zeros((steps + 1, d0.size))
    x1, x2 = np.zeros(d0.size), np.zeros(d0.size)
    controller.reset()
    with progress_bar(steps, label) as progress:
        for k in range(steps + 1):
            u = controller.step(r[k], rd[k], rdd[k], x1, x2)
            q_log[k], u_log[k] = x1, u
            x1, x2 = x1 + sample_time * x2, x2 + sample_time * (plant.acceleration(x1, x2, u)
                                                                + friction(x1, x2, d0, d1, ratio))
            if k % 1000 == 0:
                progress.update(1000)
    e_log = r[:, None] - q_log
    integrals = {}
    for quantity, log in (("e", e_log), ("u", u_log)):
        samples = log[:steps]
        integrals[(quantity, "17-60")] = absolute_integral(samples, sample_time, STEADY_STATE_FROM)
        integrals[(quantity, "0-60")] = absolute_integral(samples, sample_time)
    return Run(_row_tuples(d0, d1), t, r, q_log, e_log, u_log, integrals)


def simulate_continuous(controller: ComputedTorque, rows: Sequence[tuple[float, float]] = ROWS,
                        reference: PeriodicReference | None = None, horizon: float = HORIZON,
                        step: float = SAMPLE_TIME, ratio: float = CASE1_TRANSMISSION_RATIO,
                        label: str = "case 1", plant: JointPlant | None = None) -> Run:
    """The continuous-time loop of eq. 173 under a static law, by classical RK4 at `step`.

    Integrated in the error coordinates of eqs. 121-123, state (e, e', int|e|, int|u|) per row:
    with q = r - e, q' = r' - e', u = law(r, r', r'', q, q') and e'' = r'' - q'' - f(q, q'), q''
    the linearised joint's (`plant`, default wam_joint_plant(): u to rounding), so for the CT
    law and d = 0 the error stays exactly zero (up to rounding) instead of carrying the
    integrator's error on r. The law is evaluated at every RK stage with the exact reference;
    the integrals over [17, 60] s are differences of the quadrature states.
    """
    reference = case1_reference() if reference is None else reference
    plant = wam_joint_plant() if plant is None else plant
    d0, d1 = _coefficients(rows)
    steps = int(round(horizon / step))
    start = int(round(STEADY_STATE_FROM / step))
    r, rd, rdd = reference(np.arange(2 * steps + 1) * (step / 2.0))

    def derivative(index: int, state: NDArray[np.float64]) -> NDArray[np.float64]:
        e, ed = state[0], state[1]
        q, qd = r[index] - e, rd[index] - ed
        u = controller.step(r[index], rd[index], rdd[index], q, qd)
        return np.stack((ed, rdd[index] - plant.acceleration(q, qd, u) - friction(q, qd, d0, d1, ratio), np.abs(e),
                         np.abs(u)))

    state = np.zeros((4, d0.size))
    log = np.zeros((steps + 1, 4, d0.size))
    with progress_bar(steps, label) as progress:
        for k in range(steps):
            log[k] = state
            k1 = derivative(2 * k, state)
            k2 = derivative(2 * k + 1, state + (step / 2.0) * k1)
            k3 = derivative(2 * k + 1, state + (step / 2.0) * k2)
            k4 = derivative(2 * k + 2, state + step * k3)
            state = state + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if k % 1000 == 0:
                progress.update(1000)
    log[steps] = state
    t = np.arange(steps + 1) * step
    e, ed = log[:, 0], log[:, 1]
    grid = slice(None, None, 2)
    q = r[grid, None] - e
    u = controller.step(r[grid, None], rd[grid, None], rdd[grid, None], q, rd[grid, None] - ed)
    integrals = {}
    for quantity, index in (("e", 2), ("u", 3)):
        integrals[(quantity, "17-60")] = log[steps, index] - log[start, index]
        integrals[(quantity, "0-60")] = log[steps, index].copy()
    return Run(_row_tuples(d0, d1), t, r[grid], q, e, u, integrals)


@dataclass(frozen=True)
class Entry:
    """One cell of Table 1 compared with the thesis.

    ours: our value for this cell's own row; matches: the thesis' print equals it at the
    printed resolution. For a cell of the errata swaps, matching_row is the row whose value
    of ours the thesis prints here, and matching_value that value (else None).
    """

    row: tuple[float, float]
    column: tuple[str, str, str]
    thesis: float
    ours: float
    matches: bool
    cause: str
    matching_row: tuple[float, float] | None = None
    matching_value: float | None = None

    @property
    def difference(self) -> float:
        """ours - thesis (this row's own value)."""
        return self.ours - self.thesis

    @property
    def reproduced(self) -> bool:
        """The print is ours, for this row or (errata) for the swapped row."""
        return self.matches or self.matching_row is not None

    @property
    def flag(self) -> str:
        """`ok` (matches), `swap` (matches our value of matching_row), `NO` (differs)."""
        return "ok" if self.matches else "swap" if self.matching_row is not None else "NO"


def printed(value: float, quantity: str) -> float:
    """`value` rounded to the resolution of the thesis' printed entries (PRINTED_DECIMALS)."""
    return round(value, PRINTED_DECIMALS[quantity])


def compare(rc: Run, ct: Run) -> list[Entry]:
    """All 56 entries: thesis vs our value for the same row; where the errata swap two rows,
    also whether the print is our value of the other row; unreproduced entries explained."""
    runs = {"RC": rc, "CT": ct}
    entries = []
    for row in ROWS:
        for j, column in enumerate(COLUMNS):
            quantity, window, controller = column
            run = runs[controller]
            values = run.integrals[(quantity, window)]
            thesis = THESIS_TABLE1[row][j]
            ours = float(values[run.rows.index(row)])
            matches = printed(ours, quantity) == thesis
            partner = ERRATA_SWAPS.get(column, {}).get(row)
            partner_value = None if partner is None else float(values[run.rows.index(partner)])
            swapped = (not matches and partner_value is not None
                       and printed(partner_value, quantity) == thesis)
            if swapped:
                cause = (f"errata (rows swapped in the thesis): the printed value is ours for row "
                         f"({_row_text(partner)}), {format_metric(partner_value, quantity)}")
            elif not matches:
                cause = UNREPRODUCED.get((row, column), "unexplained")
            else:
                cause = ""
            entries.append(Entry(row, column, thesis, ours, matches, cause,
                                 matching_row=partner if swapped else None,
                                 matching_value=partner_value if swapped else None))
    return entries


def run_repetitive(gains: RepetitiveGains = THESIS_GAINS, delay: float = THESIS_DELAY,
                   cutoff: float = THESIS_CUTOFF) -> Run:
    """The RC columns' simulation: forward Euler at 1 ms, all 7 rows at once."""
    return simulate_sampled(RepetitiveController(gains, len(ROWS), delay, cutoff),
                            label="RC, Euler 1 ms")


def run_computed_torque(continuous: bool = True) -> Run:
    """The CT columns' simulation (KP = 64, KD = 16): continuous time (RK4) or Euler at 1 ms."""
    law = ComputedTorque.from_settling_time()
    if continuous:
        return simulate_continuous(law, label="CT, continuous (RK4 1 ms)")
    return simulate_sampled(law, label="CT, Euler 1 ms")


def _row_text(row: tuple[float, float]) -> str:
    return f"{row[0]:g}, {row[1]:g}"


def _column_text(column: tuple[str, str, str]) -> str:
    quantity, window, controller = column
    return f"int_{window}|{quantity}| {controller}"


def markdown(entries: list[Entry], runs: dict[str, Run], gains: RepetitiveGains,
             lmi: tuple[RepetitiveGains, Run] | None = None, label: str = "LMI") -> str:
    """table1.md: the comparison, the CT integration schemes, and optionally the LMI gains.

    `runs` holds "RC", "CT" (continuous) and "CT Euler".
    """
    lines = ["# Case 1, Table 1: thesis vs ours", "",
             f"RC: KP = {gains.kp:g}, KD = {gains.kd:g}, Krc = {gains.krc:g} (thesis), "
             f"L = {THESIS_DELAY} s, wc = 20 pi rad/s, forward Euler at 1 ms. CT: KP = 64, "
             "KD = 16, continuous time (RK4 at 1 ms). Each cell: thesis / ours; `ok` = equal at "
             "the printed resolution (e: 0.0001, u: 0.1; see wamrc/experiments/case1.py); `swap` = "
             "differs from ours but equals our value of the row the errata swap it with (named "
             "below); `NO` = differs (cause below). \"ours\" is always our value for the row "
             "itself.", "",
             "| d0, d1 | " + " | ".join(_column_text(c) for c in COLUMNS) + " |",
             "|---|" + "---|" * len(COLUMNS)]
    by_cell = {(entry.row, entry.column): entry for entry in entries}
    for row in ROWS:
        cells = []
        for column in COLUMNS:
            entry = by_cell[(row, column)]
            cells.append(f"{format_metric(entry.thesis, column[0])} / "
                         f"{format_metric(entry.ours, column[0])} {entry.flag}")
        lines.append(f"| {_row_text(row)} | " + " | ".join(cells) + " |")
    flags = [entry.flag for entry in entries]
    lines += ["", f"{sum(entry.reproduced for entry in entries)} of {len(entries)} entries are "
              f"reproduced: {flags.count('ok')} in their own row, {flags.count('swap')} in the "
              f"row the errata swap them with; {flags.count('NO')} are not.", ""]
    for cause in sorted({entry.cause for entry in entries if not entry.matches}):
        cells = [f"({_row_text(e.row)}) {_column_text(e.column)}" for e in entries
                 if not e.matches and e.cause == cause]
        lines.append(f"- {'; '.join(cells)}: {cause}")
    ct_columns = [c for c in COLUMNS if c[2] == "CT"]
    lines += ["", "## CT: forward Euler at 1 ms vs continuous time", "",
              "| d0, d1 | " + " | ".join(f"{_column_text(c)} {scheme}" for c in ct_columns
                                         for scheme in ("Euler", "cont.")) + " |",
              "|---|" + "---|" * 2 * len(ct_columns)]
    for i, row in enumerate(ROWS):
        cells = [format_metric(runs[name].integrals[c[:2]][i], c[0]) for c in ct_columns
                 for name in ("CT Euler", "CT")]
        lines.append(f"| {_row_text(row)} | " + " | ".join(cells) + " |")
    lines += ["", "Forward Euler at 1 ms does not reproduce the CT columns (it carries a steady "
              "error, 0.0319 instead of 0.0000 at d = 0); the continuous-time run reproduces "
              "all of them. The RC columns are reproduced by forward Euler at 1 ms."]
    if lmi is not None:
        lmi_gains, lmi_run = lmi
        rc_columns = [c for c in COLUMNS if c[2] == "RC"]
        lines += ["", f"## RC: the thesis' gains vs the {label} gains", "",
                  f"{label} gains (wamrc.design.lmi): KP = {lmi_gains.kp:.6g}, KD = {lmi_gains.kd:.6g}, "
                  f"Krc = {lmi_gains.krc:.6g}; L from eq. 139 (same D = 984 samples), "
                  "wc = 20 pi rad/s, forward Euler at 1 ms.", "",
                  "| d0, d1 | " + " | ".join(f"{_column_text(c)} {name}" for c in rc_columns
                                             for name in ("thesis", label)) + " |",
                  "|---|" + "---|" * 2 * len(rc_columns)]
        for i, row in enumerate(ROWS):
            cells = [f"{run.integrals[c[:2]][i]:.2e}" if c[0] == "e" else
                     format_metric(run.integrals[c[:2]][i], c[0])
                     for c in rc_columns for run in (runs["RC"], lmi_run)]
            lines.append(f"| {_row_text(row)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(path: Path, entries: list[Entry]) -> None:
    """table1.csv: one line per entry (thesis, ours for the row itself, difference, match:
    yes / swap (the print is ours for the row the cause names) / no, cause)."""
    with atomic_writer(path) as stream:
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(["d0", "d1", "quantity", "window", "controller", "thesis", "ours",
                         "difference", "printed_decimals", "matches", "cause"])
        for entry in entries:
            quantity, window, controller = entry.column
            writer.writerow([f"{entry.row[0]:g}", f"{entry.row[1]:g}", quantity, window,
                             controller, f"{entry.thesis:g}", f"{entry.ours:.10g}",
                             f"{entry.difference:.3g}", PRINTED_DECIMALS[quantity],
                             {"ok": "yes", "swap": "swap", "NO": "no"}[entry.flag], entry.cause])


def figure6(path: Path) -> Path:
    """Fig. 6: Bode plot of the ideal, filtered and delay-corrected H_rc (L = 1 s, wc = 8 pi)."""
    period, cutoff = 1.0, 8.0 * math.pi
    hertz = np.linspace(0.05, 5.0, 4000)
    omega = 2.0 * math.pi * hertz
    responses = {
        "ideal $H^*_{rc}$ (eq. 136), L = 1 s": frequency_response(omega, period),
        "filtered $H^F_{rc}$ (eq. 137), L = 1 s": frequency_response(omega, period, cutoff),
        f"corrected $H^C_{{rc}}$ (eq. 139), L = {corrected_delay(period, cutoff):.4f} s":
            frequency_response(omega, corrected_delay(period, cutoff), cutoff)}
    figure, axes = new_figure(rows=2, title="Fig. 6: repetitive element, $L_{Ref}$ = 1 s, "
                                            "$\\omega_c$ = 8$\\pi$ rad/s")
    styles = ("-", "--", "-")
    colors = ("0.55", "tab:orange", "tab:blue")
    for (label, response), style, color in zip(responses.items(), styles, colors):
        axes[0].plot(hertz, 20.0 * np.log10(np.abs(response)), style, color=color, label=label)
        axes[1].plot(hertz, np.degrees(np.angle(response)), style, color=color, label=label)
    for ax in axes:
        for k in range(1, 6):
            ax.axvline(k, color="black", linewidth=0.6, alpha=0.4)
    axes[0].set_ylim(-10.0, 45.0)
    label_axes(axes[0], "", "magnitude [dB]", "magnitude (vertical lines: harmonics k / L_Ref)")
    label_axes(axes[1], "frequency [Hz]", "phase [deg]", "phase", legend=False)
    return save_figure(figure, path)


def _time_figure(path: Path, title: str, ylabel: str, t: NDArray[np.float64],
                 curves: list[tuple[str, NDArray[np.float64], str]],
                 zoom: tuple[float, float] = (57.0, 60.0)) -> Path:
    figure, axes = new_figure(rows=2, title=title, sharex=False)
    window = (t >= zoom[0]) & (t <= zoom[1])
    for label, values, color in curves:
        reference = label == "reference"
        style = dict(linestyle="--" if reference else "-", color=color, label=label,
                     zorder=3 if reference else 2)
        axes[0].plot(t, values, linewidth=1.0, **style)
        axes[1].plot(t[window], values[window], linewidth=1.5, **style)
    label_axes(axes[0], "time t [s]", ylabel, "0-60 s")
    label_axes(axes[1], "time t [s]", ylabel, f"zoom {zoom[0]:g}-{zoom[1]:g} s (steady state)")
    return save_figure(figure, path)


def figures(out: Path, rc: Run, ct: Run, row: tuple[float, float] = FIGURE_ROW,
            rc_label: str = "RC") -> list[Path]:
    """Figs. 6, 9, 10, 11 as PNG in `out` (Figs. 9-11 for the Table 1 row `row`)."""
    i, j = rc.rows.index(row), ct.rows.index(row)
    case = f"$d_0$ = {row[0]:g}, $d_1$ = {row[1]:g} 1/s"
    return [
        figure6(out / "fig6_repetitive_bode.png"),
        _time_figure(out / "fig9_position.png", f"Fig. 9: Case 1, position and reference, {case}",
                     "position q [rad]", rc.t, [(rc_label, rc.q[:, i], COLORS["RC"]),
                                                ("CT", ct.q[:, j], COLORS["CT"]),
                                                ("reference", rc.r, COLORS["reference"])],
                     zoom=(59.1, 59.4)),
        _time_figure(out / "fig10_error.png", f"Fig. 10: Case 1, tracking error e = r - q, {case}",
                     "error e [rad]", rc.t, [(rc_label, rc.e[:, i], COLORS["RC"]),
                                             ("CT", ct.e[:, j], COLORS["CT"])]),
        _time_figure(out / "fig11_control.png", f"Fig. 11: Case 1, control signal, {case}",
                     "input u = $\\nu$ [rad/s$^2$]", rc.t,
                     [(rc_label, rc.u[:, i], COLORS["RC"]), ("CT", ct.u[:, j], COLORS["CT"])]),
    ]


# ---------------------------------------------------------------- baselines, the loop as built

ENCODER_COUNTS = 4096
"""Encoder counts per motor revolution of the WAM's joints (Barrett WAM user manual)."""

JOINT2_RESOLUTION = 2.0 * math.pi / (ENCODER_COUNTS * CASE1_TRANSMISSION_RATIO)
"""The joint-2 angle step of that encoder behind R = 28.25 [rad] (5.43e-5)."""

PLANT_STEP = 5e-4
"""RK4 step of the joint between controller samples in `simulate_digital` [s]: halving it moves
the ideal-sensing metrics by < 1e-5 and the RMS above 50 Hz by 6e-4 relative; with a quantised
encoder every metric moves by ~2e-3 (which samples cross an encoder step changes), the
resolution of those numbers."""

DIVERGED = 100.0
"""|q| [rad] beyond which a channel counts as diverged (the joint's range is +-2 rad)."""


@dataclass(frozen=True)
class Sensing:
    """How the controller sees the joint: the loop as built (latency, velocity estimator,
    sample time; wamrc.design.stability.Implementation) and the encoder step [rad] (0: exact)."""

    name: str
    implementation: Implementation
    resolution: float = 0.0

    @property
    def sample_time(self) -> float:
        return self.implementation.sample_time


SENSINGS = (
    Sensing("ideal", Implementation(latency=0, velocity="exact", sample_time=SAMPLE_TIME)),
    Sensing("as built, 1 kHz", Implementation(sample_time=SAMPLE_TIME), JOINT2_RESOLUTION),
    Sensing("as built, 500 Hz", Implementation(sample_time=2.0 * SAMPLE_TIME), JOINT2_RESOLUTION),
)
"""The thesis' ideal sensing, and the WAM's encoder with a differenced velocity and one sample
of latency at 1 kHz and 500 Hz (the loops of wamrc.design.lmi.REAL_LOOPS)."""


@dataclass(frozen=True)
class DigitalRun:
    """`simulate_digital`'s record on the controller's samples t_k = k Ts (arrays K x channels):
    the true position q and error e = r - q, the controller's output u (commanded; applied
    `latency` samples later), the reference's r'', and per channel the time it diverged
    (nan if it did not)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    e: NDArray[np.float64]
    u: NDArray[np.float64]
    rdd: NDArray[np.float64]
    diverged: NDArray[np.float64]
    sample_time: float

    def metrics(self) -> dict[str, NDArray[np.float64]]:
        """e_17: int_17^60 |e|, u_0: int_0^60 |u|, feedback_0: int_0^60 |u - r''|, u_hf: RMS of u
        above 50 Hz over [17, 60] s; nan for diverged channels."""
        values = {
            "e_17": absolute_integral(self.e, self.sample_time, STEADY_STATE_FROM),
            "u_0": absolute_integral(self.u, self.sample_time),
            "feedback_0": feedback_effort(self.u, self.rdd, self.sample_time),
            "u_hf": high_frequency_rms(self.u, self.sample_time),
        }
        return {key: np.where(np.isnan(self.diverged), value, np.nan) for key, value in values.items()}


def simulate_digital(controller: Controller, sensing: Sensing, d0: ArrayLike, d1: ArrayLike,
                     reference: PeriodicReference | None = None, horizon: float = HORIZON,
                     ratio: float = CASE1_TRANSMISSION_RATIO, label: str = "case 1",
                     plant: JointPlant | None = None) -> DigitalRun:
    """The joint of eq. 173 (one channel per entry of d0, d1) in the digital loop as built.

    At sample k = 0, 1, ...: the encoder reads q_m = step round(q / step) (exact if the step is
    0); the estimate of q' is the plant's (exact) or v_k = v_(k-1) + a ((q_m,k - q_m,(k-1)) / Ts
    - v_(k-1)) with v_0 = q'(0) (a = 1: the backward difference); u_k = controller.step(r_k,
    r'_k, r''_k, q_m, v_k); the plant then integrates x1' = x2, x2' = the linearised joint's
    acceleration (`plant`, default wam_joint_plant()) under u_(k - latency) + f(x) (0 before the
    first command) by RK4 at PLANT_STEP over the sample (exact for the double integrator under
    the hold; eq. 172's friction is smooth). A channel with |q| > DIVERGED is stopped and
    marked with the time."""
    reference = case1_reference() if reference is None else reference
    plant = wam_joint_plant() if plant is None else plant
    implementation, ts = sensing.implementation, sensing.sample_time
    d0, d1 = np.broadcast_arrays(np.asarray(d0, dtype=float), np.asarray(d1, dtype=float))
    steps = int(round(horizon / ts))
    substeps = max(1, int(round(ts / PLANT_STEP)))
    h = ts / substeps
    t = np.arange(steps) * ts
    r, rd, rdd = reference(t)
    channels = d0.size
    q_log, u_log = np.zeros((steps, channels)), np.zeros((steps, channels))
    x1, x2 = np.zeros(channels), np.zeros(channels)
    pending = np.zeros((implementation.latency + 1, channels))  # pending[j] = u_(k - j)
    gain = implementation.filter_gain(ts)
    previous, velocity = None, np.zeros(channels)
    diverged = np.full(channels, np.nan)
    running = np.ones(channels, dtype=bool)

    def acceleration(position, speed, u):
        return plant.acceleration(position, speed, u) + friction(position, speed, d0, d1, ratio)

    controller.reset()
    with progress_bar(steps, label) as progress, np.errstate(all="ignore"):
        for k in range(steps):
            measured = (x1 if sensing.resolution == 0.0
                        else sensing.resolution * np.floor(x1 / sensing.resolution + 0.5))
            if implementation.velocity == "exact":
                velocity = x2
            elif previous is None:
                velocity = x2.copy()
            else:
                velocity = velocity + gain * ((measured - previous) / ts - velocity)
            previous = measured
            u = controller.step(r[k], rd[k], rdd[k], measured, velocity)
            pending = np.roll(pending, 1, axis=0)
            pending[0] = u
            applied = np.where(running, pending[-1], 0.0)
            q_log[k], u_log[k] = x1, u
            for _ in range(substeps):
                k1 = (x2, acceleration(x1, x2, applied))
                k2 = (x2 + h / 2 * k1[1], acceleration(x1 + h / 2 * k1[0], x2 + h / 2 * k1[1], applied))
                k3 = (x2 + h / 2 * k2[1], acceleration(x1 + h / 2 * k2[0], x2 + h / 2 * k2[1], applied))
                k4 = (x2 + h * k3[1], acceleration(x1 + h * k3[0], x2 + h * k3[1], applied))
                x1 = x1 + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                x2 = x2 + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            lost = running & ~(np.abs(x1) <= DIVERGED)
            if lost.any():
                diverged[lost] = t[k]
                running &= ~lost
                x1, x2 = np.where(running, x1, 0.0), np.where(running, x2, 0.0)
            if k % 1000 == 0:
                progress.update(min(1000, steps - k))
    return DigitalRun(t, q_log, r[:, None] - q_log, u_log, np.broadcast_to(rdd[:, None], u_log.shape),
                      diverged, ts)


class _SideBySide:
    """Several controllers on consecutive blocks of channels (`sizes`), stepped together."""

    def __init__(self, controllers: Sequence[Controller], sizes: Sequence[int]) -> None:
        self.controllers = list(controllers)
        self.bounds = np.cumsum([0, *sizes])

    def step(self, r, rd, rdd, q, qd) -> NDArray[np.float64]:
        arguments = [np.broadcast_to(np.asarray(x, dtype=float), q.shape) for x in (r, rd, rdd, q, qd)]
        return np.concatenate([controller.step(*(x[a:b] for x in arguments))
                               for controller, a, b in zip(self.controllers, self.bounds, self.bounds[1:])])

    def reset(self) -> None:
        for controller in self.controllers:
            controller.reset()


@dataclass(frozen=True)
class Baseline:
    """One controller of the baseline tables: an RC with `gains` (eq. 140), or CT (eq. 128,
    with r'' feed-forward) with KP = kp, KD = kd; `group` names the RC it belongs to."""

    name: str
    group: str
    gains: RepetitiveGains | None = None
    kp: float | None = None
    kd: float | None = None

    def controller(self, channels: int, sample_time: float, delay: float = THESIS_DELAY,
                   cutoff: float = THESIS_CUTOFF) -> Controller:
        if self.gains is not None:
            return RepetitiveController(self.gains, channels, delay, cutoff, sample_time)
        return ComputedTorque(kp=self.kp, kd=self.kd)


def baseline_controllers(designs: dict[str, RepetitiveGains]) -> list[Baseline]:
    """For every named RC (the thesis' first): the RC, its PD part alone (Kbar3 = Krc = 0) and CT
    at its stiffness with r'' feed-forward; then the thesis' CT (KP 64, KD 16)."""
    rows = []
    for name, gains in designs.items():
        kp, kd = gains.stiffness()
        rows += [Baseline(f"RC, {name}", name, gains=gains),
                 Baseline(f"PD part of RC, {name} (Krc = 0, no r'')", name, gains=gains.pd_part()),
                 Baseline(f"CT at the stiffness of RC, {name} (KP {kp:.5g}, KD {kd:.4g}, r'')", name,
                          kp=kp, kd=kd)]
    ct = ComputedTorque.from_settling_time()
    rows.append(Baseline(f"CT, thesis (KP {ct.kp:g}, KD {ct.kd:g}, r'')", "thesis", kp=ct.kp, kd=ct.kd))
    return rows


def baseline_designs() -> dict[str, RepetitiveGains]:
    """The RC gains of the baseline tables: the thesis', the guaranteed-cost LMI design and the
    as-built design (wamrc.design.lmi) at the thesis' settings."""
    from wamrc.design.lmi import DesignSpec, design_gains

    return {"thesis gains": THESIS_GAINS, "LMI gains": design_gains().gains,
            "as-built design": design_gains(DesignSpec.as_built()).gains}


def run_baselines(baselines: Sequence[Baseline], sensing: Sensing, rows=ROWS,
                  horizon: float = HORIZON) -> dict[str, NDArray[np.float64]]:
    """Every baseline on every friction row in one digital-loop simulation; metrics keyed
    like DigitalRun.metrics, arrays of shape (len(baselines), len(rows)), plus "diverged"."""
    d0, d1 = _coefficients(rows)
    n = d0.size
    stack = _SideBySide([b.controller(n, sensing.sample_time) for b in baselines], [n] * len(baselines))
    run = simulate_digital(stack, sensing, np.tile(d0, len(baselines)), np.tile(d1, len(baselines)),
                           horizon=horizon, label=f"case 1 baselines, {sensing.name}")
    metrics = run.metrics()
    metrics["diverged"] = run.diverged
    return {key: value.reshape(len(baselines), n) for key, value in metrics.items()}


BASELINE_COLUMNS = (("e_17", "∫17-60 abs(e)"), ("u_0", "∫0-60 abs(u)"),
                    ("feedback_0", "∫0-60 abs(u - r'')"), ("u_hf", f"RMS u > {HIGH_FREQUENCY:g} Hz"))
"""The metrics of the baseline tables: key and title."""


def _baseline_cell(values: dict[str, NDArray[np.float64]], key: str, i: int, j: int) -> str:
    if not math.isnan(values["diverged"][i, j]):
        return f"diverged at {values['diverged'][i, j]:.3g} s"
    value = values[key][i, j]
    return f"{value:.3e}" if key == "e_17" else f"{value:.4g}"


def baselines_markdown(baselines: Sequence[Baseline], results: dict[str, dict[str, NDArray[np.float64]]],
                       rows=ROWS) -> str:
    """baselines.md: one table per sensing, one line per (controller, friction row)."""
    lines = ["# Case 1: baselines at equal stiffness, in the loop as built", "",
             "Every controller in the same digital loop (wamrc/experiments/case1.py: zero-order hold, the "
             "joint integrated by RK4 at 0.5 ms). RC: eq. 140 (no r''); its PD part: the same law with "
             "Kbar3 = Krc = 0; CT: eq. 128 with r'' feed-forward, at the RC's stiffness (KP = -Kbar1, "
             "KD = -Kbar2) and at the thesis' 64/16 (the reproduction row). Sensing: ideal = the thesis' "
             "(exact q and q', no latency); as built = the WAM's joint-2 encoder (steps of "
             f"{JOINT2_RESOLUTION:.3g} rad), backward-difference velocity, one sample of latency. "
             f"u = nu [rad/s^2]; ∫0-60 abs(u - r'') is the feedback effort (∫0-60 abs(r'') = 344.0); "
             f"the RMS of u above {HIGH_FREQUENCY:g} Hz is over 17-60 s.", ""]
    for sensing in SENSINGS:
        values = results[sensing.name]
        lines += [f"## {sensing.name} (Ts = {sensing.sample_time * 1e3:g} ms)", "",
                  "| controller | d0, d1 | " + " | ".join(title for _, title in BASELINE_COLUMNS) + " |",
                  "|---|---|" + "---|" * len(BASELINE_COLUMNS)]
        for i, baseline in enumerate(baselines):
            for j, row in enumerate(rows):
                cells = [_baseline_cell(values, key, i, j) for key, _ in BASELINE_COLUMNS]
                lines.append(f"| {baseline.name} | {_row_text(row)} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def write_baselines_csv(path: Path, baselines: Sequence[Baseline],
                        results: dict[str, dict[str, NDArray[np.float64]]], rows=ROWS) -> None:
    """baselines.csv: sensing, controller, group, KP, KD, Krc, d0, d1, the four metrics (empty
    if diverged) and diverged_at_s."""
    with atomic_writer(path) as stream:
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(["sensing", "sample_time_s", "controller", "group", "kp", "kd", "krc", "d0", "d1",
                         *(key for key, _ in BASELINE_COLUMNS), "diverged_at_s"])
        for sensing in SENSINGS:
            values = results[sensing.name]
            for i, b in enumerate(baselines):
                gains = ((b.gains.kp, b.gains.kd, b.gains.krc) if b.gains is not None else (b.kp, b.kd, ""))
                for j, row in enumerate(rows):
                    diverged = values["diverged"][i, j]
                    metrics = ["" if math.isnan(values[key][i, j]) else f"{values[key][i, j]:.6g}"
                               for key, _ in BASELINE_COLUMNS]
                    writer.writerow([sensing.name, f"{sensing.sample_time:g}", b.name, b.group,
                                     *(f"{g:.7g}" if g != "" else "" for g in gains), f"{row[0]:g}",
                                     f"{row[1]:g}", *metrics, "" if math.isnan(diverged) else f"{diverged:.4g}"])


def run_repetitive_lmi(method: str = "guaranteed-cost") -> tuple[RepetitiveGains, Run]:
    """RC with the gains of wamrc.design (`method`; its loop's L and wc), forward Euler at 1 ms."""
    from wamrc.design.lmi import DesignSpec, design_gains

    design = design_gains(DesignSpec.as_built() if method == "as-built" else DesignSpec())
    loop = design.spec.loop
    return design.gains, run_repetitive(design.gains, loop.delay, loop.wc)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gains", choices=("thesis", "lmi", "as-built"), default="thesis",
                        help="thesis: reproduce Table 1 with the printed gains; lmi / as-built: also run "
                             "RC with that LMI design's gains, side by side (and in Figs. 9-11)")
    parser.add_argument("--no-baselines", action="store_true",
                        help="skip baselines.md / .csv (RC, its PD part and CT at its stiffness, in the "
                             "loop as built)")
    parser.add_argument("--out", type=Path, default=Path("results/case1"),
                        help="output folder (default results/case1/)")


def main(args: argparse.Namespace) -> int:
    from wamrc.design.lmi import DesignError

    check_output_folder("case1", args.out)
    lmi = None
    if args.gains != "thesis":
        try:
            lmi = run_repetitive_lmi("as-built" if args.gains == "as-built" else "guaranteed-cost")
        except DesignError as error:
            print(f"case1 --gains {args.gains}: the LMI design failed: {error}", file=sys.stderr)
            return 1
    runs = {"RC": run_repetitive(), "CT": run_computed_torque(),
            "CT Euler": run_computed_torque(continuous=False)}
    entries = compare(runs["RC"], runs["CT"])
    args.out.mkdir(parents=True, exist_ok=True)
    label = "as-built design" if args.gains == "as-built" else "LMI"
    text = markdown(entries, runs, THESIS_GAINS, lmi, label)
    write_atomically(args.out / "table1.md", text)
    write_csv(args.out / "table1.csv", entries)
    print(text)
    rc_run, rc_label = (runs["RC"], "RC") if lmi is None else (lmi[1], f"RC ({label} gains)")
    for path in figures(args.out, rc_run, runs["CT"], rc_label=rc_label):
        print(f"wrote {path}")
    print(f"wrote {args.out / 'table1.md'}\nwrote {args.out / 'table1.csv'}")
    if not getattr(args, "no_baselines", False):
        try:
            baselines = baseline_controllers(baseline_designs())
        except DesignError as error:
            print(f"case1: the LMI designs of the baselines failed: {error}", file=sys.stderr)
            return 1
        results = {sensing.name: run_baselines(baselines, sensing) for sensing in SENSINGS}
        text = baselines_markdown(baselines, results)
        write_atomically(args.out / "baselines.md", text)
        write_baselines_csv(args.out / "baselines.csv", baselines, results)
        print(text)
        print(f"wrote {args.out / 'baselines.md'}\nwrote {args.out / 'baselines.csv'}")
    return 0
