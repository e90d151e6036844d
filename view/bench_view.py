"""``tendtree bench --view-trial LABEL``: the live web view of one chosen bench trial.

The bench runs its trials in worker processes and gives each one an observer made by a
picklable factory (:data:`tendtree.experiments.bench.ObserverFactory`). This factory serves the
view from the process that runs the trial labelled ``LABEL`` (``spiral-uncertainty-007``) and
keeps the episode log of every trial when ``--log`` is given too; the other trials run with no
view. STOP pre-empts that one trial (it counts as a failure in the table).
"""

from __future__ import annotations

from typing import Any

from tendtree.episodes.observe import bench_trial_log
from tendtree.experiments.bench import Task
from tendtree.view.live import LiveView


class TrialWatch:
    """The observers of one bench trial: its episode log and/or its live view (each optional)."""

    def __init__(self, log: Any = None, view: LiveView | None = None) -> None:
        self.log = log
        self.view = view
        self._hooks = [o.on_tick for o in (log,) if o is not None]
        if view is not None:
            self._hooks += view.hooks

    def on_tick(self, tree: Any, robot: Any) -> None:
        for hook in self._hooks:
            hook(tree, robot)

    def close(
        self, result: Any = None, metrics: dict[str, Any] | None = None, error: str | None = None
    ) -> None:
        if self.log is not None:
            self.log.close(result, metrics, error=error)
        if self.view is not None:
            self.view.close(result, error=error)

    def __enter__(self) -> TrialWatch:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        self.close(None, error=f"{exc_type.__name__}: {exc}" if exc_type else "not closed")


def bench_trial_view(
    label: str, host: str, port: int, log_dir: str | None, task: Task, skill_dir: str
) -> TrialWatch:
    """The observer of one trial: the view if it is the trial ``label``, the log if
    ``log_dir`` (bind the first four with ``functools.partial``)."""
    log = bench_trial_log(log_dir, task, skill_dir) if log_dir else None
    view = LiveView(f"bench {task.label}", host=host, port=port) if task.label == label else None
    return TrialWatch(log, view)
