"""`python -m wamrc run EXPERIMENT.toml [--out DIR] [--allow-unbounded] [--require-as-built]`: one
experiment file (wamrc.experiments.schema) through the runner (wamrc.experiments.runner). Writes
OUT/NAME/metrics.json (the experiment as resolved, run info, the per-joint metrics, the summary
metrics, the certificates of its gains in its loop as built and the verdict; for a Cartesian
reference the tool's distance from its path), metrics.csv, the position / error / nu / torque
figures (and tool_path.png for a Cartesian reference) and, with `log = true`, signals.csv.
OUT/NAME is replaced atomically (gen.emit.folder.replace_folder: staged beside it, then swapped
in), and NAME is a single folder name (schema.NAME_PATTERN), so nothing is written outside OUT.
A shipped file can be named without its path: `python -m wamrc run thesis_B_rc`.

Before the rollout the gains are checked in the experiment's own loop as built
(wamrc.experiments.verdict.certificates): a loop that is not certified is a warning line, or
with --require-as-built an error. After it, the verdict (verdict.findings).

Exit status: 0 the run is bounded and no joint reached its limit; 2 a bad experiment file or
option, or (--require-as-built) gains not certified in the loop as built (one line, nothing
written); 3 the run is not bounded or a joint reached its limit (one line on stderr, the results
written; --allow-unbounded: 0), or the rollout diverged (one line, nothing written, always 3).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from wamrc.cli import check_output_folder, input_error, rollout_progress, warn
from wamrc.control.firmware import ControllerError
from wamrc.dynamics.generated import GeneratedCodeError
from wamrc.experiments.outputs import report
from wamrc.experiments.runner import ENGINES, Resolved, Rollout, check_engine, resolve, simulate
from wamrc.experiments.schema import ExperimentError, load_experiment, shipped_experiments
from wamrc.experiments.verdict import EXIT_UNBOUNDED, certificates, diverged
from wamrc.plant.closed_loop import DivergedError
from wamrc.plant.mjcf import PlantError

COMMAND = "run"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of `python -m wamrc run` to `parser`."""
    parser.add_argument("experiment", metavar="EXPERIMENT.toml",
                        help=f"an experiment file, or a shipped one: {', '.join(shipped_experiments())}")
    parser.add_argument("--out", type=Path, default=Path("results/run"), help="output folder (default %(default)s)")
    parser.add_argument("--engine", choices=ENGINES, default="c", help="closed loop in C (default) or Python")
    parser.add_argument("--generated", default=None, metavar="DIR",
                        help="folder of the generated run-time-parameter C (default: generated/NAME_params, else the "
                             "per-user cache)")
    parser.add_argument("--allow-unbounded", action="store_true",
                        help=f"exit 0 even if the run is not bounded or a joint reaches its limit (default: exit "
                             f"{EXIT_UNBOUNDED})")
    parser.add_argument("--require-as-built", action="store_true",
                        help="refuse gains that are not certified in the experiment's own loop as built (exit 2)")


def cartesian_results(spec, rollout) -> tuple[dict[str, float], Callable[[Path], object]]:
    """For a Cartesian reference: the tool's distance from its path (metrics.json "cartesian")
    and the writer of tool_path.png into a folder, the tool placed by the generated kinematics."""
    from gen.robot import load
    from wamrc.control.linearization import load_dynamics
    from wamrc.experiments.cartesian import plot_tool_path, tool_tracking

    dynamics = load_dynamics(load(spec.robot))
    path, stretch = spec.reference.cartesian.path, 1.0 + spec.imperfections.period_mismatch
    tracking = tool_tracking(path, dynamics, rollout.time, rollout.q, rollout.steady_from, stretch)
    return tracking, lambda folder: plot_tool_path(path, dynamics, rollout.time, rollout.q, rollout.steady_from,
                                                   folder / "tool_path.png", spec.name, stretch)


def main(args: argparse.Namespace) -> int:
    """Run `python -m wamrc run` with the parsed `args`; returns the exit code."""
    check_output_folder(COMMAND, args.out)
    try:
        spec = load_experiment(args.experiment)
        resolved = resolve(spec)
        check_engine(spec, args.engine)
    except ExperimentError as error:
        raise input_error(COMMAND, str(error)) from None
    check_output_folder(COMMAND, args.out / spec.name)
    if (args.out / spec.name).is_symlink():
        raise input_error(COMMAND, f"{args.out / spec.name}: --out: is a symbolic link; refusing to replace it")
    loops = certificates(resolved)
    for loop in loops:
        if not loop.stable:
            message = f"{spec.source or spec.name}: controller.gains: {loop.describe()}"
            if args.require_as_built:
                raise input_error(COMMAND, message + " (--require-as-built)")
            warn(COMMAND, message + "; the run may diverge")
    try:
        with rollout_progress(COMMAND, resolved.nticks, spec.sample_time) as progress:
            rollout = simulate(resolved, engine=args.engine, generated=args.generated, progress=progress)
    except (ExperimentError, GeneratedCodeError, PlantError, ControllerError) as error:
        raise input_error(COMMAND, f"--generated: {error}" if isinstance(error, GeneratedCodeError) else str(error)) \
            from None
    except DivergedError as error:
        return diverged(COMMAND, spec.name, error)
    extra = {"resolved": resolved_document(resolved, rollout), "certificates": [loop.describe() for loop in loops]}
    figures, lines = None, ()
    if spec.reference.cartesian is not None:
        extra["cartesian"], figures = cartesian_results(spec, rollout)
        lines = ("tool: " + ", ".join(f"{key} = {1e3 * value:.4g} mm" for key, value in extra["cartesian"].items()),)
    return report(COMMAND, rollout, args.out / spec.name, title=spec.name, controller=controller_label(resolved),
                  log=spec.log, allow_unbounded=args.allow_unbounded, extra=extra, figures=figures, lines=lines)


def controller_label(resolved: Resolved) -> str:
    """The figures' label: "rc" if some joint runs the repetitive law, else "ct"."""
    return "rc" if resolved.repetitive.any() else "ct"


def resolved_document(resolved: Resolved, rollout: Rollout) -> dict:
    """metrics.json's "resolved": the gains, the RC's delay, the periods and the summary's windows."""
    return {"gains": resolved.gains.as_dict(), "rc_delay_s": resolved.delay, "task_period_s": resolved.task_period,
            "design_period_s": resolved.design_period, "steady_from_s": resolved.steady_from,
            "late_from_s": rollout.late_from}
