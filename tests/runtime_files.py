"""Helpers of the runtime's hostile-input tests (test_runtime_inputs.py, test_fuzz_runtime_files.py):
special paths, a per-case deadline, in-process commands, and the files of a folder tree."""

from __future__ import annotations

import contextlib
import io
import os
import signal
from pathlib import Path

from wamrc.__main__ import main as wamrc_main

SPECIAL_PATHS = ("fifo", "directory", "dev_zero", "symlink_loop", "non_utf8_name")
REASONS = {"fifo": "not a regular file (a FIFO)", "directory": "not a regular file (a directory)",
           "dev_zero": "not a regular file (a character device)", "symlink_loop": "Too many levels of symbolic links",
           "non_utf8_name": "the path is not valid UTF-8"}
"""The one-line reason each special path is refused with (gen.files)."""


def special_path(kind: str, folder: Path) -> Path:
    """A path in `folder` of the kind `kind` (SPECIAL_PATHS); /dev/zero itself for dev_zero."""
    if kind == "dev_zero":
        return Path("/dev/zero")
    path = folder / f"{kind}.toml"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "symlink_loop":
        os.symlink(path.name, path)
    elif kind == "non_utf8_name":
        path = Path(os.fsdecode(os.fsencode(folder) + b"/bad\xff.toml"))
        path.write_text('name = "x"\n')
    return path


@contextlib.contextmanager
def deadline(seconds: float):
    """Raise TimeoutError in the block after `seconds` (SIGALRM interrupts a blocking open or read)."""
    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


FIRST_USE = "wamrc: no generated/"
"""The per-user cache's note when it generates a robot's code on first use (gen.cache): printed
once per machine by whichever test comes first, so run_command leaves it out of stderr."""


def run_command(*arguments: object) -> tuple[int, str, str]:
    """`python -m wamrc ARGUMENTS` in this process: (exit status, stdout, stderr without the
    cache's FIRST_USE note)."""
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            status = wamrc_main([os.fsdecode(argument) if isinstance(argument, bytes) else str(argument)
                                 for argument in arguments])
        except SystemExit as exit_:
            status = exit_.code
    errors = "".join(line for line in stderr.getvalue().splitlines(keepends=True) if not line.startswith(FIRST_USE))
    return status, stdout.getvalue(), errors


def tree(folder: Path) -> set[str]:
    """Every path under `folder`, relative, as strings (what a command wrote there)."""
    return {os.fsdecode(os.path.relpath(os.path.join(root, name), folder))
            for root, folders, files in os.walk(folder) for name in folders + files}
