"""The CLI's progress: the task bar draws on a terminal only, log lines clear and redraw it."""

from __future__ import annotations

import contextlib
import io
import logging

from experiments import progress
from experiments.common import log


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_bar_on_a_terminal_and_silent_in_a_file():
    tty = _Tty()
    bar = progress.TaskBar(tty, width=10)
    bar(3, 4, "rp/original/k_mu")
    assert "[#######...] 3/4 tasks" in tty.getvalue() and "rp/original/k_mu" in tty.getvalue()
    assert "left" in tty.getvalue()  # an estimate while tasks remain
    bar(4, 4, "np/original/k_h")
    bar.close()
    assert tty.getvalue().endswith("\n") and "[##########] 4/4" in tty.getvalue()
    plain = io.StringIO()
    fbar = progress.TaskBar(plain)
    fbar(1, 2, "x")
    fbar.close()
    assert plain.getvalue() == ""


@contextlib.contextmanager
def _logging_to(tty):
    """The CLI's log handler writing to ``tty`` for the duration."""
    progress.setup_logging(logging.INFO)
    handler = progress._handler
    old, follow = handler.stream, handler.follow_stdout
    handler.setStream(tty)
    handler.follow_stdout = False
    try:
        yield handler
    finally:
        handler.setStream(old)
        handler.follow_stdout = follow


def test_log_lines_carry_the_elapsed_time_and_clear_the_bar():
    tty = _Tty()
    with _logging_to(tty) as handler:
        bar = progress.TaskBar(tty, width=4)
        bar(1, 2, "a")
        log("a line")
        text = tty.getvalue()
        # the bar is cleared before the line and drawn again after it
        assert "\r\033[K[" in text and "s] a line\n[##..] 1/2" in text
        bar.close()
        assert handler.bar is None


def test_a_forked_worker_clears_the_bar_line_and_does_not_redraw_it():
    tty = _Tty()
    with _logging_to(tty):
        bar = progress.TaskBar(tty, width=4)
        bar(1, 2, "a")
        bar.pid = -1  # as seen from a forked worker: not the bar's process
        before = tty.getvalue()
        log("from a worker")
        after = tty.getvalue()[len(before):]
        assert after.startswith("\r\033[K[") and after.endswith("s] from a worker\n")  # cleared, not redrawn
        bar.close()
