"""`python -m gen NAME|FILE [--out DIR] [--check] [--runtime-parameters]`: generate the
dynamics code of a robot into DIR/NAME (default: the repository's generated/).

Exit status: 0 written or up to date; 1 --check found stale, missing or extra files;
2 bad robot file or bad arguments (one-line message on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gen.emit import check, emit
from gen.model import build_model
from gen.robot import RobotFileError, load

GENERATED_DIR = Path(__file__).resolve().parent.parent / "generated"


def parser() -> argparse.ArgumentParser:
    result = argparse.ArgumentParser(
        prog="python -m gen",
        description="Generate C and CasADi dynamics (M, V, G, inverse dynamics) from a DH robot file.",
        epilog="exit status: 0 written or up to date; 1 --check found differences; 2 bad robot file or arguments",
    )
    result.add_argument("robot", metavar="NAME|FILE", help="a shipped robot (gen/robots/NAME.toml) or a robot file path")
    result.add_argument(
        "--out", metavar="DIR", type=Path, default=GENERATED_DIR,
        help="write DIR/NAME (default: the repository's generated/)",
    )
    result.add_argument(
        "--check", action="store_true",
        help="write nothing; exit 1 naming the files of DIR/NAME that are stale, missing or extra",
    )
    result.add_argument(
        "--runtime-parameters", action="store_true",
        help="take the 10-per-link standard parameters as a trailing argument p (output NAME_params)",
    )
    return result


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        robot = load(args.robot)
    except RobotFileError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2

    model = build_model(robot, runtime_parameters=args.runtime_parameters)
    if args.check:
        problems = check(model, args.out)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            command = ["python -m gen", args.robot] + (["--out", str(args.out)] if args.out != GENERATED_DIR else [])
            command += ["--runtime-parameters"] if args.runtime_parameters else []
            print(f"{args.out / model.name} is out of date: run {' '.join(command)}", file=sys.stderr)
            return 1
        print(f"{args.out / model.name} is up to date")
        return 0
    print(f"wrote {emit(model, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
