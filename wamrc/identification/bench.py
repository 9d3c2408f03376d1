"""`python -m wamrc.identification.bench [--duration S] [--repeat R] [--robot NAME|FILE]`: how long
the estimation takes.

The case of the README: the WAM with rotor inertias and friction (wam7_friction, the shipped
wamrc/identification/files/wam7_friction.toml, or --robot),
DURATION s of 1 kHz data from MuJoCo (wamrc.identification.synthetic: a Fourier trajectory, encoder
quantisation, Gaussian torque noise), written as a CSV log and read back. Timed, best of R runs:
reading the log; least squares (filtering, the compiled batched base regressor at every sample,
the parallel filter and decimation, WLS with its deviations); the consistent SDP estimate.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from wamrc.identification.consistent import consistent_estimate
from wamrc.identification.filtering import DEFAULT_CUTOFF
from wamrc.identification.identify import Model, regression
from wamrc.identification.least_squares import estimate
from wamrc.identification.log import read_log, write_log
from wamrc.identification.robot_file import load_robot
from wamrc.identification.synthetic import fourier_trajectory, mujoco_torque

RATE = 1000.0
TORQUE_NOISE = 0.005  # of each joint's effort
ENCODER_COUNTS = 4096


def best(function, repeat: int) -> tuple[float, object]:
    """The shortest wall time of `repeat` calls, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wamrc.identification.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of 1 kHz data (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing, the best is shown (default %(default)s)")
    parser.add_argument("--robot", default="wam7_friction", metavar="NAME|FILE",
                        help="the robot (default %(default)s)")
    args = parser.parse_args(argv)
    robot = load_robot(args.robot)
    model = Model.of(robot)
    t, q, qd, qdd = fourier_trajectory(robot, args.duration, RATE, seed=7)
    tau = mujoco_torque(robot, q, qd, qdd)
    rng = np.random.default_rng(8)
    step = 2.0 * np.pi / (ENCODER_COUNTS * np.array([link.transmission for link in robot.links]))
    effort = np.array([link.effort for link in robot.links])
    with tempfile.TemporaryDirectory(prefix="wamrc-identification-bench-") as scratch:
        path = write_log(Path(scratch) / "run.csv", t, np.round(q / step) * step,
                         tau + rng.normal(size=tau.shape) * TORQUE_NOISE * effort)
        read_seconds, log = best(lambda: read_log(path), args.repeat)
    ls_seconds, ls = best(lambda: estimate(*_arrays(regression(model, log, DEFAULT_CUTOFF, "sampled"))), args.repeat)
    sdp_seconds, _ = best(lambda: consistent_estimate(model.base.matrix, ls.beta, ls.information, model.nominal,
                                                      robot.ndof), args.repeat)
    print(f"{robot.name}: {log.samples} samples x {robot.ndof} joints x {model.base.count} base parameters "
          f"({args.duration:g} s at {RATE:g} Hz), best of {args.repeat}")
    print(f"  read the CSV log          {read_seconds:6.2f} s")
    print(f"  least squares (WLS)       {ls_seconds:6.2f} s")
    print(f"  consistent estimate (SDP) {sdp_seconds:6.2f} s")
    print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other jobs slow every step)")
    return 0


def _arrays(data) -> tuple[np.ndarray, np.ndarray]:
    return data.regressor, data.torque


if __name__ == "__main__":
    raise SystemExit(main())
