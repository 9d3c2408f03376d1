"""Building the benchmark's C and C++ (gen.bench, gen.bench_peer): the compiler flags every side
is built with, running a command, and the builds that take minutes (Pinocchio's header-only
C++), compiled once and cached under a hash of what they are made from."""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Sequence

from gen.cache import cache_dir

OPTIMISATION = ["-O3", "-march=x86-64-v3", "-DNDEBUG"]
"""Every measured side's flags (valgrind cannot run AVX-512)."""
PINOCCHIO_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                     "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]


def run(command: Sequence[str | Path], **kwargs) -> subprocess.CompletedProcess:
    """Run `command`, raising RuntimeError with the end of its stderr if it fails."""
    command = [str(part) for part in command]
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result


def pinocchio_prefix() -> Path:
    """Pinocchio's install prefix, imported only when Pinocchio's side is built (--skip-pinocchio
    needs no Pinocchio)."""
    from gen.bench_models import PREFIX

    return PREFIX


def build_directory(option: str | None) -> Path:
    """Where the benchmarks cache Pinocchio's compiled side: --build-dir, or bench/ of the
    per-user cache (gen.cache); created if missing."""
    path = Path(option) if option else cache_dir("bench")
    path.mkdir(parents=True, exist_ok=True)
    return path


def cached_build(stem: str, source: Path, flags: Sequence[str], build_dir: Path, versions: Sequence[str],
                 link: Sequence[str] = ()) -> Path:
    """`c++ FLAGS -c SOURCE` (an object), or with `link` an executable, built once into build_dir
    as STEM-HASH[.o], HASH of the source, the flags, the compiler and `versions` (of the libraries
    it is built against); written under a temporary name and renamed into place."""
    compiler = run(["c++", "--version"]).stdout
    key = hashlib.sha256("\0".join([source.read_text(), *flags, *link, compiler, *versions]).encode())
    target = build_dir / f"{stem}-{key.hexdigest()[:16]}{'' if link else '.o'}"
    if not target.exists():
        print(f"compiling {source.name} (cached afterwards as {target.name}; takes minutes)...", flush=True)
        started = time.perf_counter()
        handle, partial = tempfile.mkstemp(prefix=f".{target.name}.", dir=build_dir)
        os.close(handle)
        try:
            run(["c++", *flags, *([] if link else ["-c"]), source, "-o", partial, *link])
            os.replace(partial, target)
        finally:
            if os.path.exists(partial):
                os.remove(partial)
        print(f"  done in {time.perf_counter() - started:.0f} s", flush=True)
    return target


def pinocchio_flags(optimisation: Sequence[str]) -> list[str]:
    """The flags of a header-only C++ build against Pinocchio (and its Eigen)."""
    prefix = pinocchio_prefix()
    return ["-std=c++17", *optimisation, *PINOCCHIO_DEFINES, "-Wno-deprecated-declarations",
            f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}"]
