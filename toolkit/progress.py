"""One progress display for every long command: a rich bar in a terminal, plain periodic lines otherwise.

A log file or a pipe gets one line per ``PLAIN_EVERY_S`` seconds at most (and one when a task completes):
``generating pointnav-safenav: 3/10 (30 %), 0.21/min, elapsed 14:05, eta 33:20`` -- what a rich bar
shows, without the cursor control that turns a log into noise.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

PLAIN_EVERY_S = 30.0


def progress():
    """A rich :class:`Progress` in a terminal, a :class:`PlainProgress` when stderr is not one."""
    if not sys.stderr.isatty():
        return PlainProgress()
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        transient=False,
    )


def _clock(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


@dataclass
class _Task:
    description: str
    total: float | None
    completed: float = 0.0
    start: float = field(default_factory=time.monotonic)
    start_completed: float = 0.0
    printed: float = 0.0


class PlainProgress:
    """The part of rich's Progress API the commands use (``add_task``, ``advance``, ``update``), as lines."""

    def __init__(self, stream=None, every_s: float = PLAIN_EVERY_S):
        self.stream, self.every_s = stream, every_s
        self.tasks: dict[int, _Task] = {}

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc) -> None:
        for task in self.tasks.values():
            if task.total is None or task.completed < task.total:
                self._print(task)

    def add_task(self, description: str, total: float | None = None, completed: float = 0.0, **_) -> int:
        tid = len(self.tasks)
        self.tasks[tid] = _Task(description, total, completed, start_completed=completed)
        self._print(self.tasks[tid])
        return tid

    def advance(self, task_id: int, advance: float = 1.0) -> None:
        self.update(task_id, completed=self.tasks[task_id].completed + advance)

    def update(
        self,
        task_id: int,
        completed: float | None = None,
        description: str | None = None,
        advance: float | None = None,
        **_,
    ) -> None:
        task = self.tasks[task_id]
        if completed is not None:
            task.completed = completed
        if advance is not None:  # rich's update takes both, as the recorder uses it
            task.completed += advance
        if description is not None:
            task.description = description
        done = task.total is not None and task.completed >= task.total
        if done or time.monotonic() - task.printed >= self.every_s:
            self._print(task)

    def line(self, task: _Task) -> str:
        """What one progress line says."""
        elapsed = time.monotonic() - task.start
        text = f"{task.description}: {task.completed:g}"
        if task.total:
            text += f"/{task.total:g} ({100 * task.completed / task.total:.0f} %)"
        rate = (task.completed - task.start_completed) / elapsed if elapsed > 0 else 0.0
        if rate > 0:
            text += f", {rate * 60:.2f}/min" if rate < 1 else f", {rate:.2f}/s"
        text += f", elapsed {_clock(elapsed)}"
        if rate > 0 and task.total:
            text += f", eta {_clock(max(task.total - task.completed, 0) / rate)}"
        return text

    def _print(self, task: _Task) -> None:
        task.printed = time.monotonic()
        print(self.line(task), file=self.stream or sys.stderr, flush=True)
