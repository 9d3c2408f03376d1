"""The measurement log of an identification run: reading and validating its CSV file.

The format (written by `python -m wamrc collect` through `write_log`, read by `python -m wamrc
identify` through `read_log`; the one writer and the one reader):

    # comment lines start with '#': provenance (free text, ignored)
    t,q1,...,qN,tau1,...,tauN[,qd1,...,qdN]
    0.0,0.1,...
    ...

- comma-separated; blank lines and lines starting with '#' are ignored anywhere;
- one header row naming every column exactly once: t, q1..qN, tau1..tauN and optionally
  qd1..qdN (all N of them or none), in any order; no other column;
- t [s]: strictly increasing and uniformly sampled: every interval within SAMPLING_TOLERANCE
  (1 %) of the mean interval (timestamps printed to 1 us at 1 kHz pass);
- q [rad] (m for a prismatic joint), qd [rad/s] (m/s): the joint positions and, if measured,
  velocities;
- tau [N m] (N): the measured joint torque, i.e. everything the drive delivers at the joint,
  including what the reflected rotor inertia and the friction take (gen.drives);
- every value a finite number; written as Python's repr (the shortest text that reads back as the
  same double).

A file that breaks a rule raises LogError, one line `FILE: FIELD: REASON` naming the column or
the line. The file must be a regular file of at most MAX_FILE_BYTES with a UTF-8 path (gen.files:
a FIFO, a device or a directory is refused without blocking) naming at most MAX_JOINTS joints.
"""

from __future__ import annotations

import hashlib
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from gen.files import MEBIBYTE, UnreadableFile, read_bytes, shown, write_atomically

SAMPLING_TOLERANCE = 0.01  # relative deviation of an interval from the mean interval
MAX_FILE_BYTES = 256 * MEBIBYTE
"""A log is at most 256 MiB (60 s of the WAM at 1 kHz is 30 MiB)."""
MAX_JOINTS = 256
COLUMN = re.compile(r"(q|qd|tau)([1-9][0-9]*)\Z")


class LogError(ValueError):
    """A measurement log that cannot be used; the message is one line: `file: field: reason`."""

    def __init__(self, path: Path | str, field: str, reason: str):
        self.path, self.field, self.reason = str(path), field, reason
        super().__init__(f"{path}: {field}: {reason}")


@dataclass(frozen=True)
class Log:
    """A validated log: `t` (K,), `q` and `tau` (K, N), `qd` (K, N) or None; the file's SHA-256."""

    path: Path
    sha256: str
    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None

    @property
    def ndof(self) -> int:
        """N, the number of joints."""
        return self.q.shape[1]

    @property
    def samples(self) -> int:
        """K, the number of samples."""
        return self.t.shape[0]

    @property
    def interval(self) -> float:
        """The sampling interval [s] (the mean interval)."""
        return float((self.t[-1] - self.t[0]) / (self.samples - 1))


def read_log(path: str | Path) -> Log:
    """Read and validate the log at `path` (module docstring); raise LogError."""
    path = Path(path)
    try:
        raw = read_bytes(path, MAX_FILE_BYTES)
        text = raw.decode("utf-8")
    except UnreadableFile as error:
        raise LogError(path, "file", error.reason) from None
    except UnicodeDecodeError as error:
        raise LogError(path, "file", f"not UTF-8 text ({error})") from None
    lines = [(number, line) for number, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise LogError(path, "header", "missing: no header row t,q1,...,qN,tau1,...,tauN")
    header_line, header = lines[0]
    names = [name.strip() for name in header.split(",")]
    order = _columns(path, names)
    values = _numbers(path, lines[1:], len(names))
    columns = {name: values[:, k] for k, name in enumerate(names)}
    n = len(order["q"])
    t = columns["t"]
    with np.errstate(all="ignore"):  # times near the float range: named by _check_time, not warned about
        _check_time(path, t, [number for number, _ in lines[1:]])
    stacked = {kind: np.column_stack([columns[f"{kind}{j + 1}"] for j in range(n)]) if order[kind] else None
               for kind in ("q", "qd", "tau")}
    return Log(path, hashlib.sha256(raw).hexdigest(), t, stacked["q"], stacked["tau"], stacked["qd"])


def _columns(path: Path, names: list[str]) -> dict[str, list[int]]:
    """The joint numbers of each kind of column, checked: t once, q1..qN and tau1..tauN, qd1..qdN
    or no qd, nothing else; N at most MAX_JOINTS (a header naming q999999999 is refused, not
    allocated)."""
    seen: set[str] = set()
    joints: dict[str, list[int]] = {"q": [], "qd": [], "tau": []}
    for name in names:
        if name in seen:
            raise LogError(path, "header", f"column {shown(name)} appears twice")
        seen.add(name)
        match = COLUMN.match(name)
        if name != "t" and not match:
            raise LogError(path, "header", f"unknown column {shown(name)} (expected t, q1..qN, tau1..tauN, qd1..qdN)")
        if match:
            if len(match.group(2)) > 3 or int(match.group(2)) > MAX_JOINTS:
                raise LogError(path, "header", f"column {shown(name)}: at most {MAX_JOINTS} joints")
            joints[match.group(1)].append(int(match.group(2)))
    if "t" not in seen:
        raise LogError(path, "header", "missing column 't'")
    n = max((max(numbers) for numbers in joints.values() if numbers), default=0)
    if n == 0:
        raise LogError(path, "header", "missing columns q1..qN and tau1..tauN")
    for kind in ("q", "tau", "qd"):
        missing = sorted(set(range(1, n + 1)) - set(joints[kind]))
        if missing and (kind != "qd" or joints["qd"]):
            raise LogError(path, "header", f"missing column {kind}{missing[0]} (the file has joints up to {n})")
    return joints


def _numbers(path: Path, lines: list[tuple[int, str]], width: int) -> np.ndarray:
    """The data rows as a (K, width) array; a row that is not `width` finite numbers is named."""
    body = "\n".join(line for _, line in lines)
    try:
        values = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2, dtype=float) if lines else np.zeros((0, width))
    except ValueError:
        values = None
    if values is None or values.shape[1] != width:
        for number, line in lines:
            cells = line.split(",")
            if len(cells) != width:
                raise LogError(path, f"line {number}", f"{len(cells)} values, but the header has {width} columns")
            for cell in cells:
                try:
                    float(cell)
                except ValueError:
                    raise LogError(path, f"line {number}", f"{shown(cell.strip())} is not a number") from None
        raise LogError(path, "file", "the data rows cannot be read as numbers")
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        row, _ = bad[0]
        raise LogError(path, f"line {lines[row][0]}", f"not finite ({lines[row][1].strip()[:60]!r})")
    return values


def _check_time(path: Path, t: np.ndarray, line_numbers: list[int]) -> None:
    if t.size < 2:
        raise LogError(path, "t", f"{t.size} sample(s): a log needs many")
    steps = np.diff(t)
    if not np.all(steps > 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        raise LogError(path, f"line {line_numbers[k + 1]}", f"t = {t[k + 1]!r} does not increase "
                                                            f"(previous t = {t[k]!r}): time must be strictly increasing")
    mean = (t[-1] - t[0]) / (t.size - 1)
    deviation = np.abs(steps - mean)
    if not deviation.max() <= SAMPLING_TOLERANCE * mean or not math.isfinite(mean):
        k = int(np.argmax(deviation))
        raise LogError(path, f"line {line_numbers[k + 1]}",
                       f"interval {steps[k]:.6g} s differs from the mean interval {mean:.6g} s by more than "
                       f"{SAMPLING_TOLERANCE:.0%}: the samples must be uniform")


def write_log(path: str | Path, t: np.ndarray, q: np.ndarray, tau: np.ndarray, qd: np.ndarray | None = None,
              comments: Sequence[str] = ()) -> Path:
    """Write the log's CSV file (log_text) at `path`, its folder created, atomically (a temporary
    file renamed over it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, log_text(t, q, tau, qd, comments))
    return path


def log_text(t: np.ndarray, q: np.ndarray, tau: np.ndarray, qd: np.ndarray | None = None,
             comments: Sequence[str] = ()) -> str:
    """The CSV text of a log (module docstring), every number in repr (exact round trip)."""
    n = q.shape[1]
    names = ["t", *(f"q{j + 1}" for j in range(n)), *(f"tau{j + 1}" for j in range(n))]
    columns = [t[:, None], q, tau]
    if qd is not None:
        names += [f"qd{j + 1}" for j in range(n)]
        columns.append(qd)
    values = np.hstack(columns)
    rows = (",".join(map(repr, row)) for row in values.tolist())
    return "".join(f"# {line}\n" for line in comments) + ",".join(names) + "\n" + "\n".join(rows) + "\n"
