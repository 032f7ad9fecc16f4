"""The sweep's progress bar on stderr: points done of all, skipped, failed, elapsed, remaining.

On a terminal the bar redraws one line; otherwise (CI logs) it prints one line per point.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

_WIDTH = 24


def _clock(seconds: float) -> str:
    minutes, s = divmod(round(seconds), 60)
    return f"{minutes}:{s:02d}"


class Progress:
    """Counts finished points and draws the bar (silent when ``enabled`` is False)."""

    def __init__(
        self, total: int, skipped: int, *, enabled: bool = True, stream: TextIO | None = None
    ) -> None:
        self.total, self.skipped = total, skipped
        self.done, self.failed = skipped, 0
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._tty = self.stream.isatty()
        self._start = time.perf_counter()
        self._ran = 0
        if enabled and skipped:
            self._draw(f"{skipped} points already done (resume)")

    def advance(self, label: str, *, failed: bool = False) -> None:
        """One more point finished (``label`` names it)."""
        self.done += 1
        self._ran += 1
        self.failed += failed
        if self.enabled:
            self._draw(label)

    def _draw(self, label: str) -> None:
        filled = round(_WIDTH * self.done / self.total) if self.total else _WIDTH
        elapsed = time.perf_counter() - self._start
        left = self.total - self.done
        eta = f" eta {_clock(elapsed / self._ran * left)}" if self._ran and left else ""
        failed = f" {self.failed} not passed" if self.failed else ""
        line = (
            f"sweep [{'#' * filled}{'.' * (_WIDTH - filled)}] {self.done}/{self.total} points"
            f"{failed} elapsed {_clock(elapsed)}{eta}  {label}"
        )
        if self._tty:
            self.stream.write(f"\r\x1b[K{line}")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
