"""Build and load the plant's small C pieces (friction callback, closed loop) against the headers shipped in
the mujoco wheel. Objects are cached per source hash, compiler flags and MuJoCo version in
build/plant/ (next to wamrc.compiled's build/compiled/); the build writes to a temporary name
and renames, so parallel processes never load a half-written library."""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import mujoco

from wamrc.compiled import REPO_DIR

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared")
HEADERS = Path(mujoco.__file__).parent / "include"
BUILD_DIR = REPO_DIR / "build" / "plant"


@cache
def load_library(source: Path, extra_flags: tuple[str, ...] = ()) -> ctypes.CDLL:
    """Compile `source` (once per content and flags) into a shared library and load it."""
    flags = (*CFLAGS, *extra_flags)
    text = source.read_bytes()
    key = hashlib.sha256(text + " ".join(flags).encode() + mujoco.__version__.encode()).hexdigest()[:16]
    target = BUILD_DIR / f"{source.stem}-{key}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
            partial = Path(scratch) / target.name
            # the MuJoCo headers are not -pedantic clean: -isystem keeps their warnings out
            command = ["cc", *flags, "-isystem", str(HEADERS), str(source), "-o", str(partial), "-lm"]
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                raise RuntimeError(f"{source}: compilation failed ({' '.join(command)}):\n{result.stderr}")
            os.replace(partial, target)
    return ctypes.CDLL(str(target))
