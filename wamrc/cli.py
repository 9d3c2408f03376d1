"""Command-line pieces shared by the `python -m wamrc` commands: comma-separated number
arguments (one per joint, too), the one-line error for a bad input and the one-line warning,
the checks of an output file or folder before any work starts, and the progress bar of long
runs."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from gen.files import UnreadableFile, check_utf8_path, file_kind, one_line


def _numbers(text: str) -> tuple[float, ...]:
    """The comma-separated numbers of `text`; () if any part is not a number."""
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError:
        return ()


def comma_separated(count: int, names: str) -> Callable[[str], tuple[float, ...]]:
    """An argparse type: `count` finite numbers separated by commas, e.g. names="d0,d1"."""

    def parse(text: str) -> tuple[float, ...]:
        values = _numbers(text)
        if len(values) != count or not all(math.isfinite(value) for value in values):
            raise argparse.ArgumentTypeError(
                f"expected {names} ({count} finite numbers separated by commas), got {text!r}")
        return values

    return parse


def number(positive: bool = False, minimum: float | None = None) -> Callable[[str], float]:
    """An argparse type: one finite number, > 0 (`positive`) or >= `minimum` if given."""
    kind = "a positive number" if positive else f"a number >= {minimum:g}" if minimum is not None else "a number"

    def parse(text: str) -> float:
        values = _numbers(text)
        if len(values) != 1 or not math.isfinite(values[0]) or (positive and not values[0] > 0.0) \
                or (minimum is not None and not values[0] >= minimum):
            raise argparse.ArgumentTypeError(f"expected {kind} (finite), got {text!r}")
        return values[0]

    return parse


def per_joint_numbers(positive: bool) -> Callable[[str], tuple[float, ...]]:
    """An argparse type: one finite number or one per joint, separated by commas, each > 0
    (`positive`) or >= 0."""
    kind = "positive number" if positive else "number >= 0"

    def parse(text: str) -> tuple[float, ...]:
        values = _numbers(text)
        if not values or not all(math.isfinite(v) and (v > 0.0 if positive else v >= 0.0) for v in values):
            raise argparse.ArgumentTypeError(f"expected one {kind} or one per joint, separated by commas, "
                                             f"got {text!r}")
        return values

    return parse


def per_joint(command: str, flag: str, values: tuple[float, ...], ndof: int) -> np.ndarray:
    """The values of a per_joint_numbers option as one per joint (one value broadcast); one
    value or `ndof` are accepted, anything else is the command's input error."""
    if len(values) not in (1, ndof):
        raise input_error(command, f"{flag}: needs 1 or {ndof} numbers (one per joint), got {len(values)}")
    return np.broadcast_to(np.array(values, dtype=float), (ndof,))


def input_error(command: str, message: str) -> SystemExit:
    """The exit of `python -m wamrc COMMAND` on a bad input: writes `python -m wamrc COMMAND:
    error: MESSAGE` (one line) on stderr and returns the exit with status 2 (`raise
    input_error(...) from None`, so no traceback)."""
    print(f"python -m wamrc {command}: error: {one_line(message)}", file=sys.stderr)
    return SystemExit(2)


def warn(command: str, message: str) -> None:
    """One line `python -m wamrc COMMAND: warning: MESSAGE` on stderr."""
    print(f"python -m wamrc {command}: warning: {one_line(message)}", file=sys.stderr)


def _output_path(command: str, path: Path, flag: str) -> None:
    try:
        check_utf8_path(path)
    except UnreadableFile as error:
        raise input_error(command, f"{path}: {flag}: {error.reason}") from None
    if "\0" in str(path):
        raise input_error(command, f"{path}: {flag}: the path contains a NUL character")


def check_output_folder(command: str, path: Path, flag: str = "--out") -> None:
    """Exit with the command's input error unless `path` can be an output folder: a UTF-8 path
    that is a folder or does not exist yet (whose nearest existing parent is a folder). Checked
    before any work, so that a bad --out costs nothing and writes nothing."""
    _output_path(command, path, flag)
    existing = next((parent for parent in (path, *path.parents) if os.path.lexists(parent)), Path("."))
    if not existing.is_dir():
        where = "exists and is not a folder" if existing == path else f"{existing} is not a folder"
        raise input_error(command, f"{path}: {flag}: {where}")


def check_output_file(command: str, path: Path, flag: str = "--out") -> None:
    """Exit with the command's input error unless `path` can be written as a file: a UTF-8 path
    that is not a folder, whose folder is one or can be made one (check_output_folder)."""
    _output_path(command, path, flag)
    if path.is_dir():
        raise input_error(command, f"{path}: {flag}: is a folder, not a file")
    if os.path.lexists(path) and not (path.is_symlink() or path.is_file()):
        raise input_error(command, f"{path}: {flag}: exists and is {file_kind(os.lstat(path).st_mode)}, not a file")
    check_output_folder(command, path.parent if str(path.parent) else Path("."), flag)


def progress_bar(total: int, label: str) -> tqdm:
    """A tqdm bar on stderr for `total` units of work; silent for runs shorter than 1 s."""
    return tqdm(total=total, desc=label, file=sys.stderr, delay=1.0, mininterval=0.2, leave=True)
