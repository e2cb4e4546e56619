"""Progress lines for long work: shown on a terminal, silent elsewhere (tests, CI logs)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Prints ``[label] message (elapsed)`` lines to a stream when it is a terminal.

    Args:
        enabled: Force on/off; by default on when the stream is a TTY.
        stream: Where to write (stderr by default).
    """

    def __init__(self, enabled: bool | None = None, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._start = time.perf_counter()

    def __call__(self, label: str, message: str) -> None:
        """Report one step of work."""
        if self.enabled:
            elapsed = time.perf_counter() - self._start
            print(f"[{label}] {message} ({elapsed:.1f} s)", file=self.stream, flush=True)


QUIET = Progress(enabled=False)
