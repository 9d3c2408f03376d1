"""Benchmark of the Dask sweep: `python -m wamrc.experiments.bench_sweep [--runs 200] [--duration 60]`.

Runs the shipped sweep_wam_b (WAM, trajectory B, sampled model error and payload, realistic
sensing; its CT controller only, so one rollout per run): `--serial` rollouts one after the
other in this process (the per-run cost without Dask), then all `--runs` on a LocalCluster of
one worker per core, each task timing itself (wall and CPU time inside the worker).

Reported: the sweep's wall time; the per-run time on Dask (wall x workers / runs); Dask's
overhead, the worker time spent outside the rollouts (wall x workers - the tasks' own wall
times: start-up, scheduling, transfer, idle tails) per run, against the serial per-run time;
and the CPU-bound wall time, the tasks' CPU time / workers plus
that overhead. On a shared machine the rollouts themselves slow down with the load (their wall
exceeds their CPU time), which is the machine, not Dask: the decomposition keeps the two apart.

First, the plant's stepping against MuJoCo's: the torques of one 60 s thesis rollout
(thesis_B_ct) replayed open loop on the same plant by `Plant.step` (wamrc/plant/plant_step.c)
and by plain `mujoco.mj_step`, alternated, best of `--rounds` CPU times; the two final states
must be equal bit for bit.
Writes results/bench_sweep.md. A benchmark, not a test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import mujoco
import numpy as np

from wamrc.experiments import sweep as sweeping
from wamrc.experiments.runner import resolve, simulate
from wamrc.experiments.schema import load_experiment, shipped_path, shipped_sweeps
from wamrc.plant.simulator import Plant


def timed_rollout_task(document: dict, run: int, controller: str, seed: int) -> dict:
    """sweeping.rollout_task with its own wall and CPU time (task_wall_s, task_cpu_s)."""
    wall, cpu = time.perf_counter(), time.process_time()
    row = sweeping.rollout_task(document, run, controller, seed)
    return {**row, "task_wall_s": time.perf_counter() - wall, "task_cpu_s": time.process_time() - cpu}


def _run(work: list[tuple], scheduler: str | None, workers: int) -> tuple[float, list[dict]]:
    rows: list[dict] = []
    start = time.perf_counter()
    sweeping.execute(work, scheduler, workers, rows.append, label=f"{len(work)} rollouts ({scheduler or 'dask'})",
                     task=timed_rollout_task)
    return time.perf_counter() - start, rows


def stepping_ab(rounds: int) -> tuple[float, float, int]:
    """Best CPU time [s] of replaying thesis_B_ct's applied torques by Plant.step and by plain
    mj_step (module docstring), and the number of plant steps. Raises AssertionError if the two
    end in different states."""
    resolved = resolve(load_experiment("thesis_B_ct"))
    rollout = simulate(resolved)
    plant = Plant(resolved.robot, resolved.plant_options)
    substeps = resolved.substeps

    def plain(tau: np.ndarray) -> None:
        plant.data.qfrc_applied[:] = tau
        mujoco.mj_step(plant.model, plant.data, nstep=substeps)

    def ours(tau: np.ndarray) -> None:
        plant.step(tau, substeps)

    best, final = {"plant_step": np.inf, "mj_step": np.inf}, {}
    for _ in range(rounds):
        for name, step in (("plant_step", ours), ("mj_step", plain)):
            plant.reset(rollout.q[0], rollout.qd[0])
            start = time.process_time()
            for tau in rollout.tau_applied:
                step(tau)
            best[name] = min(best[name], time.process_time() - start)
            final[name] = np.concatenate([plant.data.qpos, plant.data.qvel])
    assert np.array_equal(final["plant_step"], final["mj_step"]), "Plant.step is not mj_step bit for bit"
    return best["plant_step"], best["mj_step"], len(rollout.tau_applied) * substeps


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wamrc.experiments.bench_sweep", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--serial", type=int, default=6, help="rollouts timed serially (default %(default)s)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the stepping comparison (default %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("results/bench_sweep.md"))
    args = parser.parse_args(argv)
    ours, plain, steps = stepping_ab(args.rounds)
    sweep = sweeping.load_sweep(shipped_path("sweep_wam_b", shipped_sweeps(), "sweep"))
    sweep = sweeping.Sweep({**sweep.base, "duration": args.duration}, sweep.controllers[:1], sweep.sample, sweep.source)
    workers = os.cpu_count() or 1
    work = sweeping.tasks(sweep, args.runs, 0)
    serial_wall, serial_rows = _run(work[:args.serial], "serial", 1)
    load_before = os.getloadavg()[0]
    wall, rows = _run(work, None, workers)
    load = os.getloadavg()[1]
    serial = serial_wall / len(serial_rows)
    serial_cpu = sum(row["task_cpu_s"] for row in serial_rows) / len(serial_rows)
    task_wall = sum(row["task_wall_s"] for row in rows)
    task_cpu = sum(row["task_cpu_s"] for row in rows)
    per_run = wall * workers / len(rows)
    overhead = (wall * workers - task_wall) / len(rows)
    idle_wall = task_cpu / workers + overhead * len(rows) / workers
    lines = ["# Sweep benchmark", "",
             f"Plant stepping, thesis_B_ct's torques replayed ({steps:,} steps), best of {args.rounds}: "
             f"Plant.step {ours:.2f} s CPU ({1e6 * ours / steps:.2f} us per step), plain mj_step {plain:.2f} s "
             f"({1e6 * plain / steps:.2f} us per step), ratio {ours / plain:.2f}; the same final state bit for bit.", "",
             f"{args.runs} rollouts of {args.duration:g} s (sweep_wam_b, CT), LocalCluster of {workers} workers "
             f"(one per core); serial per-run time from {args.serial} rollouts in one process; machine load "
             f"average {load_before:.1f} (1 min) when the sweep started, {load:.1f} (5 min) when it ended, "
             f"{workers} cores.", "",
             "| sweep wall | per run on Dask (wall x workers / runs) | per run serial (CPU) | rollout in a worker: "
             "wall (CPU) | Dask overhead per run | CPU / workers + overhead |",
             "|---|---|---|---|---|---|",
             f"| {wall:.1f} s | {per_run:.2f} s | {serial:.2f} s ({serial_cpu:.2f} s) | "
             f"{task_wall / len(rows):.2f} s ({task_cpu / len(rows):.2f} s) | {overhead:.3f} s "
             f"({100 * overhead / serial:.1f} % of serial) | {idle_wall:.1f} s |", ""]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
