"""Test your own trees in the simulated cell: ground-truth verdicts and pytest fixtures.

A user's test of a tree is a few lines::

    from tendtree.testing import judge_task
    from tendtree.trees.tending import tending_tree

    def test_my_tree_seats_the_part(sim_cell, oracle_skill):
        tree = tending_tree(oracle_skill, "spiral", namespace="/mine")
        result = judge_task(tree, sim_cell, timeout_s=60.0)
        assert result.run.success, result.run.reason
        assert result.truth.in_station("A") and result.truth.released

The fixtures come from this package's pytest plugin (:mod:`tendtree.testing.plugin`, loaded
through the ``pytest11`` entry point when tendtree is installed): ``cell_config`` (override it
in your conftest or module for another cell), ``sim_cell`` (a fresh cell of that config),
``oracle_skill`` (the ideal taught skill of its first station, cached per config) and
``clean_blackboard`` (py_trees' process-wide blackboard cleared around the test).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import py_trees

from tendtree.experiments.ground_truth import CellTruth, StationTruth, judge
from tendtree.sim.cell import SimCell
from tendtree.sim.sim_robot import SimRobot
from tendtree.trees.runner import RunResult, TickHook, run_tree

__all__ = ["CellTruth", "StationTruth", "TaskResult", "judge", "judge_task"]


@dataclass
class TaskResult:
    """A tree's own result (``run``) and the cell's ground truth when it ended (``truth``)."""

    run: RunResult
    truth: CellTruth

    @property
    def success(self) -> bool:
        """The tree succeeded (its own verdict; check ``truth`` for the cell's)."""
        return self.run.success


def judge_task(
    tree: py_trees.behaviour.Behaviour,
    cell: SimCell,
    *,
    timeout_s: float = 120.0,
    post_tick: Sequence[TickHook] = (),
    min_depth_fraction: float = 0.8,
) -> TaskResult:
    """Run ``tree`` on a robot in ``cell`` (its namespace from the tree) and judge the cell.

    Args:
        tree: any tree (a factory's result).
        cell: the simulated cell (the ``sim_cell`` fixture, or ``SimCell(cfg)``).
        timeout_s: robot-clock budget [s].
        post_tick: observers ``hook(tree, robot)``.
        min_depth_fraction: a part counts as in a bore from this fraction of its depth.
    """
    robot = SimRobot(cell)
    try:
        run = run_tree(tree, robot, timeout_s=timeout_s, post_tick=post_tick)
        return TaskResult(run, judge(robot, min_depth_fraction))
    finally:
        robot.close()
