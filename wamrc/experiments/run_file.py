"""`python -m wamrc run EXPERIMENT.toml [--out DIR]`: one experiment file (wamrc.experiments.schema)
through the runner (wamrc.experiments.runner). Writes OUT/NAME/metrics.json (the experiment as
resolved, run info, the per-joint metrics, the summary metrics; for a Cartesian reference the
tool's distance from its path), metrics.csv, the position / error / nu / torque figures (and
tool_path.png for a Cartesian reference) and, with `log = true`, signals.csv. A shipped file can
be named without its path: `python -m wamrc run thesis_B_rc`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wamrc.cli import input_error
from wamrc.experiments.case2 import plot_rollout, print_rollout, write_metrics
from wamrc.experiments.runner import ENGINES, resolve, simulate, write_log
from wamrc.experiments.schema import EXPERIMENTS_DIR, ExperimentError, load_experiment
from wamrc.plant.closed_loop import DivergedError


def configure(parser: argparse.ArgumentParser) -> None:
    shipped = ", ".join(sorted(path.stem for path in EXPERIMENTS_DIR.glob("*.toml")))
    parser.add_argument("experiment", metavar="EXPERIMENT.toml", help=f"an experiment file, or a shipped one: {shipped}")
    parser.add_argument("--out", type=Path, default=Path("results/run"), help="output folder (default %(default)s)")
    parser.add_argument("--engine", choices=ENGINES, default="c", help="closed loop in C (default) or Python")
    parser.add_argument("--generated", default=None, metavar="DIR",
                        help="folder of the generated run-time-parameter C (default: generated/NAME_params, else the "
                             "per-user cache)")


def cartesian_results(spec, rollout, out_dir: Path) -> dict[str, float]:
    """For a Cartesian reference: the tool's distance from its path (metrics.json "cartesian")
    and tool_path.png, the tool placed by the generated kinematics."""
    from gen.robot import load
    from wamrc.control.linearization import load_dynamics
    from wamrc.experiments.cartesian import plot_tool_path, tool_tracking

    dynamics = load_dynamics(load(spec.robot))
    path, stretch = spec.reference.cartesian.path, 1.0 + spec.imperfections.period_mismatch
    plot_tool_path(path, dynamics, rollout.time, rollout.q, rollout.steady_from, out_dir / "tool_path.png", spec.name,
                   stretch)
    return tool_tracking(path, dynamics, rollout.time, rollout.q, rollout.steady_from, stretch)


def main(args: argparse.Namespace) -> int:
    try:
        spec = load_experiment(args.experiment)
        resolved = resolve(spec)
        rollout = simulate(resolved, engine=args.engine, generated=args.generated)
    except (ExperimentError, DivergedError) as error:
        raise input_error("run", str(error)) from None
    out_dir = args.out / spec.name
    json_path, _ = write_metrics(rollout, out_dir)
    document = json.loads(json_path.read_text())
    document["resolved"] = {"gains": resolved.gains.as_dict(), "rc_delay_s": resolved.delay,
                            "task_period_s": resolved.task_period, "design_period_s": resolved.design_period,
                            "steady_from_s": resolved.steady_from}
    json_path.write_text(json.dumps(document, indent=2, sort_keys=True) + "\n")
    plot_rollout(rollout, out_dir, "rc" if resolved.repetitive.any() else "ct", spec.name)
    if spec.reference.cartesian is not None:
        document["cartesian"] = cartesian_results(spec, rollout, out_dir)
        json_path.write_text(json.dumps(document, indent=2, sort_keys=True) + "\n")
    if spec.log:
        write_log(rollout, out_dir / "signals.csv")
    print_rollout(spec.name, rollout, spec.duration)
    if "cartesian" in document:
        print("  tool: " + ", ".join(f"{key} = {1e3 * value:.4g} mm" for key, value in document["cartesian"].items()))
    summary = rollout.summary()
    print("  " + ", ".join(f"{key} = {value:.4g}" if not isinstance(value, bool) else f"{key} = {value}"
                           for key, value in summary.items()))
    print(f"wrote {out_dir}/")
    return 0
