"""`python -m gen NAME|FILE [--out DIR] [--check] [--runtime-parameters] [--drives]
[--derivation recursive|trace] [--precision double|float] [--strict]`: generate the dynamics code
(and the CT / RC controller over it) of a robot into DIR/NAME (default: generated/ of the working
directory, which in the repository's checkout is the committed output).

Physically odd but valid robot data print one `warning: FILE: FIELD: REASON` line each on
stderr and generation proceeds; with --strict they are errors.

Exit status: 0 written or up to date; 1 --check found stale, missing or extra files;
2 bad robot file (or a warning under --strict), bad arguments or an output folder that cannot
be written (one-line message on stderr; nothing is written, the previous DIR/NAME, if any, is
left as it was).
"""

from __future__ import annotations

import argparse
import errno
import json
import sys
from pathlib import Path

from gen.emit import MANIFEST, PRECISIONS, check, emit, file_names, folder_name
from gen.emit.c_code import describe_operations
from gen.model import DERIVATIONS, QUANTITIES, TERMS, SymbolicModel, build_model
from gen.robot import RobotFileError, load

GENERATED_DIR = Path("generated")


def parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen`."""
    result = argparse.ArgumentParser(
        prog="python -m gen",
        description="Generate C99 and CasADi code for the dynamics tau = M(q) qdd + V(q, qd) + G(q) of a robot "
                    "described by a DH robot file: DIR/NAME/NAME_dynamics.{h,c}, the controller NAME_controller.{h,c}, one "
                    "NAME_QUANTITY.casadi per quantity (mass_matrix, coriolis, gravity, inverse_dynamics, coriolis_matrix, "
                    "regressor, base_regressor; friction with --drives) and manifest.json.",
        epilog="exit status: 0 written or up to date; 1 --check found differences; "
               "2 bad robot file, bad arguments or output folder not writable",
    )
    result.add_argument("robot", metavar="NAME|FILE", help="a shipped robot (gen/robots/NAME.toml) or a robot file path")
    result.add_argument(
        "--out", metavar="DIR", type=Path, default=GENERATED_DIR,
        help="write DIR/NAME, replacing it atomically (default: ./generated)",
    )
    result.add_argument(
        "--check", action="store_true",
        help="write nothing; exit 1 naming the files of DIR/NAME that are stale, missing or extra",
    )
    result.add_argument(
        "--runtime-parameters", action="store_true",
        help="take the 10-per-link standard parameters as a trailing argument p (output NAME_params)",
    )
    result.add_argument(
        "--drives", action="store_true",
        help="add the robot file's rotor inertias (to M and tau) and joint friction (NAME_friction) "
             "(output NAME_drives)",
    )
    result.add_argument(
        "--derivation", choices=DERIVATIONS, default="recursive",
        help="recursive (default): the regrouped recursive algorithms; trace: M, V, G, V + G, tau straight from "
             "the thesis' U_ij trace formulas (eqs. 17-22) after CSE (output NAME_trace)",
    )
    result.add_argument(
        "--precision", choices=PRECISIONS, default="double",
        help="C in double (default) or single precision: float literals, sinf/cosf, no double promotion "
             "(output NAME_float / NAME_params_float)",
    )
    result.add_argument(
        "--strict", action="store_true",
        help="treat warnings about physically odd robot data (idealised links, probable unit mistakes) as errors",
    )
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (see the module docstring)."""
    args = parser().parse_args(argv)
    try:
        robot = load(args.robot, strict=args.strict)
        model = build_model(robot, runtime_parameters=args.runtime_parameters, strict=args.strict, drives=args.drives,
                            derivation=args.derivation)
    except RobotFileError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for warning in model.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    try:
        return _check(model, args) if args.check else _write(model, args.out, args.precision)
    except OSError as error:
        unwritable = error.errno in (errno.EACCES, errno.EPERM, errno.EROFS)
        hint = " (choose a writable folder with --out DIR)" if unwritable and not args.check else ""
        print(f"error: {error.filename or args.out}: {error.strerror or error}{hint}", file=sys.stderr)
        return 2


def _check(model: SymbolicModel, args: argparse.Namespace) -> int:
    problems = check(model, args.out, args.precision)
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        command = ["python -m gen", args.robot] + (["--out", str(args.out)] if args.out != GENERATED_DIR else [])
        command += ["--derivation", args.derivation] if args.derivation != "recursive" else []
        command += ["--drives"] if args.drives else []
        command += ["--runtime-parameters"] if args.runtime_parameters else []
        command += ["--precision", args.precision] if args.precision != "double" else []
        print(f"{args.out / folder_name(model, args.precision)} is out of date: run {' '.join(command)}", file=sys.stderr)
        return 1
    print(f"{args.out / folder_name(model, args.precision)} is up to date")
    return 0


def _write(model: SymbolicModel, out_dir: Path, precision: str) -> int:
    folder = emit(model, out_dir, precision)
    print(f"wrote {folder}")
    for line in summary(folder, folder.name):
        print(f"  {line}")
    return 0


def summary(folder: Path, name: str) -> list[str]:
    """One line per generated file: name, size and what it holds (for a .casadi file, the
    operation counts of its Function, as recorded in the manifest)."""
    manifest = json.loads((folder / MANIFEST).read_text())
    operations = manifest["operations"]
    holds = {file: [quantity for quantity, function in manifest["functions"].items() if file in function["sources"]]
             for file in manifest["sources"]}
    contents = {f"{name}_dynamics.h": "C99 declarations",
                **{file: "C99 definitions: " + ", ".join(quantities) for file, quantities in holds.items()},
                f"{name}_controller.h": "C99 controller API", f"{name}_controller.c": "C99 controller",
                MANIFEST: "hashes, operation counts" + (f", {manifest['base_parameters']['count']} base parameters"
                                                         if "base_parameters" in manifest else "")}
    for quantity in operations:
        contents[f"{name}_{quantity}.casadi"] = describe_operations(operations[quantity])
    width = max(map(len, contents))
    quantities = [quantity for quantity in (*QUANTITIES, *TERMS) if quantity in operations]
    return [f"{file_name:<{width}} {(folder / file_name).stat().st_size:>7} bytes  {contents[file_name]}"
            for file_name in file_names(name, quantities, manifest["sources"])]

if __name__ == "__main__":
    sys.exit(main())
