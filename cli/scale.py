"""Options and progress of the commands that run many trials (``bench``, ``train`` sweeps):
``--engine``, ``--address``, ``--workers``, ``--resume``, and a progress line with an ETA."""

from __future__ import annotations

import os
import sys
import time
from typing import Any

from tendtree.cli import options


def add_engine_args(p: Any, what: str = "trials") -> None:
    """``--engine local|ray``, ``--address ADDR`` and ``--workers K``."""
    p.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help=f"where the {what} run: local processes (default) or a Ray cluster "
        "(pip install 'tendtree[ray]'; docs/scale-out.md)",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="the Ray cluster to run on (host:port of its head; default: start Ray here)",
    )
    p.add_argument(
        "--workers",
        type=options.integer(1, 256),
        default=1,
        metavar="K",
        help="parallel processes of --engine local (1; more than the machine's CPUs are "
        "reduced to them)",
    )


def add_resume_arg(p: Any) -> None:
    p.add_argument(
        "--resume",
        type=options.output_dir,
        metavar="DIR",
        help="finish the interrupted run in DIR (same options; finished trials are kept)",
    )


def engine_of(args: Any) -> Any:
    """The engine the options ask for (local workers capped at the machine's CPUs)."""
    from tendtree.experiments.engine import make_engine

    workers = min(args.workers, os.cpu_count() or 1)
    if workers < args.workers:
        print(f"--workers {args.workers}: this machine has {workers} CPUs; using {workers}")
    args.workers = workers
    return make_engine(args.engine, workers=workers, address=args.address)


def _duration(s: float) -> str:
    s = max(0, round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class TrialProgress:
    """``label: k/n trials, 1.2 trials/min, ETA 3m20s`` on stderr: redrawn in place on a
    terminal, a line per ~5 % of the run otherwise. Called as ``on_result(done, total)``: once
    before the first trial (with the trials a resumed run found finished), then after each;
    the rate counts only the trials run now."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self._t0 = time.perf_counter()  # wall clock: reported only
        self._first: int | None = None
        #: Trials a resumed run found finished (known after the first call).
        self.before = 0
        self._shown = -1

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total``; the first call gives the trials finished before."""
        if self._first is None:
            self._first = self.before = done
            self._t0 = time.perf_counter()
            if 0 < done:
                sys.stderr.write(f"{self.label}: {done}/{total} trials finished before\n")
            return
        ran = done - self._first
        wall = time.perf_counter() - self._t0
        rate = ran / wall if wall > 0 else 0.0
        eta = _duration((total - done) / rate) if rate > 0 else "?"
        text = f"{self.label}: {done}/{total} trials, {60 * rate:.1f} trials/min, ETA {eta}"
        step = max(1, total // 20)
        if self.tty:
            sys.stderr.write("\r" + text.ljust(78))
        elif done // step != self._shown or done == total:
            self._shown = done // step
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def close(self, extra: str = "") -> None:
        if self.tty:
            sys.stderr.write("\r" + " " * 80 + "\r")
        sys.stderr.write(f"{self.label}: done {extra}\n")
        sys.stderr.flush()
