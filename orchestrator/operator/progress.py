"""A progress bar over the trials of a fast (virtual-clock) dry run, on stderr.

It reads the orchestrator's state from its own thread, so it never slows the loop; it shows
nothing when stderr is not a terminal.
"""

from __future__ import annotations

import threading
from types import TracebackType
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn


class TrialProgress:
    """``with TrialProgress(orch): orch.run()`` draws trials done / total and sim time."""

    def __init__(self, orch: Any, refresh_s: float = 0.1) -> None:
        self.orch = orch
        self.refresh_s = refresh_s
        self.console = Console(stderr=True)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._progress: Progress | None = None

    def __enter__(self) -> TrialProgress:
        if not self.console.is_terminal:
            return self
        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("sim {task.fields[sim]}"), TimeElapsedColumn(),
            console=self.console, transient=False,
        )
        self._progress.start()
        task = self._progress.add_task("trials", total=len(self.orch.schedule), sim="0 s")
        self._thread = threading.Thread(target=self._run, args=(task,), daemon=True)
        self._thread.start()
        return self

    def _run(self, task: Any) -> None:
        while not self._stop.wait(self.refresh_s):
            self._update(task)
        self._update(task)  # the last trial's end too: the bar ends at N/N, not N-1/N

    def _update(self, task: Any) -> None:
        assert self._progress is not None
        orch = self.orch
        self._progress.update(task, completed=len(orch.completed_trials),
                              description=orch.model.state, sim=f"{orch.clock.now():.0f} s")

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._progress is not None:
            self._progress.stop()
