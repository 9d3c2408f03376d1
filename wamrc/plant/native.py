"""Build and load the plant's small C pieces (MuJoCo callbacks) against the headers shipped in
the mujoco wheel. Objects are cached per source hash, compiler flags and MuJoCo version under
$WAMRC_BUILD_DIR (default ~/.cache/wamrc/plant); the build writes to a temporary name and
renames, so parallel processes never load a half-written library."""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import mujoco

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared")
HEADERS = Path(mujoco.__file__).parent / "include"


def build_directory() -> Path:
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "wamrc" / "plant"
    return Path(os.environ.get("WAMRC_BUILD_DIR", default))


@cache
def load_library(source: Path) -> ctypes.CDLL:
    """Compile `source` (once per content) into a shared library and load it."""
    text = source.read_bytes()
    key = hashlib.sha256(text + " ".join(CFLAGS).encode() + mujoco.__version__.encode()).hexdigest()[:16]
    target = build_directory() / f"{source.stem}-{key}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
            partial = Path(scratch) / target.name
            # the MuJoCo headers are not -pedantic clean: -isystem keeps their warnings out
            command = ["cc", *CFLAGS, "-isystem", str(HEADERS), str(source), "-o", str(partial), "-lm"]
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                raise RuntimeError(f"{source}: compilation failed ({' '.join(command)}):\n{result.stderr}")
            os.replace(partial, target)
    return ctypes.CDLL(str(target))
