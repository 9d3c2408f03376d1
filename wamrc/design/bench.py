"""`python -m wamrc.design.bench`: speed of the sampled stability check of the loop as built
(wamrc.design.stability.sampled_check: the scalar characteristic polynomial of degree D + 3..5
solved by Aberth-Ehrlich) against a dense eigenvalue solve of the explicit state matrix
(`sampled_state_matrix`, 2D + 3..5 states, numpy.linalg.eigvals / LAPACK geev), in this process,
at the thesis' settings (D = 984 at 1 kHz, 492 at 500 Hz). Reports the median time of each over
a few repetitions, their ratio, and the spectral radii (which agree). Timings are reported,
never asserted.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np

from wamrc.control.gains import THESIS_GAINS
from wamrc.design.lmi import REAL_LOOPS
from wamrc.design.stability import Implementation, LoopSpec, sampled_check, sampled_state_matrix

TARGET_SECONDS = 1.0
"""The as-built check at D ~ 1000 should take under a second."""


def _median_seconds(function, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - started)
    return statistics.median(times), result


def main(argv: list[str] | None = None) -> int:
    """`python -m wamrc.design.bench`: time the design's checks; prints the table."""
    parser = argparse.ArgumentParser(prog="python -m wamrc.design.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="repetitions of the polynomial check (median)")
    parser.add_argument("--dense-repeats", type=int, default=1, help="repetitions of the dense solve")
    args = parser.parse_args(argv)
    loop = LoopSpec.from_period()
    print(f"{'loop':<62}{'D':>5}{'states':>8}{'polynomial s':>14}{'dense s':>10}{'ratio':>8}  radius (both)")
    for implementation in (Implementation.thesis(), *REAL_LOOPS):
        built = implementation.loop(loop)
        polynomial, check = _median_seconds(lambda: sampled_check(THESIS_GAINS, loop, implementation), args.repeats)
        matrix = sampled_state_matrix(THESIS_GAINS, loop, implementation).toarray()
        dense, eigenvalues = _median_seconds(lambda: np.linalg.eigvals(matrix), args.dense_repeats)
        label = replace(implementation, sample_time=built.sample_time).describe()
        print(f"{label:<62}{built.delay_samples:>5}{check.states:>8}{polynomial:>14.3f}{dense:>10.2f}"
              f"{dense / polynomial:>8.1f}  {check.radius:.9f} / {np.max(np.abs(eigenvalues)):.9f}")
    print(f"(target: the polynomial check under {TARGET_SECONDS:g} s at D ~ 1000)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
