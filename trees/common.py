"""Helpers shared by the command modules: cell loading, JSON summaries, progress display."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.sim.config import CellConfig


def add_cell_args(p: Any) -> None:
    """``--cell F`` and ``--seed N`` for commands that run the simulated cell."""
    p.add_argument(
        "--cell", metavar="F", help="cell configuration TOML (default: the default cell)"
    )
    p.add_argument("--seed", type=int, default=None, help="seed (overrides the cell's seed)")


def add_json_arg(p: Any) -> None:
    p.add_argument("--json", metavar="F", help="write a machine-readable summary to F")


def load_cell(args: Any) -> CellConfig:
    cfg = CellConfig.load(args.cell) if getattr(args, "cell", None) else CellConfig()
    if getattr(args, "seed", None) is not None:
        cfg = cfg.replace(seed=int(args.seed))
    return cfg


def _plain(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.ndarray):
        return _plain(o.tolist())
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, float) and not np.isfinite(o):
        return None
    return o


def write_json(path: str | None, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` (numpy values converted; NaN/inf become null)."""
    if not path:
        return
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(_plain(data), indent=2) + "\n")
    tmp.replace(p)


class Progress:
    """A one-line progress display on stderr (when stderr is a terminal; the last line always)."""

    def __init__(self, label: str, total: float, unit: str = "") -> None:
        self.label, self.total, self.unit = label, total, unit
        self.tty = sys.stderr.isatty()
        self._last = -1

    def update(self, value: float, extra: str = "") -> None:
        if not self.tty:
            return
        pct = int(100 * min(1.0, value / self.total)) if self.total else 100
        if pct == self._last:
            return
        self._last = pct
        bar = "#" * (pct // 4) + "-" * (25 - pct // 4)
        sys.stderr.write(f"\r{self.label} [{bar}] {pct:3d}% {extra}")
        sys.stderr.flush()

    def close(self, extra: str = "") -> None:
        if self.tty:
            sys.stderr.write("\r" + " " * 100 + "\r")
        sys.stderr.write(f"{self.label}: done {extra}\n")
        sys.stderr.flush()
