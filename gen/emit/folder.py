"""Replace an output folder atomically, and compare two folders file by file.

A folder is filled in a temporary sibling directory, then swapped in with renames (old aside,
new in, old deleted), so a failure at any point leaves the previous folder untouched and no
half-written files behind.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

FOLDER_MODE = 0o755


def replace_folder(target: Path, fill: Callable[[Path], None]) -> None:
    """Call fill(staging) on an empty temporary sibling of `target`, then swap it into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    try:
        os.chmod(staging, FOLDER_MODE)
        fill(staging)
        _swap_in(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _swap_in(staging: Path, target: Path) -> None:
    if not target.exists():
        os.rename(staging, target)
        return
    aside = staging.with_name(staging.name.replace(".new-", ".old-", 1))
    os.rename(target, aside)
    try:
        os.rename(staging, target)
    except BaseException:
        os.rename(aside, target)
        raise
    shutil.rmtree(aside)


def compare_folders(expected: Path, actual: Path) -> list[str]:
    """Lines naming each file of `actual` that is stale, missing or extra relative to
    `expected`, sorted by file name; empty when the two hold byte-identical files."""
    if not actual.is_dir():
        return [f"missing: {actual}"]
    wanted = {path.name: path for path in expected.iterdir()}
    present = {path.name: path for path in actual.iterdir()}
    problems = []
    for name in sorted(wanted.keys() | present.keys()):
        if name not in present:
            problems.append(f"missing: {actual / name}")
        elif name not in wanted:
            problems.append(f"extra: {actual / name}")
        elif not present[name].is_file() or present[name].read_bytes() != wanted[name].read_bytes():
            problems.append(f"stale: {actual / name}")
    return problems
