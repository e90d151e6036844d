"""Helpers shared by the command modules: cell loading, JSON summaries
(:func:`~tendtree.skills.jsonio.write_json`), progress display."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from tendtree.cli import options
from tendtree.sim.config import CellConfig
from tendtree.skills.jsonio import write_json

__all__ = [
    "Progress",
    "add_cell_args",
    "add_json_arg",
    "add_population_seed_arg",
    "add_policy_arg",
    "checked_policy",
    "load_cell",
    "write_json",
]


def add_cell_args(p: Any) -> None:
    """``--cell F`` and ``--seed N`` for commands that run the simulated cell."""
    p.add_argument(
        "--cell", metavar="F", help="cell configuration TOML (default: the default cell)"
    )
    p.add_argument(
        "--seed", type=options.seed, default=None, help="seed (overrides the cell's seed)"
    )


def add_json_arg(p: Any) -> None:
    p.add_argument(
        "--json",
        type=options.output_file,
        metavar="F",
        help="write a machine-readable summary to F",
    )


def load_cell(args: Any) -> CellConfig:
    cfg = CellConfig.load(args.cell) if getattr(args, "cell", None) else CellConfig()
    if getattr(args, "seed", None) is not None:
        cfg = cfg.replace(seed=int(args.seed))
    return cfg


def add_population_seed_arg(p: Any, help: str) -> None:
    """``--population-seed S``: the seed of the cells :func:`tendtree.sim.population.draw_cells`
    draws (0)."""
    p.add_argument("--population-seed", type=options.seed, default=0, metavar="S", help=help)


def add_policy_arg(p: Any) -> None:
    """``--policy CHECKPOINT``: the rrrl leaf's policy."""
    p.add_argument(
        "--policy",
        metavar="CHECKPOINT",
        help="the rrrl leaf's policy checkpoint (default: the shipped policy)",
    )


def checked_policy(path: str | None, insertions: Sequence[str]) -> str:
    """``--policy``, checked once (a clear error before anything runs), as an absolute path;
    "" for none (the shipped policy).

    Raises:
        ConfigError: a policy but no insertion of ``insertions`` has an rrrl leaf to use it.
        ArtefactError: the file is not a valid policy checkpoint.
    """
    if not path:
        return ""
    from pathlib import Path

    from tendtree.behaviours.insertion_leaves import insertion_chain
    from tendtree.skills.errors import ConfigError
    from tendtree.skills.rrrl.checkpoint import Policy

    if not any("rrrl" in insertion_chain(spec) for spec in insertions):
        raise ConfigError(
            f"--policy {path}: no rrrl leaf in --insertion {','.join(insertions)} to use it"
        )
    Policy.from_file(path)  # ArtefactError names the file and what is wrong
    return str(Path(path).resolve())


def load_cell_for_skill(args: Any, metadata: dict[str, Any], skill_dir: str) -> CellConfig:
    """The cell to use the skill in: the skill's own unless ``--cell`` is given, which must then
    be the same cell (:func:`tendtree.sim.cell_identity.cell_for_skill`); ``--seed`` applies."""
    from tendtree.sim.cell_identity import cell_for_skill

    given = CellConfig.load(args.cell) if getattr(args, "cell", None) else None
    cfg = cell_for_skill(metadata, given, where=f"the skill {skill_dir}")
    if getattr(args, "seed", None) is not None:
        cfg = cfg.replace(seed=int(args.seed))
    return cfg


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

    def tick_hook(self, horizon_s: float = 30.0) -> Any:
        """A post-tick hook showing the robot time and the running leaf; the bar fills over
        ``horizon_s`` of robot time (an episode's length is not known beforehand)."""

        def tick(tree: Any, robot: Any) -> None:
            tip = tree.tip()
            text = f"t={robot.time:5.1f}s {tip.name if tip else ''}"
            self.update(min(0.99, robot.time / horizon_s), text[:60])

        return tick

    def close(self, extra: str = "") -> None:
        if self.tty:
            sys.stderr.write("\r" + " " * 100 + "\r")
        sys.stderr.write(f"{self.label}: done {extra}\n")
        sys.stderr.flush()
