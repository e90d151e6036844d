"""The RRRL search's contact-force ceiling (RRRLConfig.force_limit_n) on the simulated cell.

The seeded episode: the bore 2.1 mm off the believed DFP, the search pushing the same action
(-Fx, +Fy, +Fz in the TCP frame, toward the bore) every decision. The part drops into the
bore and the action's lateral 14.1 N then presses it against the wall until success: the
mechanism behind the machine-tending bench's 15-16 N insertions.
"""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.behaviours.rrrl_insert import FORCE_LIMIT_N, RRRLInsert
from tendtree.sim.insertion_env import InsertionEnv
from tendtree.skills.errors import ConfigError
from tendtree.skills.robot import ForceModeCommand
from tendtree.skills.rrrl.insertion import RRRLConfig

OFFSET_M = (0.0015, 0.0015)
TOWARD_BORE = 2  # paper_4 action (-1, +1, +1)


def _episode(force_limit_n: float) -> tuple[dict, list[tuple[float, float]], InsertionEnv]:
    """Run the seeded episode; the last info and (measured, commanded) force norms [N] of every
    force-mode command sent during the decisions."""
    env = InsertionEnv(rrrl=RRRLConfig(force_limit_n=force_limit_n, radius_d_m=0.007))
    env.reset(seed=3, options={"offset_m": OFFSET_M})
    robot = env.robot
    assert robot is not None
    sent: list[tuple[float, float]] = []
    force_mode = robot.force_mode

    def spy(command: ForceModeCommand) -> None:
        measured = float(np.linalg.norm(robot.wrench()[:3]))
        sent.append((measured, float(np.linalg.norm(command.wrench[:3]))))
        force_mode(command)

    robot.force_mode = spy  # type: ignore[method-assign]
    while True:
        _, _, terminated, truncated, info = env.step(TOWARD_BORE)
        if terminated or truncated:
            return info, sent, env


def test_the_paper_law_presses_the_part_against_the_bore_wall_above_15_n():
    info, sent, _ = _episode(RRRLConfig().force_limit_n)
    assert info["success"]
    assert info["max_holder_force_n"] > 15.0
    assert all(c == pytest.approx(np.sqrt(3) * 10.0) for _, c in sent)  # never scaled


def test_the_force_ceiling_keeps_the_holder_force_under_it_and_still_inserts():
    limit = 12.0
    info, sent, env = _episode(limit)
    assert info["success"] and info["true_depth_m"] > 0.012
    assert info["max_holder_force_n"] <= limit + 1.0
    capped = [(m, c) for m, c in sent if m >= limit]
    assert capped, "the measured force never reached the ceiling: the episode tests nothing"
    assert all(c <= limit + 1e-9 for _, c in capped)
    assert env.controller is not None and env.controller.capped_decisions >= 1
    # below the ceiling the action is executed as trained
    assert any(c == pytest.approx(np.sqrt(3) * 10.0) for m, c in sent if m < limit)


def test_the_leaf_runs_with_its_ceiling_unless_given_a_config():
    assert RRRLInsert().search.force_limit_n == FORCE_LIMIT_N < 15.0
    given = RRRLConfig(radius_d_m=0.007)
    assert RRRLInsert(rrrl=given).search.force_limit_n == given.force_limit_n
    with pytest.raises(ConfigError, match="force_limit_n"):
        RRRLConfig(force_limit_n=0.0)
