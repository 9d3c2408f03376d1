"""`python -m wamrc robustness [--duration 60] [--out results/robustness]`: where does RC stop
working, and against what? The WAM on trajectory B (thesis eqs. 188-194), seven controllers,
every gain a fixed number computed once (like gains flashed into a controller):
- CT with the thesis' gains (KP = 64, KD = 16, with r'');
- RC with the thesis' gains (section 5.2) and its two fair baselines: its PD part alone
  (Kbar3 = Krc = 0: KP = 11,280, KD = 303, no r'') and CT at its stiffness with r''
  (KP = -Kbar1 = 11,280, KD = -Kbar2 = 303; wamrc.control.gains.RepetitiveGains);
- RC with the LMI gains of the thesis' 1 kHz loop (eqs. 141-167, guaranteed cost);
- RC with the as-built design (`[controller.design] method = "as-built"`: the least input
  weight F whose gains decay at beta and keep a 6 dB gain margin at 1 kHz and 500 Hz with one
  sample of latency and a differenced velocity; wamrc.design.lmi) and CT at its stiffness;
each under one imperfection at a time at realistic levels (wamrc.experiments.imperfections),
the loops as built (WAM encoders, differenced or 100 Hz filtered velocity, one sample of
actuator delay, at 1 kHz and 500 Hz) and the combination a real WAM has (500 Hz control PC,
4096-count motor encoders, filtered velocity, one sample of delay, torque limits).

Writes OUT/robustness.md and robustness.csv (per condition and controller, from
wamrc.experiments.runner.Rollout.summary: steady-state sum_j int |e_j| dt, peak |e|, peak
|tau| / effort, the feedback effort sum_j int |u_j - r''_j| dt, the largest joint's RMS of u
above 50 Hz, bounded), the certificates of each condition's linear loop for the three RCs
(wamrc.design.stability.sampled_check: spectral radius; quantisation, noise, payload and
model error are not in it), OUT/mismatch.md (RC against CT over period mismatches: where CT
wins, against CT 64/16 and against CT at the RC's stiffness) and figures. Rollouts run on Dask
like a sweep (`--scheduler`, `--workers`).

`--rounding N` reruns every cell N more times with the reference one unit in the last place
off (the `rounding` imperfection, patterns 1..N: another machine's last bits) and writes
OUT/rounding.md: per cell the largest relative change of each metric, and every bounded verdict,
RC-against-CT comparison and mismatch crossing that changes. A quantised loop amplifies its
last bits, so this is how far the tables' digits are the loop's and not this machine's.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gen.files import write_atomically
from wamrc.cli import check_output_folder, input_error
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.repetitive import THESIS_CUTOFF, corrected_delay
from wamrc.experiments.figures import new_figure, save_figure
from wamrc.experiments.metrics import HIGH_FREQUENCY
from wamrc.experiments.runner import BOUND, THESIS_CT, designed_gains, loop_as_built
from wamrc.experiments.schema import ExperimentError, load_experiment, parse_experiment, safe_name, spec_to_toml
from wamrc.experiments.sweep import execute

VELOCITY_CUTOFF = 100.0
"""Hz: the low pass of the filtered velocity estimate (a first-order filter well above the 1 Hz task)."""
ENCODER = {"encoder_counts": 4096}
FILTERED = {**ENCODER, "velocity_cutoff": VELOCITY_CUTOFF}
DIFFERENCED = {**ENCODER, "velocity_cutoff": math.inf}
DELAYED = {"actuator_delay": 1}
WHITE_NOISE = {"position_noise": 1e-4}
"""Position noise that is not periodic: on a periodic task the encoder's quantisation error is
itself periodic (the repetitive element learns it away), white noise is not."""
CONDITIONS: tuple[tuple[str, float, dict], ...] = (
    ("ideal, 1 kHz (thesis)", 1e-3, {}),
    ("ideal, 500 Hz", 2e-3, {}),
    ("encoder 4096 cpr, true qd, 1 kHz", 1e-3, ENCODER),
    ("encoder + filtered qd, 1 kHz", 1e-3, FILTERED),
    ("encoder + filtered qd, 500 Hz", 2e-3, FILTERED),
    ("as built: encoder, differenced qd, 1 sample delay, 1 kHz", 1e-3, {**DIFFERENCED, **DELAYED}),
    ("as built: encoder, differenced qd, 1 sample delay, 500 Hz", 2e-3, {**DIFFERENCED, **DELAYED}),
    ("as built: encoder, filtered qd, 1 sample delay, 1 kHz", 1e-3, {**FILTERED, **DELAYED}),
    ("as built: encoder, filtered qd, 1 sample delay, 500 Hz", 2e-3, {**FILTERED, **DELAYED}),
    ("noise 1e-4 rad, 1e-2 rad/s, 1 kHz", 1e-3, {"position_noise": 1e-4, "velocity_noise": 1e-2}),
    ("as built + white position noise 1e-4 rad: differenced qd, 1 sample delay, 1 kHz", 1e-3,
     {**DIFFERENCED, **DELAYED, **WHITE_NOISE}),
    ("as built + white position noise 1e-4 rad: filtered qd, 1 sample delay, 1 kHz", 1e-3,
     {**FILTERED, **DELAYED, **WHITE_NOISE}),
    ("torque saturation, 1 kHz", 1e-3, {"saturation": True}),
    ("real WAM: 500 Hz, encoder, filtered qd, 1 sample delay, saturation", 2e-3,
     {**FILTERED, **DELAYED, "saturation": True}),
    ("payload 0.5 kg", 1e-3, {"payload": {"mass": 0.5}}),
    ("payload 1 kg", 1e-3, {"payload": {"mass": 1.0}}),
    ("payload 2 kg", 1e-3, {"payload": {"mass": 2.0}}),
    ("description D3 (+30 % COM, inertia)", 1e-3, {"description": "D3"}),
    ("actuator delay 1 sample", 1e-3, DELAYED),
    ("actuator delay 2 samples", 1e-3, {"actuator_delay": 2}),
    ("jitter +-0.2 ms", 1e-3, {"jitter": 2e-4}),
    ("missed steps 1 %", 1e-3, {"missed_steps": 0.01}),
    *((f"period mismatch {m:+g} %", 1e-3, {"period_mismatch": m / 100}) for m in (-5, -2, -1, 1, 2, 5)),
)
MISMATCHES = (-20.0, -10.0, -5.0, -3.0, -2.0, -1.0, -0.5, -0.2, 0.0, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0)
"""Period mismatches [%] of the mismatch curve."""
METRIC_TITLES = {"e_ss": "steady-state Σ_j ∫abs(e_j) dt [rad s]", "e_peak": "steady-state peak abs(e) [rad]",
                 "tau_ratio": "peak abs(tau) / effort (the robot file's continuous torque)",
                 "feedback": "feedback effort Σ_j ∫0-T abs(u_j - r''_j) dt [rad/s]",
                 "u_hf": f"RMS of u above {HIGH_FREQUENCY:g} Hz, largest joint, steady state [rad/s²]"}
MAX_DURATION = 600.0
"""s: the study's rollouts (327 of them) at most 10 min each."""
MAX_ROUNDING = 10
SUMMARY = ("e_ss", "e_peak", "tau_ratio", "u_0", "feedback", "u_hf")
"""The summary metrics of the CSV (wamrc.experiments.runner.Rollout.summary)."""


@dataclass(frozen=True)
class Contender:
    """One controller of the study: its name, its [controller] table, its RC gains (None for
    CT), and for a baseline the RC it is the baseline of."""

    name: str
    controller: dict
    gains: RepetitiveGains | None = None
    baseline_of: str | None = None


def _rc(gains: RepetitiveGains) -> dict:
    return {"law": "rc", "gains": {"rc_kp": gains.kp, "rc_kd": gains.kd, "rc_krc": gains.krc}}


def _ct_at_stiffness(gains: RepetitiveGains, of: str) -> Contender:
    kp, kd = gains.stiffness()
    return Contender(f"CT {kp:.0f}/{kd:.0f}", {"law": "ct", "gains": {"ct_kp": kp, "ct_kd": kd}}, baseline_of=of)


def contenders() -> tuple[Contender, ...]:
    """The study's seven controllers (module docstring); the LMI and as-built gains are designed
    once for the thesis' 1 kHz loop (wc = 20 pi, L from eq. 139 for L_Ref = 1 s)."""
    base, loop = load_experiment("thesis_B_rc"), (THESIS_CUTOFF, corrected_delay(1.0, THESIS_CUTOFF), 1e-3)
    lmi = designed_gains(*loop, (), base)
    as_built = designed_gains(*loop, (("method", "as-built"),), base)
    return (Contender(f"CT {THESIS_CT[0]:g}/{THESIS_CT[1]:g}", {"law": "ct", "gains": "thesis"}),
            Contender("RC thesis", {"law": "rc", "gains": "thesis"}, THESIS_GAINS),
            Contender("PD of RC thesis", _rc(THESIS_GAINS.pd_part()), baseline_of="RC thesis"),
            _ct_at_stiffness(THESIS_GAINS, "RC thesis"),
            Contender("RC LMI", _rc(lmi), lmi),
            Contender("RC as-built", _rc(as_built), as_built),
            _ct_at_stiffness(as_built, "RC as-built"))


def documents(duration: float, conditions, laws: tuple[Contender, ...]) -> list[tuple[dict, int, str, int]]:
    """The sweep tasks (document, index, 'condition|controller', seed 0) of the study."""
    base = spec_to_toml(load_experiment("thesis_B_rc"))
    work = []
    for index, (condition, sample_time, imperfections) in enumerate(conditions):
        for contender in laws:
            document = {**base, "name": safe_name(f"{condition} {contender.name}"), "duration": duration,
                        "sample_time": sample_time, "controller": contender.controller,
                        "imperfections": {**base["imperfections"], **imperfections}}
            work.append((document, index, f"{condition}|{contender.name}", 0))
    return work


def with_rounding(work: list, pattern: int) -> list[tuple[dict, int, str, int]]:
    """The tasks of `work` with the reference rounded by `pattern` (keys 'condition|controller|pattern')."""
    return [({**document, "imperfections": {**document["imperfections"], "rounding": pattern}}, index,
             f"{key}|{pattern}", seed) for document, index, key, seed in work]


def run_study(work: list, scheduler: str | None, workers: int | None, label: str) -> dict[tuple[str, ...], dict]:
    """The rows of every task, keyed (condition, controller) or (condition, controller, pattern)."""
    rows: dict[tuple[str, ...], dict] = {}

    def keep(row: dict) -> None:
        rows[tuple(row["controller"].split("|"))] = row

    execute(work, scheduler, workers, keep, label=label)
    return rows


def _cell(row: dict, metric: str) -> str:
    value = row[metric]
    text = "diverged" if not math.isfinite(value) else f"{value:.3g}"
    return text if row["bounded"] else f"✗ {text}"


def table_markdown(rows: dict, laws: tuple[Contender, ...], conditions: list[str], duration: float,
                   certificates: str) -> str:
    steady = 17.0 if duration > 17.0 else duration / 2
    names = [c.name for c in laws]
    gains = "; ".join(f"{c.name}: {_describe(c)}" for c in laws)
    lines = ["# Robustness of CT and RC on the WAM, trajectory B", "",
             f"{duration:g} s rollouts; steady state from {steady:g} s. ✗: not bounded (steady-state peak "
             f"abs(e) ≥ {BOUND:g} rad, or diverged). Controllers: {gains}.", ""]
    for metric, title in METRIC_TITLES.items():
        lines += [f"## {title[0].upper()}{title[1:]}", "", "| condition | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        lines += [f"| {condition} | " + " | ".join(_cell(rows[(condition, name)], metric) for name in names) + " |"
                  for condition in conditions]
        lines.append("")
    return "\n".join(lines) + "\n" + certificates


def _describe(contender: Contender) -> str:
    controller = contender.controller
    if controller["gains"] == "thesis":
        return (f"KP = {THESIS_CT[0]:g}, KD = {THESIS_CT[1]:g}, r''" if controller["law"] == "ct" else
                f"(KP, KD, Krc) = ({THESIS_GAINS.kp:.4g}, {THESIS_GAINS.kd:.4g}, {THESIS_GAINS.krc:.4g})")
    numbers = controller["gains"]
    if controller["law"] == "ct":
        return f"KP = {numbers['ct_kp']:.5g}, KD = {numbers['ct_kd']:.4g}, r''"
    return f"(KP, KD, Krc) = ({numbers['rc_kp']:.5g}, {numbers['rc_kd']:.4g}, {numbers['rc_krc']:.4g})"


MODEL_ERRORS = ("payload", "description", "link_scale", "parameter_scale")
"""The imperfections that make the linearised joint's input gain differ from 1."""
POSES = 50
"""Poses over one task period at which `gain_factors` evaluates M^-1 M^."""


def gain_factors(spec) -> tuple[float, float]:
    """The range of the linearised loop's input gain: with tau = M^ nu the arm moves as
    q'' = M^-1 M^ nu (+ bias terms), so each eigenvalue of M^-1 M^ (real and positive: it is
    similar to M^-1/2 M^ M^-1/2) scales the loop gain of one mode. (min, max) over POSES poses of
    the reference's steady period; (1, 1) without model error."""
    if not any(getattr(spec.imperfections, key) not in (None, "D0") for key in MODEL_ERRORS):
        return (1.0, 1.0)
    from wamrc.control.linearization import load_dynamics
    from wamrc.experiments.runner import resolve
    from wamrc.plant.simulator import Plant, PlantOptions

    resolved = resolve(spec)
    plant = Plant(resolved.robot, PlantOptions(visual=False))
    if spec.imperfections.payload is not None:
        plant.add_payload(spec.imperfections.payload)
    dynamics = load_dynamics(resolved.robot)
    first = int(round(resolved.steady_from / spec.sample_time))
    period = int(round(resolved.task_period / spec.sample_time))
    poses = resolved.reference.position[first:first + period][::max(1, period // POSES)]
    eigenvalues = np.concatenate([np.linalg.eigvals(np.linalg.solve(plant.mass_matrix(q),
                                                                    dynamics.mass_matrix(q, resolved.parameters))).real
                                  for q in poses])
    return (float(eigenvalues.min()), float(eigenvalues.max()))


def certificates_markdown(laws: tuple[Contender, ...], conditions=CONDITIONS) -> str:
    """For each distinct linear loop of the conditions (sample time, actuator delay as latency,
    velocity estimator: runner.loop_as_built; input gain range: `gain_factors`) and every RC,
    the spectral radius from the exact sampled check, the larger of those at the two ends of
    the gain range; the conditions that share the loop."""
    from wamrc.design.stability import LoopSpec, StabilityCheckError, sampled_check

    base = spec_to_toml(load_experiment("thesis_B_rc"))
    loops: dict = {}
    for condition, sample_time, imperfections in conditions:
        spec = parse_experiment({**base, "sample_time": sample_time,
                                 "imperfections": {**base["imperfections"], **imperfections}})
        factors = tuple(round(f, 3) for f in gain_factors(spec))
        loops.setdefault((loop_as_built(spec), factors), []).append(condition)
    rcs = [c for c in laws if c.gains is not None]
    loop = LoopSpec.from_period(1.0, THESIS_CUTOFF)
    lines = ["## Certificates of the loops as built", "",
             "Spectral radius of each condition's linear loop (wamrc.design.stability.sampled_check: ZOH double "
             "integrator, the RC at its sample time, the actuator delay as latency, the velocity estimator; "
             "< 1: stable), with the gains scaled by the loop's input gain, the eigenvalues of M^-1 M^ over a "
             f"period of the task ({POSES} poses; payload and model error; the larger radius of the range's two "
             "ends). Encoder quantisation, noise, saturation, jitter, missed steps and period mismatch are not "
             "in the linear loop: those conditions share the ideal one.", "",
             "| loop | input gain | conditions | " + " | ".join(c.name for c in rcs) + " |",
             "|---|---|---|" + "---|" * len(rcs)]
    for (implementation, (low, high)), names in loops.items():
        cells = []
        for contender in rcs:
            try:
                radius = max(sampled_check(contender.gains.scaled(f), loop, implementation).radius
                             for f in {low, high})
                cells.append(f"{radius:.6f}" if radius < 1.0 else f"**{radius:.6f}**")
            except StabilityCheckError:
                cells.append("not converged")
        gain = "1" if low == high == 1.0 else f"{low:.3g}-{high:.3g}"
        lines.append(f"| {implementation.describe()} | {gain} | {'; '.join(names)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: dict, laws: tuple[Contender, ...], conditions: list[str], path: Path) -> None:
    stream = io.StringIO()
    writer = csv.writer(stream)
    writer.writerow(["condition", "controller", *SUMMARY, "bounded"])
    for condition in conditions:
        for contender in laws:
            row = rows[(condition, contender.name)]
            writer.writerow([condition, contender.name, *(repr(row[m]) for m in SUMMARY), row["bounded"]])
    write_atomically(path, stream.getvalue())


def comparisons(laws: tuple[Contender, ...]) -> list[tuple[str, str]]:
    """(RC, CT) pairs of the mismatch question: every RC against CT 64/16 and against CT at its
    own stiffness where the study has it."""
    thesis_ct = laws[0].name
    pairs = []
    for rc in (c for c in laws if c.gains is not None):
        pairs.append((rc.name, thesis_ct))
        pairs += [(rc.name, c.name) for c in laws if c.baseline_of == rc.name and c.controller["law"] == "ct"]
    return pairs


def mismatch_crossings(rows: dict, pairs: list[tuple[str, str]]) -> list[str]:
    """For each (RC, CT) pair: the smallest mismatch (each sign) at which CT's steady-state error
    is lower."""
    lines = []
    for name, ct_name in pairs:
        ct = {m: rows[(f"{m:+g} %", ct_name)]["e_ss"] for m in MISMATCHES}
        for sign, label in ((1, "longer"), (-1, "shorter")):
            side = sorted((m for m in MISMATCHES if m * sign > 0), key=abs)
            lost = [m for m in side if not rows[(f"{m:+g} %", name)]["e_ss"] < ct[m]]
            tolerated = [m for m in side if m not in lost and (not lost or abs(m) < abs(lost[0]))]
            lines.append(f"- {name} against {ct_name}, task period {label} than L_Ref: "
                         + (f"CT wins from {lost[0]:+g} % (RC still better at {tolerated[-1]:+g} %)" if lost and tolerated
                            else f"CT wins from {lost[0]:+g} %" if lost else
                            f"RC better at every mismatch up to {side[-1]:+g} %"))
    return lines


def _relative_change(row: dict, other: dict, metric: str) -> float:
    """|b - a| / max(|a|, |b|) of the metric in two rows (0 if equal, at most 1)."""
    a, b = row[metric], other[metric]
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return 1.0
    return abs(b - a) / max(abs(a), abs(b))


def rounding_markdown(rows: dict, laws: tuple[Contender, ...], conditions: list[str], patterns: int) -> str:
    """OUT/rounding.md (module docstring): how much each cell moves when the reference is rounded
    differently, and which verdicts, comparisons and crossings change."""
    names = [c.name for c in laws]
    pairs = comparisons(laws)
    perturbed = [{key[:2]: row for key, row in rows.items() if key[2:] == (str(k),)} for k in range(1, patterns + 1)]
    largest = {metric: 0.0 for metric in METRIC_TITLES}
    lines = ["# Rounding: how much of each result is this machine's last bits", "",
             f"Every cell rerun {patterns} times with the reference r, r', r'' one unit in the last place off "
             f"(the `rounding` imperfection, patterns 1..{patterns}). Largest relative change of the steady-state "
             "Σ_j ∫abs(e_j) dt over the patterns (bounded cells; ✗: the bounded verdict changes):", "",
             "| condition | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    flips, swaps = [], []
    for condition in conditions:
        cells = []
        for name in names:
            nominal = rows[(condition, name)]
            others = [p[(condition, name)] for p in perturbed]
            if any(o["bounded"] != nominal["bounded"] for o in others):
                flips.append(f"{condition}, {name}")
                cells.append("✗")
                continue
            if nominal["bounded"]:
                for metric in largest:
                    largest[metric] = max(largest[metric], *(_relative_change(nominal, o, metric) for o in others))
            change = max(_relative_change(nominal, o, "e_ss") for o in others)
            cells.append(f"{100 * change:.2g} %" if nominal["bounded"] else "not bounded")
        lines.append(f"| {condition} | " + " | ".join(cells) + " |")
        for rc, ct in pairs:
            better = rows[(condition, rc)]["e_ss"] < rows[(condition, ct)]["e_ss"]
            if any((p[(condition, rc)]["e_ss"] < p[(condition, ct)]["e_ss"]) != better for p in perturbed):
                swaps.append(f"{condition}: {rc} against {ct}")
    crossings = mismatch_crossings(rows, pairs)
    moved = sorted({line for p in perturbed for line in mismatch_crossings(p, pairs)} - set(crossings))
    lines += ["", "Largest relative change over all bounded cells: "
              + ", ".join(f"{metric} {100 * value:.2g} %" for metric, value in largest.items()) + ".", "",
              f"Bounded verdicts that change: {'; '.join(flips) or 'none'}.", "",
              f"RC-against-CT comparisons (steady-state ∫abs(e)) that change: {'; '.join(swaps) or 'none'}.", "",
              f"Mismatch crossings that change: {'; '.join(moved) or 'none'}.", ""]
    return "\n".join(lines)


def plot_table(rows: dict, names: list[str], conditions: list[str], out: Path) -> list[Path]:
    paths = []
    for metric, title in METRIC_TITLES.items():
        figure, (ax,) = new_figure(rows=1, title=f"{title} per condition (WAM, trajectory B)", size=(12, 11))
        y = np.arange(len(conditions))
        height = 0.8 / len(names)
        for i, name in enumerate(names):
            values = [rows[(c, name)][metric] for c in conditions]
            ax.barh(y + i * height, [v if math.isfinite(v) else np.nan for v in values], height, label=name)
        ax.set_yticks(y + 0.4 - height / 2, conditions, fontsize=7)
        ax.invert_yaxis()
        if metric != "tau_ratio":
            ax.set_xscale("log")
        else:
            ax.axvline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.set_xlabel(title)
        ax.legend(fontsize=8)
        paths.append(save_figure(figure, out / f"{metric}.png"))
    return paths


def plot_mismatch(rows: dict, names: list[str], out: Path) -> Path:
    figure, (ax,) = new_figure(rows=1, title="Steady-state Σ∫abs(e) against period mismatch (RC delay for L_Ref = 1 s)",
                               size=(9, 5))
    for name in names:
        ax.plot(MISMATCHES, [rows[(f"{m:+g} %", name)]["e_ss"] for m in MISMATCHES], marker="o", label=name)
    ax.set_yscale("log")
    ax.set_xlabel("task period - L_Ref [% of L_Ref]")
    ax.set_ylabel("steady-state Σ_j ∫abs(e_j) dt [rad s]")
    ax.legend(fontsize=8)
    return save_figure(figure, out / "mismatch.png")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time per rollout [s] (default 60)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="tcp://HOST:PORT of a Dask scheduler, or 'serial' (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: the cores)")
    parser.add_argument("--rounding", type=int, default=0, metavar="N",
                        help="rerun every cell N times with the reference rounded differently (default 0)")
    parser.add_argument("--out", type=Path, default=Path("results/robustness"), help="output folder")


def main(args: argparse.Namespace) -> int:
    if not 0.1 <= args.duration <= MAX_DURATION:
        raise input_error("robustness", f"--duration must be from 0.1 to {MAX_DURATION:g} s, got {args.duration:g}")
    if not 0 <= args.rounding <= MAX_ROUNDING:
        raise input_error("robustness", f"--rounding must be from 0 to {MAX_ROUNDING}, got {args.rounding}")
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise input_error("robustness", f"--workers must be from 1 to 1024, got {args.workers}")
    check_output_folder("robustness", args.out)
    try:
        laws = contenders()
        conditions = [c for c, _, _ in CONDITIONS]
        mismatch = tuple((f"{m:+g} %", 1e-3, {"period_mismatch": m / 100}) for m in MISMATCHES)
        work = documents(args.duration, CONDITIONS, laws) + [(d, i + len(CONDITIONS), key, s) for d, i, key, s in
                                                             documents(args.duration, mismatch, laws)]
    except ExperimentError as error:
        raise input_error("robustness", str(error)) from None
    work += [task for pattern in range(1, args.rounding + 1) for task in with_rounding(work, pattern)]
    rows = run_study(work, args.scheduler, args.workers, f"robustness ({len(work)} rollouts)")
    args.out.mkdir(parents=True, exist_ok=True)
    names = [c.name for c in laws]
    text = table_markdown(rows, laws, conditions, args.duration, certificates_markdown(laws))
    write_atomically(args.out / "robustness.md", text)
    write_csv(rows, laws, conditions + [c for c, _, _ in mismatch], args.out / "robustness.csv")
    crossings = mismatch_crossings(rows, comparisons(laws))
    mismatch_text = "\n".join(["# Period mismatch: when does CT beat RC?", "",
                               "| mismatch | " + " | ".join(f"{n} ss ∫abs(e)" for n in names) + " |",
                               "|---|" + "---|" * len(names)]
                              + [f"| {m:+g} % | " + " | ".join(_cell(rows[(f'{m:+g} %', n)], "e_ss") for n in names)
                                 + " |" for m in MISMATCHES] + ["", *crossings, ""])
    write_atomically(args.out / "mismatch.md", mismatch_text)
    figures = plot_table(rows, names, conditions, args.out / "figures") + [plot_mismatch(rows, names,
                                                                                       args.out / "figures")]
    print(text)
    print(mismatch_text)
    written = "robustness.md, robustness.csv, mismatch.md"
    if args.rounding:
        rounding_text = rounding_markdown(rows, laws, conditions + [c for c, _, _ in mismatch], args.rounding)
        write_atomically(args.out / "rounding.md", rounding_text)
        print(rounding_text)
        written += ", rounding.md"
    print(f"wrote {args.out}/{written} and {len(figures)} figures")
    return 0
