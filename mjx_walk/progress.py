"""What the user sees while waiting: named stages with elapsed time, and the rollout's progress
bar with an estimate that starts after compilation. Drawn with ``rich`` on a terminal; on a pipe
or file, plain lines (one per stage, and the rollout at every tenth of its length).
"""

from __future__ import annotations

import contextlib
import sys
import time


class Reporter:
    """Progress on ``stream`` (default ``sys.stderr``); ``quiet`` prints nothing."""

    def __init__(self, stream=None, quiet: bool = False):
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        try:
            self.live = (not quiet) and self.stream.isatty()
        except (AttributeError, ValueError):
            self.live = False
        self._console = None

    @property
    def console(self):
        if self._console is None:
            from rich.console import Console

            self._console = Console(file=self.stream, highlight=False)
        return self._console

    def line(self, text: str) -> None:
        """One line of status (not data: data goes to stdout)."""
        if not self.quiet:
            print(text, file=self.stream, flush=True)

    @contextlib.contextmanager
    def stage(self, text: str):
        """A stage of known name and unknown length: spinner and elapsed time while it runs, one
        line with its duration when it ends."""
        t0 = time.perf_counter()
        if self.quiet:
            yield
            return
        if self.live:
            from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

            with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                          console=self.console, transient=True) as prog:
                prog.add_task(text, total=None)
                yield
        else:
            self.line(f"{text} ...")
            yield
        self.line(f"  done in {time.perf_counter() - t0:.1f} s: {text}")

    def rollout(self, label: str = "simulating") -> "Rollout":
        """A callback ``(sim_t, total_s, wall_s)`` drawing the rollout's bar (see Engine.run)."""
        return Rollout(self, label)

    def bar(self, label: str, total: float, unit: str) -> "Bar":
        """A bar of ``total`` ``unit`` (drawn from its first update, so it excludes what came before)."""
        return Bar(self, label, total, unit)


class Bar:
    """A progress bar: done of total, a free text field, elapsed and time left. Off a terminal,
    a line at every tenth of the total and for every :meth:`log`."""

    def __init__(self, rep: Reporter, label: str, total: float, unit: str):
        self.rep, self.label, self.total, self.unit = rep, label, total, unit
        self._prog = self._task = None
        self._next_tenth = 1
        self._t0 = None
        self._closed = False

    def _fmt(self, x: float) -> str:
        return f"{x:.1f}" if self.unit == "s" else f"{x:.0f}"

    def update(self, done: float, info: str = "") -> None:
        """Set the amount done (and the free text)."""
        if self.rep.quiet or self._closed:
            return
        if self._t0 is None:
            self._t0 = time.perf_counter()
        if self.rep.live:
            if self._prog is None:
                from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                           TimeRemainingColumn)

                self._prog = Progress(
                    TextColumn(self.label), BarColumn(),
                    TextColumn(f"{{task.fields[done]}}/{self._fmt(self.total)} {self.unit}"),
                    TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TextColumn("left"),
                    TimeRemainingColumn(), console=self.rep.console, transient=False)
                self._prog.start()
                self._task = self._prog.add_task(self.label, total=self.total, done=self._fmt(0), info="")
            self._prog.update(self._task, completed=done, done=self._fmt(done), info=info)
        else:
            tenth = int(10 * done / self.total + 1e-9) if self.total > 0 else 10
            if tenth >= self._next_tenth:
                wall = time.perf_counter() - self._t0
                left = (self.total - done) * wall / max(done, 1e-9)
                self.rep.line(f"  {self.label}: {self._fmt(done)}/{self._fmt(self.total)} {self.unit}"
                              f"{', ' + info if info else ''}, {wall:.0f} s elapsed, ~{left:.0f} s left")
                self._next_tenth = tenth + 1

    def log(self, text: str) -> None:
        """A line that stays (above the bar on a terminal)."""
        if self.rep.quiet:
            return
        if self._prog is not None:
            self._prog.console.print(text, highlight=False, markup=False)
        else:
            self.rep.line(text)

    def close(self) -> None:
        """Stop drawing (idempotent)."""
        if self._prog is not None:
            self._prog.stop()
            self._prog = None
        self._closed = True


class Rollout:
    """The rollout bar: simulated seconds done of the total, rate, time left (after compilation).

    While it is open, a first Ctrl-C is held until the segment in flight has finished (then
    ``KeyboardInterrupt`` is raised from this callback, between segments, so that the engine can
    return the state so far); a second Ctrl-C interrupts at once.
    """

    def __init__(self, rep: Reporter, label: str):
        self.rep, self.label = rep, label
        self._bar = None
        self._pending = False
        self._old_handler = None

    def _on_sigint(self, signum, frame):
        if self._pending:
            raise KeyboardInterrupt
        self._pending = True

    def __call__(self, sim_t: float, total: float, wall: float) -> None:
        if self._bar is None:
            self._bar = self.rep.bar(self.label, total, "s")
            import signal
            import threading

            if threading.current_thread() is threading.main_thread():
                self._old_handler = signal.signal(signal.SIGINT, self._on_sigint)
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt
        self._bar.update(sim_t, f"{sim_t / wall:.2f} sim-s/s" if wall > 0 and sim_t > 0 else "")

    def close(self) -> None:
        """Stop drawing and give Ctrl-C back (idempotent)."""
        if self._bar is not None:
            self._bar.close()
        if self._old_handler is not None:
            import signal

            signal.signal(signal.SIGINT, self._old_handler)
            self._old_handler = None
