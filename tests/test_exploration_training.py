"""Learning by exploration through the Robot protocol: the self-resetting training tree."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.experiments.explore import explore_in_sim
from tendtree.experiments.train import default_dqn_config
from tendtree.sim.config import CellConfig
from tendtree.skills.rrrl import load_checkpoint
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.trees.exploration_training import ExplorationConfig, exploration_training_tree


def test_training_tree_learns_checkpoints_every_episode_and_resumes(tmp_path):
    ckpt = tmp_path / "explore.pt"
    cfg = ExplorationConfig(episodes=2, seed=1)
    dqn = default_dqn_config().replace(learning_starts=8, batch_size=8)
    first = explore_in_sim(CellConfig(), ckpt, cfg, dqn=dqn)
    assert first.status == "SUCCESS", first.reason
    assert len(first.success) == 2 and first.episodes_total == 2
    saved = load_checkpoint(ckpt)
    online = saved.training["online"]
    assert online["episodes"] == 2 and online["success"] == first.success
    assert online["env_steps"] == first.env_steps > 0
    # resuming: the same checkpoint, two more episodes, the record continues
    more = explore_in_sim(CellConfig(), ckpt, cfg.replace(episodes=4), dqn=dqn)
    assert more.status == "SUCCESS", more.reason
    assert more.episodes_total == 4 and len(more.success) == 2
    again = load_checkpoint(ckpt).training["online"]
    assert again["resumed_from"] == 2 and again["success"][:2] == first.success
    assert again["resumed_exactly"] is True  # the replay buffer and optimiser came back too
    assert again["env_steps"] > online["env_steps"]
    w0, w1 = saved.state_dict, load_checkpoint(ckpt).state_dict
    assert any(not np.array_equal(w0[k].numpy(), w1[k].numpy()) for k in w0)  # it learned


def test_force_mode_is_off_before_each_episode_is_written(tmp_path, monkeypatch):
    """The search's force mode ends before the checkpoint and learner file are written (file
    I/O blocks the tick: the robot must not press meanwhile)."""
    from tendtree.sim.sim_robot import SimRobot
    from tendtree.skills.rrrl.session import LearningSession

    events: list[str] = []
    for cls, name, tag in (
        (SimRobot, "force_mode", "on"),
        (SimRobot, "force_mode_stop", "off"),
        (LearningSession, "end_episode", "write"),
    ):
        original = getattr(cls, name)

        def spy(self, *args, _original=original, _tag=tag, **kwargs):
            events.append(_tag)
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, name, spy)
    dqn = default_dqn_config().replace(learning_starts=8, batch_size=8)
    res = explore_in_sim(
        CellConfig(), tmp_path / "e.pt", ExplorationConfig(episodes=2, seed=1), dqn=dqn
    )
    assert res.status == "SUCCESS", res.reason
    writes = [i for i, e in enumerate(events) if e == "write"]
    assert len(writes) == 2
    for i in writes:
        last = next(e for e in reversed(events[:i]) if e in ("on", "off"))
        assert last == "off", "force mode was still on when the episode was written"


def test_offsets_beyond_the_alpha_region_are_refused(tmp_path):
    from tendtree.experiments.explore import make_session
    from tendtree.sim.cell import SimCell
    from tendtree.sim.oracle import oracle_skill

    session = make_session(tmp_path / "x.pt", bore_depth_m=0.02, episodes=1)
    skill = oracle_skill(SimCell(CellConfig()))
    D = RRRLConfig().radius_d_m * 1e3
    with pytest.raises(Exception, match="α region"):
        exploration_training_tree(skill, session, ExplorationConfig(offset_mm=(0.0, D)))


@pytest.mark.slow
def test_learning_by_exploration_through_ur_rtde_and_the_simulated_controller(tmp_path):
    """The same tree through the real ur_rtde client: seat, then three learning episodes."""
    pytest.importorskip("rtde_control")
    from tendtree.experiments.explore import explore_via_ursim
    from tendtree.sim.config import CameraConfig

    ckpt = tmp_path / "ursim.pt"
    cell = CellConfig(camera=CameraConfig(width=160, height=120))
    dqn = default_dqn_config().replace(learning_starts=8, batch_size=8)
    res = explore_via_ursim(cell, ckpt, ExplorationConfig(episodes=3, seed=2), dqn=dqn)
    assert res.status == "SUCCESS", res.reason
    assert len(res.success) == 3 and res.env_steps > 0
    online = load_checkpoint(ckpt).training["online"]
    assert online["episodes"] == 3 and online["success"] == res.success


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--robot", "sim", "--randomise"], "do not apply to --robot"),
        (["--robot", "sim", "--eval", "3"], "do not apply to --robot"),
        (["--config", "ur.toml"], "are for --robot ur"),
        (["--robot", "ur"], "needs --config UR_TOML and --skill DIR"),
    ],
)
def test_train_options_that_do_not_go_together_are_refused(tmp_path, capsys, argv, needle):
    from tendtree.cli.main import main

    rc = main(["train", *argv, "--out", str(tmp_path / "p.pt")])
    assert rc == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "p.pt").exists()
