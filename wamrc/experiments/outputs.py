"""The files and printout of one rollout, as `python -m wamrc run`, `case2` and `sweep --replay`
write them: OUT/NAME/metrics.json (the experiment, run info, per-joint metrics, summary and the
caller's entries: the resolved gains, certificates, verdict), metrics.csv, the position / error
/ nu / torque figures and, if asked, signals.csv; OUT/NAME is replaced atomically
(gen.emit.folder.replace_folder: staged beside it, swapped in; metrics.json is written last, so
a folder with it is complete). `report` writes them, prints the metrics, the summary and the
verdict (wamrc.experiments.verdict) and returns the exit status.
"""

from __future__ import annotations

import csv
import json
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from gen.emit.folder import replace_folder
from gen.files import atomic_writer, write_atomically
from wamrc.cli import input_error
from wamrc.experiments.figures import COLORS, label_axes, new_figure, save_figure
from wamrc.experiments.runner import Rollout, write_log
from wamrc.experiments.schema import ExperimentSpec, spec_to_toml
from wamrc.experiments.verdict import EXIT_UNBOUNDED, findings


SIGNALS = {
    "position": ("position q and reference r [rad]", lambda rollout: rollout.q),
    "error": ("error e = r - q [rad]", lambda rollout: rollout.error),
    "nu": ("linearised input u = nu [rad/s^2]", lambda rollout: rollout.nu),
    "torque": ("computed torque tau_c [N m]", lambda rollout: rollout.tau),
}


def plot_rollout(rollout: Rollout, out_dir: Path, controller: str, title: str) -> list[Path]:
    """Position/reference, error, nu and torque of every joint, one figure per signal
    (`controller`: one of CONTROLLERS, its label and colour)."""
    paths = []
    ndof = rollout.q.shape[1]
    label = controller.upper()
    color = COLORS[label]
    for signal, (ylabel, extract) in SIGNALS.items():
        figure, axes = new_figure(rows=ndof, title=f"{title}: {ylabel}", size=(9.0, 1.6 * ndof + 1.0))
        values = extract(rollout)
        for j, ax in enumerate(axes):
            ax.plot(rollout.time, values[:, j], color=color, linewidth=0.8, label=label)
            if signal == "position":
                ax.plot(rollout.time, rollout.reference[:, j], color=COLORS["reference"], linewidth=0.8,
                        linestyle="--", label="reference")
            label_axes(ax, "time t [s]" if j == ndof - 1 else "", f"joint {j + 1}", legend=j == 0)
        paths.append(save_figure(figure, out_dir / f"{signal}.png"))
    return paths


def write_metrics(rollout: Rollout, out_dir: Path, extra: dict | None = None) -> tuple[Path, Path]:
    """metrics.csv, then metrics.json (experiment, run info, the per-joint metrics of
    Rollout.metrics, the summary and `extra`'s entries; written last: its presence marks a
    complete folder)."""
    metrics = rollout.metrics()
    experiment = rollout.experiment
    document = {"experiment": spec_to_toml(experiment) if isinstance(experiment, ExperimentSpec)
                else asdict(experiment) if experiment else None,
                "run": {**rollout.info, "wall_time_s": rollout.wall_time}, "metrics": metrics,
                "summary": rollout.summary(), **(extra or {})}
    csv_path = out_dir / "metrics.csv"
    with atomic_writer(csv_path) as stream:
        writer = csv.writer(stream)
        end = rollout.time[-1] + rollout.sample_time
        writer.writerow(["joint", *(f"int_{s:g}_{end:g}_abs_{q}" for q, s in rollout.windows),
                         f"int_0_{end:g}_abs_u_minus_rdd", "rms_u_above_50hz", "peak_abs_tau"])
        for j in range(rollout.q.shape[1]):
            writer.writerow([j + 1, *(f"{metrics[f'{q}_{s:g}'][j]:.6g}" for q, s in rollout.windows),
                             *(f"{metrics[key][j]:.6g}" for key in ("feedback_0", "u_hf", "tau_peak"))])
    json_path = out_dir / "metrics.json"
    write_atomically(json_path, json.dumps(document, indent=2, sort_keys=True) + "\n")
    return json_path, csv_path




def print_rollout(name: str, rollout: Rollout, duration: float) -> None:
    """The run's cost and the four integrals per joint (steady-state window: Rollout.windows)."""
    metrics = rollout.metrics()
    print(f"{name}: {rollout.info['plant_steps']} plant steps, {rollout.info['controller_samples']} "
          f"controller samples in {rollout.wall_time:.2f} s wall, "
          f"{rollout.info['cpu_time_s']:.2f} s CPU ({rollout.info['integrator']})")
    for j in range(rollout.q.shape[1]):
        print(f"  joint {j + 1}: " + "  ".join(
            f"int_{s:g}^{duration:g} |{q}| = {metrics[f'{q}_{s:g}'][j]:.4f}" for q, s in rollout.windows))


def report(command: str, rollout: Rollout, folder: Path, *, title: str, controller: str, log: bool = False,
           allow_unbounded: bool = False, extra: dict | None = None,
           figures: Callable[[Path], object] | None = None, lines: tuple[str, ...] = ()) -> int:
    """Write the rollout's folder `folder` (module docstring; `controller`: its figures' label;
    `figures`: writes the caller's own into the folder), print its metrics, summary, the
    caller's `lines` and the verdict; 0, or EXIT_UNBOUNDED if the verdict has findings and not
    `allow_unbounded` (then one line on stderr, too)."""
    problems = findings(rollout)
    document = {"verdict": {"trusted": not problems, "findings": problems}, **(extra or {})}

    def fill(staging: Path) -> None:
        plot_rollout(rollout, staging, controller, title)
        if figures is not None:
            figures(staging)
        if log:
            write_log(rollout, staging / "signals.csv")
        write_metrics(rollout, staging, document)

    try:
        replace_folder(folder, fill, lambda path: (path / "metrics.json").is_file())
    except OSError as error:
        raise input_error(command, f"{error.filename or folder}: --out: {error.strerror or error}") from None
    print_rollout(title, rollout, rollout.time[-1] + rollout.sample_time)
    print("  " + ", ".join(f"{key} = {value:.4g}" if isinstance(value, float) else f"{key} = {value}"
                           for key, value in rollout.summary().items()))
    for line in lines:
        print(f"  {line}")
    print(f"  verdict: {'; '.join(problems) if problems else 'bounded, no joint at its limit'}")
    print(f"wrote {folder}/")
    if not problems:
        return 0
    status = 0 if allow_unbounded else EXIT_UNBOUNDED
    print(f"python -m wamrc {command}: {'warning' if allow_unbounded else 'unbounded'}: {title}: "
          f"{'; '.join(problems)} (exit {status})", file=sys.stderr)
    return status
