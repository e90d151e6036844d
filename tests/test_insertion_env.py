"""The RRRL training environment: resets from the cached hover state, δP, episode ends."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import ActionSet, register_action_set
from tendtree.skills.rrrl.insertion import RRRLConfig

LIFT = ActionSet("test_lift_or_push", np.array([[0, 0, -1, 0, 0, 0], [0, 0, 1, 0, 0, 0]]))


@pytest.fixture(scope="module")
def env():
    # action 0 lifts the part off the holder: an episode that neither succeeds nor fails
    register_action_set(LIFT)  # the registry is restored after each test (conftest)
    e = InsertionEnv(rrrl=RRRLConfig(k_max=3, action_set=LIFT.name))
    e.reset(seed=0)
    return e


def test_reset_puts_the_part_above_the_believed_dfp_offset_by_delta_p(env):
    for seed in range(4):
        obs, info = env.reset(seed=100 + seed)
        r = np.linalg.norm(info["offset_m"])
        assert 0.002 <= r <= 0.004
        assert info["lateral_error_m"] < 2e-4  # the robot sits on the believed DFP's axis
        assert info["true_error_m"] == pytest.approx(r, abs=5e-4)  # the part is δP off the bore
        assert obs[2] >= 3.0  # the approach ended at contact: the part pushes on the holder
        assert env.robot.suction_sealed()


def test_a_reset_restores_the_cached_state_exactly(env):
    obs1, info1 = env.reset(seed=5)
    for a in (1, 0, 1):
        env.step(a)
    q_after_episode = env.robot.joint_positions()
    obs2, info2 = env.reset(seed=5)
    np.testing.assert_array_equal(obs1, obs2)
    np.testing.assert_array_equal(info1["offset_m"], info2["offset_m"])
    assert not np.allclose(q_after_episode, env.robot.joint_positions())
    assert env.robot.cell.max_holder_force < 5.0  # only the approach's contact so far


def test_episode_truncates_at_k_max_and_refuses_more_steps(env):
    env.reset(seed=3)
    ends = [env.step(0)[2:4] for _ in range(3)]
    assert ends[:2] == [(False, False), (False, False)]
    terminated, truncated = ends[2]
    assert truncated and not terminated
    with pytest.raises(ConfigError, match="reset"):
        env.step(0)
    env.reset()
    with pytest.raises(ConfigError, match="not in"):
        env.step(7)


def test_perfect_group_and_forced_offsets():
    e = InsertionEnv(env=InsertionEnvConfig(offset_mm=(0.0, 0.0)), rrrl=RRRLConfig(k_max=2))
    _, info = e.reset(seed=0)
    assert np.linalg.norm(info["offset_m"]) == 0.0
    assert info["true_error_m"] < 5e-4
    _, info = e.reset(options={"offset_m": (0.0, -0.003)})
    np.testing.assert_allclose(info["offset_m"], [0.0, -0.003])
    with pytest.raises(ConfigError):
        e.reset(options={"offset_m": (0.05, 0.0)})
    with pytest.raises(ConfigError):
        InsertionEnvConfig(offset_mm=(4.0, 2.0))


def test_randomised_env_draws_seeded_cells_from_the_population_ranges():
    from tendtree.sim.population import RANGES

    cfg = InsertionEnvConfig(randomise=True, cell_every=2)
    envs = [InsertionEnv(rrrl=RRRLConfig(k_max=1), env=cfg) for _ in range(2)]
    cells = []
    for e in envs:
        seen = []
        e.reset(seed=3)
        for _ in range(3):
            seen.append(e.cell_config)
            e.step(0)
            e.reset()
        cells.append(seen)
        assert e.cells_drawn == 2  # 4 episodes, a new cell every 2
        # the robot works in the drawn cell, and the checkpoint summary records the ranges
        assert e.robot.cell.cfg.cup == e.cell_config.cup
        assert e.cell_summary()["randomised"]["ranges"]["hole.friction"] == [0.3, 1.0]
    assert cells[0] == cells[1]  # the same seed draws the same cells
    first, _, third = cells[0]
    assert first != third and first != envs[0].base_cell_config
    lo, hi = RANGES["cup.bending_stiffness"]
    assert lo <= first.cup.bending_stiffness <= hi
