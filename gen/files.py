"""The files a user hands the pipeline, read safely, and the files it writes, written atomically.

Reading (`read_bytes`, `read_text`): only a regular file of at most `limit` bytes whose path is
valid UTF-8 (written files record their inputs' names). The file is opened non-blocking and
checked with fstat before a byte is read, so a FIFO, a device (/dev/zero), a directory or a
socket is refused without waiting on it; a symbolic-link loop, a missing file or a permission
problem is the operating system's own one-line reason. A file that grows past the limit while
it is read is refused too (at most limit + 1 bytes are read). Every refusal raises
UnreadableFile, whose `reason` is one line; callers prefix it with their `FILE: FIELD:`.

Writing (`write_atomically`): the text goes to a temporary sibling in the target's folder,
which is fsynced and renamed over the target, then the folder is fsynced: a reader sees the old
file or the whole new one, never a part. Folders of several files are replaced atomically by
gen.emit.folder.replace_folder.

This module is the generator's (robot files) and the runtime's (experiment, sweep, log,
excitation and reference files); it imports nothing of either.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

FILE_MODE = 0o644  # what a text editor's file gets (mkstemp's own is 0o600)
KIBIBYTE, MEBIBYTE = 1 << 10, 1 << 20
SHOWN_CHARACTERS = 40  # an echoed value (a name, a string, a list) is cut to this length


class UnreadableFile(ValueError):
    """A path that is not a readable regular file within the size limit; `reason` is one line."""

    def __init__(self, reason: str):
        self.reason = one_line(reason)
        super().__init__(self.reason)


def one_line(text: str) -> str:
    """`text` with every non-printable character (newlines, a file name's undecodable bytes)
    escaped, so that a message is always one line."""
    return "".join(char if char.isprintable() else repr(char)[1:-1] for char in text)


def shown(value: object) -> str:
    """A value as echoed in a message: its repr, cut to SHOWN_CHARACTERS characters."""
    text = repr(value)
    return text if len(text) <= SHOWN_CHARACTERS else text[:SHOWN_CHARACTERS] + "..."


def check_utf8_path(path: str | Path) -> None:
    """UnreadableFile unless `path` is valid UTF-8 (a name of undecodable bytes cannot be
    recorded in a written file or printed)."""
    try:
        os.fspath(path).encode("utf-8")
    except UnicodeEncodeError:
        raise UnreadableFile("the path is not valid UTF-8") from None


def size_text(count: int) -> str:
    """A byte count for messages: 16 MiB, 512 KiB, 100 bytes."""
    for unit, size in (("MiB", MEBIBYTE), ("KiB", KIBIBYTE)):
        if count >= size and count % size == 0:
            return f"{count // size} {unit}"
    return f"{count:,} bytes"


def read_bytes(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file at `path`, at most `limit` of them (module docstring)."""
    check_utf8_path(path)
    if "\0" in os.fspath(path):
        raise UnreadableFile("the path contains a NUL character")
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as error:
        raise UnreadableFile(error.strerror or str(error)) from None
    try:
        status = os.fstat(descriptor)
        if not stat.S_ISREG(status.st_mode):
            raise UnreadableFile(f"not a regular file ({file_kind(status.st_mode)})")
        if status.st_size > limit:
            raise UnreadableFile(f"larger than {_limit_text(limit)}: {status.st_size:,} bytes")
        with open(descriptor, "rb", closefd=False) as file:
            data = file.read(limit + 1)
    except OSError as error:
        raise UnreadableFile(error.strerror or str(error)) from None
    finally:
        os.close(descriptor)
    if len(data) > limit:
        raise UnreadableFile(f"larger than {_limit_text(limit)} (it grew while it was read)")
    return data


def _limit_text(limit: int) -> str:
    """E.g. "1048576 bytes (1 MiB)", "100 bytes"."""
    readable = size_text(limit)
    return f"{limit} bytes" + (f" ({readable})" if readable != f"{limit:,} bytes" else "")


def read_text(path: str | Path, limit: int) -> str:
    """The UTF-8 text of the regular file at `path` (`read_bytes`); a byte-order mark is dropped."""
    try:
        return read_bytes(path, limit).decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as error:
        raise UnreadableFile(f"not UTF-8 text ({error})") from None


def file_kind(mode: int) -> str:
    """What a non-regular file is, for messages: a directory, a FIFO, a character device, ..."""
    kinds = {stat.S_ISDIR: "a directory", stat.S_ISFIFO: "a FIFO", stat.S_ISCHR: "a character device",
             stat.S_ISBLK: "a block device", stat.S_ISSOCK: "a socket"}
    return next((kind for test, kind in kinds.items() if test(mode)), "not a plain file")


def write_atomically(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` through a temporary sibling, fsynced and renamed over
    `path` (module docstring). The folder must exist, and `path` is a regular file, a symbolic
    link (replaced, not followed) or new: a device, FIFO or folder there is refused, never
    replaced. OSError names what failed."""
    path = Path(path)
    if os.path.lexists(path):
        mode = os.lstat(path).st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise FileExistsError(errno.EEXIST, f"exists and is {file_kind(mode)}, not a file to replace", str(path))
    folder = path.parent if str(path.parent) else Path(".")
    handle, partial = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(data.encode("utf-8") if isinstance(data, str) else data)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(partial, FILE_MODE)
        os.replace(partial, path)
    finally:
        if os.path.lexists(partial):
            os.remove(partial)
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def atomic_writer(path: str | Path) -> Iterator[io.StringIO]:
    """A text stream whose content is written to `path` atomically when the block ends without an
    exception (nothing is written otherwise): `with atomic_writer(path) as stream: ...`."""
    stream = io.StringIO()
    yield stream
    write_atomically(path, stream.getvalue())
