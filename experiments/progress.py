"""Progress and logging for the study's command lines: log lines stamped with the elapsed wall time, and
a task progress callback that a terminal shows as a bar under the log lines.

The computing code reports through :mod:`logging` (logger ``experiments``) and through the ``progress``
callback of :func:`experiments.common.run_tasks`; only the CLI decides how that looks
(:func:`setup_logging`, :class:`TaskBar`).
"""

from __future__ import annotations

import logging
import os
import sys
import time

__all__ = ["setup_logging", "TaskBar", "LOGGER"]

LOGGER = "experiments"
_START = time.time()  # log stamps count from the program's start (this module loads with the CLI)


class _ElapsedFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"[{record.created - _START:7.1f}s] {record.getMessage()}"


class _BarHandler(logging.StreamHandler):
    """A stream handler that clears the progress bar before a log line and redraws it after."""

    bar: "TaskBar | None" = None
    follow_stdout = False  # write to whatever sys.stdout is now (pytest swaps it per test)

    def emit(self, record: logging.LogRecord) -> None:
        if self.follow_stdout:
            self.stream = sys.stdout
        bar = self.bar
        own = bar is not None and bar.pid == os.getpid()  # a forked worker inherits the bar but cannot draw it
        if bar is not None and bar.enabled and (bar.drawn or not own):
            self.stream.write("\r\033[K")  # the bar's line (the parent's, for a worker) is cleared first
        super().emit(record)
        if own:
            bar.draw()

    def flush(self) -> None:
        # following sys.stdout, the handler may still hold a stream closed since (a swapped-out stdout)
        if not getattr(self.stream, "closed", False):
            super().flush()


_handler: _BarHandler | None = None


def setup_logging(level: int = logging.INFO, stream=None) -> logging.Logger:
    """Log ``experiments`` (and the engine's warnings) to ``stream`` (stdout) with elapsed-time stamps; a
    second call only changes the level."""
    global _handler
    log = logging.getLogger(LOGGER)
    if _handler is None:
        _handler = _BarHandler(stream or sys.stdout)
        _handler.follow_stdout = stream is None
        _handler.setFormatter(_ElapsedFormatter())
        for name in (LOGGER, "shuttle", "mubounds"):
            logging.getLogger(name).addHandler(_handler)
        logging.getLogger("mubounds").setLevel(logging.WARNING)  # the engine's warnings, not its steps
    log.setLevel(level)
    return log


class TaskBar:
    """``progress(done, total, label)`` for :func:`~experiments.common.run_tasks`: a one-line bar with the
    tasks done, the last one finished and the elapsed and estimated remaining time. Drawn only when the
    stream is a terminal; in a log file the per-task lines say the same."""

    def __init__(self, stream=None, width: int = 28):
        self.stream = stream or sys.stdout
        self.width = width
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.drawn = False
        self.state = (0, 0, "")
        self.t0 = time.perf_counter()
        self.pid = os.getpid()
        if _handler is not None:
            _handler.bar = self

    def __call__(self, done: int, total: int, label: str = "") -> None:
        self.state = (done, total, label)
        if self.enabled:
            self.stream.write("\r\033[K")
            self.draw()

    def draw(self) -> None:
        done, total, label = self.state
        if not self.enabled or total <= 0:
            return
        k = int(self.width * done / total)
        el = time.perf_counter() - self.t0
        eta = f", ~{el / done * (total - done):.0f}s left" if 0 < done < total else ""
        self.stream.write(f"[{'#' * k}{'.' * (self.width - k)}] {done}/{total} tasks, {el:.0f}s{eta}  {label}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line (and stop redrawing it under log lines)."""
        if self.enabled and self.drawn:
            self.stream.write("\n")
            self.stream.flush()
        self.drawn = False
        if _handler is not None and _handler.bar is self:
            _handler.bar = None
