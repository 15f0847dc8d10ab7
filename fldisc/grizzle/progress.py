"""Progress reports of the long steps of Grizzle's test.

``progress`` is None (silent), True (a one-line bar on standard error, redrawn in place), or a
callable ``progress(done, total, message)``: ``done`` counts the steps of the recursion finished
so far, ``total`` is the most there can be (n + 1), ``message`` says what is being computed.
A callback may raise to stop the test (KeyboardInterrupt and every other exception propagate;
nothing in the test catches them).
"""

from __future__ import annotations

import sys
import time

from ..errors import InvalidInputError


class Reporter:
    """Calls the user's callback (or draws the bar) with the elapsed time in the message."""

    def __init__(self, progress, total: int, label: str):
        if progress is not None and progress is not True and not callable(progress):
            raise InvalidInputError(f"grizzle_test: progress must be None, True or a callable "
                                    f"(done, total, message), got {progress!r}")
        self.progress, self.total, self.label = progress, total, label
        self.start = time.perf_counter()

    def __call__(self, done: int, message: str) -> None:
        if self.progress is None:
            return
        if self.progress is True:
            width = 20
            filled = int(width * done / max(self.total, 1))
            elapsed = time.perf_counter() - self.start
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} "
                             f"{elapsed:6.1f} s  {message[:60]:<60}")
            sys.stderr.flush()
            return
        self.progress(done, self.total, message)

    def close(self) -> None:
        if self.progress is True:
            sys.stderr.write("\n")
            sys.stderr.flush()
