"""A tiny progress bar for long runs, drawn on stderr.

    with Progress(total=60_000, label="case 1, RC") as progress:
        for k in range(60_000):
            ...
            progress.advance()

Nothing is drawn for the first second (short runs stay silent); after that the bar is redrawn
at most every 0.2 s and is finished with a newline. On a terminal the bar redraws in place;
elsewhere (logs, CI) each redraw is a new line, at most one per 5 % of the work.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

_WIDTH = 30
_QUIET_SECONDS = 1.0
_REDRAW_SECONDS = 0.2


class Progress:
    """Progress of `total` units of work, labelled `label`; `advance(n)` after each n units."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None) -> None:
        if total < 1:
            raise ValueError(f"Progress: total must be at least 1, got {total!r}")
        self.total = total
        self.label = label
        self.done = 0
        self._stream = stream if stream is not None else sys.stderr
        self._interactive = self._stream.isatty()
        self._start = time.monotonic()
        self._last_draw = -float("inf")
        self._last_fraction = -1.0
        self._drawn = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.finish()

    def advance(self, units: int = 1) -> None:
        """Count `units` more units done; redraw if it is time to."""
        self.done = min(self.total, self.done + units)
        now = time.monotonic()
        if now - self._start < _QUIET_SECONDS or now - self._last_draw < _REDRAW_SECONDS:
            return
        fraction = self.done / self.total
        if not self._interactive and fraction - self._last_fraction < 0.05:
            return
        self._draw(fraction, now)

    def finish(self) -> None:
        """Draw the final state (if anything was drawn) and end the line."""
        if self._drawn:
            if self.done / self.total != self._last_fraction:
                self._draw(self.done / self.total, time.monotonic())
            if self._interactive:
                self._stream.write("\n")
            self._stream.flush()

    def _draw(self, fraction: float, now: float) -> None:
        filled = int(round(fraction * _WIDTH))
        bar = "#" * filled + "." * (_WIDTH - filled)
        line = f"{self.label} [{bar}] {100.0 * fraction:5.1f}% {now - self._start:6.1f} s"
        self._stream.write(("\r" + line) if self._interactive else (line + "\n"))
        self._stream.flush()
        self._last_draw = now
        self._last_fraction = fraction
        self._drawn = True
