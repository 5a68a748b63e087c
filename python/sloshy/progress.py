"""One progress display for `sloshy run`, `sloshy sweep` and `sloshy tradeoff`.

On a terminal it is a rich progress bar (rich comes with meshio); elsewhere (a log file, a CI
job) plain lines, one per tenth of the work and one at the end. The estimate of the time left
counts only the work done by this process: a run resumed at 90 % does not pretend that the
first 90 % took no time (the rate is this run's progress over this run's wall time).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Progress of `total` units of work (simulated time, runs) starting at `done`.

    `update(completed, text)` reports the amount completed so far and a line of detail;
    `close()` ends the display (with a last line)."""

    def __init__(
        self, total: float, done: float = 0.0, *, label: str = "", file: TextIO | None = None
    ):
        self.total = float(total)
        self.start_done = float(done)
        self.completed = float(done)
        self.label = label
        self.file = file if file is not None else sys.stderr
        self.start = time.perf_counter()
        self.text = ""
        self._tenth = int(10 * self.fraction())
        self._printed: float | None = None  # the amount the last plain line showed
        self._bar = None
        if _is_terminal(self.file):
            from rich.console import Console
            from rich.progress import BarColumn, TextColumn
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(
                TextColumn("{task.description}"),
                BarColumn(bar_width=24),
                TextColumn("{task.fields[text]}"),
                console=Console(file=self.file),
                transient=False,
            )
            self._task = self._bar.add_task(label, total=self.total or 1.0, text="")
            self._bar.update(self._task, completed=self.completed)
            self._bar.start()

    def fraction(self) -> float:
        """The share of the work done, 0 to 1 (1 for no work)."""
        return min(1.0, self.completed / self.total) if self.total > 0 else 1.0

    def eta(self) -> float:
        """Seconds left at this process's rate; NaN before any progress."""
        wall = time.perf_counter() - self.start
        gained = self.completed - self.start_done
        if gained <= 0 or wall <= 0:
            return float("nan")
        return max(0.0, (self.total - self.completed) * wall / gained)

    def line(self) -> str:
        """The plain-text progress line."""
        eta = self.eta()
        left = f"ETA {eta:.0f} s" if eta == eta else "ETA ?"
        bar = "#" * int(24 * self.fraction())
        return f"{self.label}[{bar:24s}] {self.text}  {left}".strip()

    def update(self, completed: float, text: str = "") -> None:
        """Reports `completed` units done, with a line of detail."""
        self.completed = float(completed)
        self.text = text
        if self._bar is not None:
            eta = self.eta()
            left = f"ETA {eta:.0f} s" if eta == eta else "ETA ?"
            self._bar.update(self._task, completed=self.completed, text=f"{text}  {left}")
            return
        tenth = int(10 * self.fraction())
        if tenth != self._tenth:
            self._tenth = tenth
            self._printed = self.completed
            print(self.line(), file=self.file, flush=True)

    def close(self) -> None:
        """Ends the display; the plain form prints the last state unless it just did."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        elif self._printed != self.completed:
            self._printed = self.completed
            print(self.line(), file=self.file, flush=True)


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
