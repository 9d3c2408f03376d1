"""Bring your own robot: a URDF (or xacro) or MJCF file -> an exact robot file -> generated code.

The data flow, one module per step:

    source file --urdf / mjcf--> Tree --chain--> Chain --dh--> DhTable --robot_file--> robot file text
                                                                                  --> gen.robot.Robot

- gen.importer.urdf: URDF through yourdfpy (xacro through the `xacro` package);
  gen.importer.mjcf: MJCF through MuJoCo's compiler. Both give a format-neutral tree
  (gen.importer.tree) of links with inertias and joints.
- gen.importer.chain: the serial chain from --base to --tip, fixed and locked joints merged.
- gen.importer.dh: exact DH parameters between consecutive joint axes, link inertias in DH frames.
- gen.importer.robot_file: the robot file's text, which names its source and its chain.
- gen.importer.right_angles: right angles the source rounds, and what they do to the torques.

`convert` returns the text and the Robot parsed from it, so generating from a source file and
generating from the robot file `python -m gen convert` writes give the same bits.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from pathlib import Path

from gen.importer.chain import Chain, select_chain
from gen.importer.dh import DhTable, dh_table
from gen.importer.mjcf import read_mjcf
from gen.importer.right_angles import exact_right_angles, rounded_rotations, torque_change
from gen.importer.robot_file import robot_file_text, rows, table_lines
from gen.importer.tree import Tree
from gen.importer.urdf import parse_xml, read_urdf
from gen.robot import (CONVENTIONS, NAME_MAX_LENGTH, NAME_PATTERN, Robot, RobotFileError, RobotFileWarning, from_bytes,
                       raise_if_strict, read_regular_file)

SUFFIXES = (".urdf", ".xacro", ".xml")
MAX_SOURCE_BYTES = 64 * 2 ** 20
DEFAULT_COULOMB_WIDTH = 0.01  # rad/s (m/s), written when the source has Coulomb friction


@dataclass(frozen=True)
class ImportOptions:
    """How to take a serial chain out of a source file (the CLI's import options)."""

    tip: str | None = None
    base: str | None = None
    locks: tuple[tuple[str, float], ...] = ()
    removed: tuple[str, ...] = ()
    convention: str = "modified"
    name: str | None = None
    exact_right_angles: bool = False
    coulomb_width: float = DEFAULT_COULOMB_WIDTH
    tool: str | None = None

    def arguments(self) -> list[str]:
        """The options as command-line arguments (canonical order; defaults left out)."""
        result = []
        result += ["--base", self.base] if self.base else []
        result += ["--tip", self.tip] if self.tip else []
        for joint, value in self.locks:
            result += ["--lock", f"{joint}={value!r}"]
        for link in self.removed:
            result += ["--remove", link]
        result += ["--tool", self.tool] if self.tool else []
        result += ["--convention", self.convention] if self.convention != "modified" else []
        result += ["--name", self.name] if self.name else []
        result += ["--exact-right-angles"] if self.exact_right_angles else []
        result += ["--coulomb-width", repr(self.coulomb_width)] if self.coulomb_width != DEFAULT_COULOMB_WIDTH else []
        return result


@dataclass(frozen=True)
class Conversion:
    """A converted source: the robot file's text and name, the Robot parsed from it (its warnings
    include the conversion's), and the DH table as printed by `convert`."""

    text: str
    file_name: str
    robot: Robot
    table: list[str]
    chain: Chain
    dh: DhTable


def is_source(path: str | Path) -> bool:
    """True for the file names the importer reads (.urdf, .xacro, .xml)."""
    return Path(path).suffix.lower() in SUFFIXES


def read_tree(path: Path) -> Tree:
    """The kinematic tree of a URDF, xacro or MJCF file (an .xml file by its root element)."""
    raw = read_regular_file(path, MAX_SOURCE_BYTES)
    sha256 = hashlib.sha256(raw).hexdigest()
    if path.suffix.lower() == ".xml":
        root = parse_xml(path, raw)
        if root.tag == "mujoco":
            return read_mjcf(path, raw, sha256)
        if root.tag != "robot":
            raise RobotFileError(path, "file", f"neither URDF nor MJCF: the root element is <{root.tag}>")
    return read_urdf(path, raw, sha256)


def robot_name(tree: Tree, options: ImportOptions) -> str:
    """--name, else the source's robot name, else the file name, as a C identifier."""
    if options.name is not None:
        if not NAME_PATTERN.match(options.name) or len(options.name) > NAME_MAX_LENGTH:
            raise RobotFileError(tree.source, "--name", f"{options.name!r} is not a name of the form [a-z][a-z0-9_]* "
                                                        f"of at most {NAME_MAX_LENGTH} characters")
        return options.name
    for candidate in (tree.name, tree.source.stem, "robot"):
        name = re.sub(r"[^a-z0-9_]+", "_", candidate.lower()).strip("_")[:NAME_MAX_LENGTH].rstrip("_")
        if NAME_PATTERN.match(name):
            return name
    raise AssertionError("unreachable: 'robot' is a valid name")


def convert(path: str | Path, options: ImportOptions = ImportOptions(), strict: bool = False) -> Conversion:
    """Convert a source file (module docstring); RobotFileError (one line) for a bad file or option."""
    path = Path(path)
    if options.convention not in CONVENTIONS:
        raise RobotFileError(path, "--convention", f"unknown value {options.convention!r} (expected one of {list(CONVENTIONS)})")
    if not options.coulomb_width > 0:
        raise RobotFileError(path, "--coulomb-width", f"must be positive, got {options.coulomb_width}")
    source = read_tree(path)
    rounded = rounded_rotations(source)
    tree = exact_right_angles(source) if options.exact_right_angles else source
    conversion = _convert(tree, options)
    warnings = list(conversion.chain.warnings)
    if rounded:
        warnings.append(_rounding_warning(source, rounded, conversion, options))
    robot = replace(conversion.robot, warnings=tuple(warnings) + conversion.robot.warnings)
    raise_if_strict(robot.warnings, strict)
    return replace(conversion, robot=robot)


def _convert(tree: Tree, options: ImportOptions) -> Conversion:
    chain = select_chain(tree, options.base, options.tip, dict(options.locks), options.removed, options.tool)
    table = dh_table(chain, options.convention)
    name = robot_name(tree, options)
    command = " ".join(["python -m gen convert", _quoted(tree.source.name), *map(_quoted, options.arguments())])
    text = robot_file_text(name, table, chain, command, options.coulomb_width)
    file_name = f"{name}.toml"
    robot = from_bytes(text.encode("utf-8"), Path(file_name))
    return Conversion(text, file_name, robot, table_lines(table, rows(table)), chain, table)


def _quoted(argument: str) -> str:
    return argument if re.fullmatch(r"[\w.,=+:/@-]+", argument) else repr(argument)


def _rounding_warning(source: Tree, rounded: list[tuple[str, float]], conversion: Conversion,
                      options: ImportOptions) -> RobotFileWarning:
    """One warning for all rounded right angles: where, how far, and the torque change between
    the file's angles and exact ones."""
    elements = ", ".join(element for element, _ in rounded[:3]) + (f" and {len(rounded) - 3} more" if len(rounded) > 3 else "")
    worst = max(deviation for _, deviation in rounded)
    other_tree = source if options.exact_right_angles else exact_right_angles(source)
    try:
        other = _convert(other_tree, options).robot
        change, joints = torque_change(conversion.robot, other)
        where = f"; joints {', '.join(map(str, joints))} by more than 1e-12" if joints else ""
        effect = f"the torques differ by up to {change:.2g} relative{where}"
    except RobotFileError as error:
        effect = f"the other reading gives no DH table ({error.reason})"
    if options.exact_right_angles:
        reading = "read as exact right angles (--exact-right-angles): the model deviates from the file"
    else:
        reading = "the model follows the file (--exact-right-angles reads them exactly)"
    return RobotFileWarning(str(source.source), rounded[0][0],
                            f"right angles rounded in the file (up to {worst:.2g} off) in {elements}: {reading}; "
                            f"between the two readings {effect}")
