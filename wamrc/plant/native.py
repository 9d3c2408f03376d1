"""Build and load the plant's small C pieces (friction callback, stepping, closed loop) against
the headers shipped in the mujoco wheel, with wamrc.dynamics.compiled's cached, atomic build; the
cache key includes the MuJoCo version. Libraries go to plant/ of the per-user cache (gen.cache).
They reach MuJoCo through pointers into `MUJOCO`, the libmujoco the Python bindings loaded.

MuJoCo's warnings (a diverging plant's bad accelerations) are silenced here: the plant reads them
from its data's warning counters (d.warning, which the closed loop turns into DivergedError),
and MuJoCo's default handler would print them and append them to MUJOCO_LOG.TXT in the working
directory, a file written outside any command's --out."""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

import mujoco

from gen.cache import cache_dir
from wamrc.dynamics.compiled import build_library

HEADERS = Path(mujoco.__file__).parent / "include"
MUJOCO = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
MJ_STEP = ctypes.cast(MUJOCO.mj_step, ctypes.c_void_p)
MJCB_TIME = ctypes.addressof(ctypes.c_void_p.in_dll(MUJOCO, "mjcb_time"))
"""The address of MuJoCo's global profiler-timer callback."""
_QUIET = ctypes.CFUNCTYPE(None, ctypes.c_char_p)(lambda message: None)  # kept alive: MuJoCo calls it
ctypes.c_void_p.in_dll(MUJOCO, "mju_user_warning").value = ctypes.cast(_QUIET, ctypes.c_void_p).value


@cache
def load_library(source: Path, extra_flags: tuple[str, ...] = ()) -> ctypes.CDLL:
    """Compile `source` (once per content and flags) into a shared library and load it."""
    # the MuJoCo headers are not -pedantic clean: -isystem keeps their warnings out
    library = build_library(source, cache_dir("plant"), ("-O2", *extra_flags),
                            search=("-isystem", str(HEADERS)), inputs=(mujoco.__version__.encode(),))
    return ctypes.CDLL(str(library))
