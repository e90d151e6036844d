"""Learning by exploration runs: the training tree on SimRobot, through ursim, or on a UR5e.

:func:`explore` ticks :func:`tendtree.trees.exploration_training.exploration_training_tree` on
any robot; the reward and success come from what the robot measures (see
:mod:`tendtree.behaviours.rrrl_learn`). :func:`explore_in_sim` does it in a simulated cell,
:func:`explore_via_ursim` through the real ur_rtde client and the simulated controller, both
with the cell's oracle skill (what a perfect teaching gives: its DFP is where the seated part
is grasped). The checkpoint is written after every episode; a run on an existing checkpoint
resumes it.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tendtree.behaviours import keys
from tendtree.behaviours.namespace import clear_namespace
from tendtree.experiments.train import default_dqn_config, fine_tune_dqn_config
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.robot import Robot
from tendtree.skills.rrrl.checkpoint import Policy
from tendtree.skills.rrrl.dqn import DQNConfig
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.session import LearningSession
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.exploration_training import ExplorationConfig, exploration_training_tree
from tendtree.trees.runner import TickHook, run_tree

NAMESPACE = "/explore"


@dataclass
class ExploreResult:
    """Outcome of one learning-by-exploration run.

    Attributes:
        success: per-episode success of this run (resumed episodes not included).
        episodes_total: episodes in the checkpoint, resumed ones included.
        status: the tree's final status name ("SUCCESS": all episodes done).
        reason: why the run stopped early ("" when it did not).
        robot_time_s: robot-clock duration [s].
        wall_s: wall-clock duration [s] (reporting only).
        checkpoint: the checkpoint written after every episode.
        env_steps: decisions learned from so far (resumed ones included).
    """

    success: list[bool]
    episodes_total: int
    status: str
    reason: str
    robot_time_s: float
    wall_s: float
    checkpoint: Path
    env_steps: int
    summary: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain data (the ``--json`` summary)."""
        return {
            "episodes": len(self.success),
            "successes": int(sum(self.success)),
            "success": list(self.success),
            "episodes_total": self.episodes_total,
            "status": self.status,
            "reason": self.reason,
            "robot_time_s": self.robot_time_s,
            "wall_s": self.wall_s,
            "checkpoint": str(self.checkpoint),
            "env_steps": self.env_steps,
        }


def make_session(
    checkpoint: str | os.PathLike[str],
    *,
    bore_depth_m: float,
    episodes: int,
    seed: int = 0,
    init: str | os.PathLike[str] | None = None,
    dqn: DQNConfig | None = None,
) -> LearningSession:
    """The learner of a run: resumed from ``checkpoint`` if it exists, else from ``init`` (with
    the fine-tuning learner) or from scratch (with the default learner); ``dqn`` overrides the
    learner's hyper-parameters."""
    start = checkpoint if Path(checkpoint).exists() else init
    if start is not None:
        ckpt = Policy.from_file(start).checkpoint
        rrrl = RRRLConfig.from_checkpoint(ckpt, bore_depth_m=bore_depth_m)
        dqn = dqn if dqn is not None else fine_tune_dqn_config(ckpt.hidden_sizes)
    else:
        rrrl = RRRLConfig(bore_depth_m=bore_depth_m)
        dqn = dqn if dqn is not None else default_dqn_config()
    return LearningSession(rrrl, dqn, checkpoint, seed=seed, episodes_planned=episodes, init=init)


def explore(
    robot: Robot,
    skill: TaughtSkill,
    session: LearningSession,
    config: ExplorationConfig,
    *,
    seat: bool = True,
    timeout_s: float = 3600.0,
    post_tick: tuple[TickHook, ...] = (),
) -> ExploreResult:
    """Run the training tree on ``robot`` until its episodes are done or it stops."""
    before = session.episodes
    w0 = time.perf_counter()  # wall clock: reported only
    root = exploration_training_tree(skill, session, config, seat=seat, namespace=NAMESPACE)
    try:
        run = run_tree(
            root, robot, timeout_s=timeout_s, namespace=NAMESPACE, post_tick=list(post_tick)
        )
    finally:
        clear_namespace(NAMESPACE)
    reason = run.reason
    if not reason and not run.success:
        reason = str(run.blackboard.get(keys.GUARD_TRIPPED, "") or "stopped")
    return ExploreResult(
        success=session.success[before:],
        episodes_total=session.episodes,
        status=run.status.name,
        reason="" if run.success else reason,
        robot_time_s=run.duration_s,
        wall_s=time.perf_counter() - w0,
        checkpoint=session.path,
        env_steps=session.learner.step,
        summary=session.summary(),
    )


def explore_in_sim(
    cell_cfg: CellConfig,
    checkpoint: str | os.PathLike[str],
    config: ExplorationConfig | None = None,
    *,
    init: str | os.PathLike[str] | None = None,
    dqn: DQNConfig | None = None,
    timeout_s: float = 3600.0,
) -> ExploreResult:
    """Learn by exploration on a SimRobot in a fresh cell (seated first by the tending tree)."""
    cfg = config if config is not None else ExplorationConfig()
    cell = SimCell(cell_cfg)
    skill = oracle_skill(cell)
    session = make_session(
        checkpoint,
        bore_depth_m=cell.geometry.bore_depth,
        episodes=cfg.episodes,
        seed=cfg.seed,
        init=init,
        dqn=dqn,
    )
    with SimRobot(cell) as robot:
        return explore(robot, skill, session, cfg, timeout_s=timeout_s)


def explore_via_ursim(
    cell_cfg: CellConfig,
    checkpoint: str | os.PathLike[str],
    config: ExplorationConfig | None = None,
    *,
    init: str | os.PathLike[str] | None = None,
    dqn: DQNConfig | None = None,
    timeout_s: float = 3600.0,
    options: Any = None,
) -> ExploreResult:
    """Learn by exploration through ur_rtde and the simulated controller (real time)."""
    from tendtree.experiments.ursim_session import ursim_session

    cfg = config if config is not None else ExplorationConfig()
    skill = oracle_skill(SimCell(cell_cfg))
    with ursim_session(cell_cfg, options, camera=False) as s:
        session = make_session(
            checkpoint,
            bore_depth_m=s.geometry.bore_depth,
            episodes=cfg.episodes,
            seed=cfg.seed,
            init=init,
            dqn=dqn,
        )
        return explore(s.robot, skill, session, cfg, timeout_s=timeout_s)
