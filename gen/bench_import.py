"""What the import costs: `python -m gen panda` against `python -m gen panda.urdf --tip panda_link8
--remove panda_hand` (the same robot, converted from example-robot-data's URDF in memory), each
run RUNS times alternately in fresh processes; CPU time (user + system, from the children's
rusage, steadier than wall time on a shared machine) and wall time, best and median. Both write
the same C (checked). `python -m gen.bench_import [--runs N]`.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gen.urdf_models import PANDA_URDF

COMMANDS = {
    "robot file": ["panda"],
    "URDF": [str(PANDA_URDF), "--tip", "panda_link8", "--remove", "panda_hand"],
}


def _run(arguments: list[str], out: Path) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one `python -m gen ARGUMENTS --out OUT`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gen", *arguments, "--out", str(out)], check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime, wall


def _c_digests(folder: Path) -> dict[str, str]:
    return {path.name: hashlib.sha256(path.read_bytes()).hexdigest() for path in sorted(folder.glob("*.c"))}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m gen.bench_import", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in COMMANDS}
    with tempfile.TemporaryDirectory(prefix="bench-import-") as scratch:
        for _ in range(args.runs):
            for name, arguments in COMMANDS.items():
                times[name].append(_run(arguments, Path(scratch) / name))
        digests = [_c_digests(Path(scratch) / name / "panda") for name in COMMANDS]
    assert digests[0] == digests[1], "the two routes wrote different C"
    print(f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs each, the same C from both")
    print(f"{'source':<12} {'CPU best':>9} {'CPU median':>11} {'wall best':>10} {'wall median':>12}")
    for name, samples in times.items():
        cpu, wall = zip(*samples)
        print(f"{name:<12} {min(cpu):8.2f}s {statistics.median(cpu):10.2f}s {min(wall):9.2f}s {statistics.median(wall):11.2f}s")
    cpu_file, cpu_urdf = (statistics.median(cpu for cpu, _ in times[name]) for name in COMMANDS)
    print(f"the URDF costs {cpu_urdf - cpu_file:+.2f} s CPU (median) beyond the robot file")


if __name__ == "__main__":
    main()
