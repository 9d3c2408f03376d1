"""`python -m gen NAME|FILE [--out DIR] [--check] [--runtime-parameters] [--drives]
[--derivation recursive|trace] [--precision double|float] [--strict] [IMPORT OPTIONS]`: generate the
dynamics code (and the CT / RC controller over it) of a robot into DIR/NAME (default: generated/ of
the working directory, which in the repository's checkout is the committed output).

FILE is a robot file (TOML), or a URDF (.urdf, .xacro) or MJCF (.xml) file, which is converted
first (gen.importer) exactly as `python -m gen convert FILE [-o ROBOT.toml] [IMPORT OPTIONS]` does:
that command writes the robot file (default NAME.toml) and prints its DH table; generating from
the written file gives the same bits as generating from the source. IMPORT OPTIONS: --tip LINK,
--base LINK, --lock JOINT=VALUE, --remove LINK, --tool LINK, --convention, --name, --exact-right-angles,
--coulomb-width, --explain.

Physically odd but valid robot data print one `warning: FILE: FIELD: REASON` line each on
stderr and generation proceeds; with --strict they are errors.

Exit status: 0 written or up to date; 1 --check found stale, missing or extra files;
2 bad robot or source file (or a warning under --strict), bad arguments or an output folder or
file that cannot be written (one-line message on stderr; nothing is written, the previous
DIR/NAME or ROBOT.toml, if any, is left as it was).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
import tempfile
from pathlib import Path

from gen.emit import MANIFEST, PRECISIONS, check, emit, file_names, folder_name
from gen.emit.c_code import describe_operations
from gen.importer import DEFAULT_COULOMB_WIDTH, Conversion, ImportOptions, convert, is_source
from gen.model import DERIVATIONS, EXTENSIONS, QUANTITIES, TERMS, SymbolicModel, build_model
from gen.robot import CONVENTIONS, Robot, RobotFileError, load

GENERATED_DIR = Path("generated")


def parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen`."""
    result = argparse.ArgumentParser(
        prog="python -m gen",
        description="Generate C99 and CasADi code for the dynamics tau = M(q) qdd + V(q, qd) + G(q) of a robot "
                    "described by a DH robot file: DIR/NAME/NAME_dynamics.{h,c}, the controller NAME_controller.{h,c}, one "
                    "NAME_QUANTITY.casadi per quantity (mass_matrix, coriolis, gravity, inverse_dynamics, coriolis_matrix, "
                    "regressor, base_regressor; friction with --drives; forward_dynamics, mass_matrix_inverse, "
                    "inverse_dynamics_derivatives, forward_dynamics_derivatives, link_poses, tool_pose, tool_jacobian, "
                    "tool_jacobian_local, tool_jacobian_dot_qd) and manifest.json.",
        epilog="exit status: 0 written or up to date; 1 --check found differences; "
               "2 bad robot file, bad arguments or output folder not writable",
    )
    result.add_argument("robot", metavar="NAME|FILE",
                        help="a shipped robot (gen/robots/NAME.toml), a robot file, or a URDF / MJCF file "
                             "(`python -m gen convert --help` explains the conversion)")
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
    add_import_options(result)
    return result


def _lock(text: str) -> tuple[str, float]:
    joint, separator, value = text.rpartition("=")
    try:
        if not separator or not joint:
            raise ValueError
        return joint, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected JOINT=VALUE (a number), got {text!r}") from None


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_import_options(result: argparse.ArgumentParser) -> None:
    """The options of a URDF / MJCF source (gen.importer.ImportOptions)."""
    group = result.add_argument_group("URDF / MJCF sources (FILE.urdf, FILE.xacro, FILE.xml)")
    group.add_argument("--tip", metavar="LINK", help="the chain's last link (needed where the tree branches)")
    group.add_argument("--base", metavar="LINK", help="the chain's first link, fixed (default: the root link)")
    group.add_argument("--lock", metavar="JOINT=VALUE", type=_lock, action="append", default=[],
                       help="fix a joint off the chain at VALUE (rad or m); a joint that mimics it follows (repeatable)")
    group.add_argument("--remove", metavar="LINK", action="append", default=[],
                       help="leave out LINK and everything below it (repeatable)")
    group.add_argument("--tool", metavar="LINK",
                       help="the tool frame [tool]: a link (MJCF: a body or a site) fixed to the tip through fixed "
                            "joints, possibly below a removed link")
    group.add_argument("--convention", choices=CONVENTIONS, default="modified",
                       help="the DH convention of the robot file (default: modified, frames on the joint axes)")
    group.add_argument("--name", help="the robot's name (default: the source's robot name, as a C identifier)")
    group.add_argument("--exact-right-angles", action="store_true",
                       help="read the right angles the file rounds (e.g. 1.57079632679) as exact (the model then "
                            "deviates from the file; a warning says by how much)")
    group.add_argument("--coulomb-width", metavar="W", type=_positive, default=DEFAULT_COULOMB_WIDTH,
                       help=f"coulomb_width [rad/s] written when the source has Coulomb friction (default {DEFAULT_COULOMB_WIDTH})")
    group.add_argument("--explain", action="store_true", help="print the DH table: which joint became which row, the offsets")


def import_options(args: argparse.Namespace) -> ImportOptions:
    """The ImportOptions of the parsed import arguments (--tip, --base, --lock, ...)."""
    return ImportOptions(tip=args.tip, base=args.base, locks=tuple(args.lock), removed=tuple(args.remove),
                         convention=args.convention, name=args.name, exact_right_angles=args.exact_right_angles,
                         coulomb_width=args.coulomb_width, tool=args.tool)


def convert_parser() -> argparse.ArgumentParser:
    """The command line of `python -m gen convert`."""
    result = argparse.ArgumentParser(
        prog="python -m gen convert",
        description="Convert the serial chain of a URDF (.urdf, .xacro) or MJCF (.xml) file into an exact robot file "
                    "(DH table, link inertias in the DH frames, limits and drive data) and print its DH table.",
        epilog="exit status: 0 written; 2 bad source file, bad arguments or output file not writable",
    )
    result.add_argument("source", metavar="FILE", help="a URDF, xacro or MJCF file")
    result.add_argument("-o", "--output", metavar="ROBOT.toml", type=Path,
                        help="the robot file to write (default: NAME.toml in the working directory)")
    result.add_argument("--strict", action="store_true", help="treat warnings as errors")
    add_import_options(result)
    return result


def convert_main(argv: list[str]) -> int:
    """`python -m gen convert`: write the robot file atomically and print its DH table."""
    args = convert_parser().parse_args(argv)
    try:
        conversion = _converted(args.source, args, args.strict)
    except RobotFileError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    _print_warnings(conversion.robot)
    target = args.output if args.output is not None else Path(conversion.file_name)
    try:
        _write_atomically(target, conversion.text.encode("utf-8"))
    except OSError as error:
        print(f"error: {error.filename or target}: {error.strerror or error}", file=sys.stderr)
        return 2
    print(f"converted {Path(args.source).name} -> {target}")
    for line in conversion.table:
        print(f"  {line}")
    return 0


def _converted(source: str, args: argparse.Namespace, strict: bool) -> Conversion:
    if not is_source(source):
        raise RobotFileError(source, "file", "not a URDF, xacro or MJCF file (expected .urdf, .xacro or .xml)")
    return convert(source, import_options(args), strict)


def _write_atomically(target: Path, data: bytes) -> None:
    """Write `data` to `target` through a temporary file in its folder (no partial file)."""
    descriptor, temporary = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or Path("."))
    try:
        with os.fdopen(descriptor, "wb") as file:
            file.write(data)
        os.replace(temporary, target)
    except BaseException:
        os.unlink(temporary)
        raise


def _print_warnings(robot: Robot) -> None:
    for warning in robot.warnings:
        print(f"warning: {warning}", file=sys.stderr)


def _robot(args: argparse.Namespace) -> Robot:
    """The robot of NAME|FILE: a robot file, or a source converted in memory."""
    if is_source(args.robot):
        conversion = _converted(args.robot, args, args.strict)
        if args.explain:
            for line in conversion.table:
                print(line)
        return conversion.robot
    given = [option for option, value in (("--tip", args.tip), ("--base", args.base), ("--lock", args.lock),
                                          ("--remove", args.remove), ("--tool", args.tool), ("--name", args.name),
                                          ("--exact-right-angles", args.exact_right_angles), ("--explain", args.explain),
                                          ("--convention", args.convention != "modified"),
                                          ("--coulomb-width", args.coulomb_width != DEFAULT_COULOMB_WIDTH)) if value]
    if given:
        raise RobotFileError(args.robot, given[0], "applies to URDF and MJCF files only (.urdf, .xacro, .xml)")
    return load(args.robot, strict=args.strict)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["convert"]:
        return convert_main(argv[1:])
    args = parser().parse_args(argv)
    try:
        robot = _robot(args)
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
        command = ["python -m gen", args.robot] + (import_options(args).arguments() if is_source(args.robot) else [])
        command += ["--out", str(args.out)] if args.out != GENERATED_DIR else []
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
    quantities = [quantity for quantity in (*QUANTITIES, *TERMS, *EXTENSIONS) if quantity in operations]
    return [f"{file_name:<{width}} {(folder / file_name).stat().st_size:>7} bytes  {contents[file_name]}"
            for file_name in file_names(name, quantities, manifest["sources"])]

if __name__ == "__main__":
    sys.exit(main())
