"""RRRL state layouts end to end: checkpoints record them, old files stay wrench policies,
mismatches are refused, the env and the leaf carry the richer state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import py_trees
import pytest
import torch
from _rrrl_helpers import start_above_dfp

from tendtree.behaviours import keys
from tendtree.behaviours.rrrl_insert import RRRLInsert
from tendtree.sim.insertion_env import InsertionEnv, InsertionEnvConfig
from tendtree.skills.errors import ArtefactError, CheckpointError, ConfigError
from tendtree.skills.rrrl.checkpoint import Policy, load_checkpoint, save_checkpoint
from tendtree.skills.rrrl.dqn import DoubleDQN, QNetwork
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.shipped import default_policy_file
from tendtree.skills.rrrl.state import lateral_displacement
from tendtree.trees.runner import run_tree

LATERAL = RRRLConfig(state_layout="wrench+lateral", radius_d_m=0.007)
NS = "/test_rrrl_state"


def _save(path: Path, rrrl: RRRLConfig, layout: str | None = None) -> Path:
    return save_checkpoint(
        path,
        DoubleDQN(rrrl.state_size, 4, seed=3),
        action_set=rrrl.actions,
        normaliser=rrrl.normaliser,
        radius_d_m=rrrl.radius_d_m,
        k_max=rrrl.k_max,
        state_layout=layout or rrrl.state_layout,
    )


def test_a_checkpoint_without_a_layout_is_a_wrench_policy_and_acts_as_before(tmp_path: Path):
    with default_policy_file().open("rb") as f:
        raw = torch.load(f, map_location="cpu", weights_only=True)
    raw.pop("state_layout", None)  # a file written before layouts existed has no such key
    policy = Policy.from_file(_as_file(raw, tmp_path / "old.pt"))
    assert policy.state_layout == "wrench" and policy.checkpoint.state_size == 6
    config = RRRLConfig.from_checkpoint(policy.checkpoint)
    assert config.state_layout == "wrench"
    config.check_matches(policy.checkpoint)
    # the same Q-values as the stored network on the stored normaliser: nothing changed
    net = QNetwork(6, 4, tuple(raw["hidden_sizes"]))
    net.load_state_dict(raw["state_dict"])
    scale = np.asarray(raw["normaliser"]["scale"])
    clip = raw["normaliser"]["clip"]
    w = np.random.default_rng(1).normal(size=(50, 6)) * [5, 5, 10, 0.05, 0.05, 0.01]
    expected = net(torch.as_tensor(np.clip(w / scale, -clip, clip), dtype=torch.float32))
    got = np.stack([policy.q_values(x) for x in w])
    np.testing.assert_allclose(got, expected.detach().numpy(), rtol=1e-5, atol=1e-4)
    assert [policy.act(x) for x in w] == list(expected.argmax(dim=1).numpy())
    with pytest.raises(ValueError, match=r"must have shape \(6,\)"):
        policy.act(np.zeros(8))


def _as_file(raw: dict, path: Path) -> Path:
    torch.save(raw, path)
    return path


def test_the_layout_round_trips_and_a_mismatch_is_refused(tmp_path: Path):
    path = _save(tmp_path / "lat.pt", LATERAL)
    ckpt = load_checkpoint(path)
    assert ckpt.state_layout == "wrench+lateral" and ckpt.state_size == 8
    assert ckpt.normaliser.scale[6:] == (0.007, 0.007)  # the displacement is scaled by D
    RRRLConfig.from_checkpoint(ckpt).check_matches(ckpt)
    assert RRRLConfig.from_checkpoint(ckpt) == LATERAL
    with pytest.raises(CheckpointError, match="state layout 'wrench\\+lateral'.*'wrench'"):
        RRRLConfig(radius_d_m=0.007).check_matches(ckpt)
    with pytest.raises(ConfigError):  # a CheckpointError is a ConfigError and an ArtefactError
        RRRLConfig(radius_d_m=0.007).check_matches(ckpt)
    with pytest.raises(CheckpointError, match="state layout 'wrench'"):
        LATERAL.check_matches(load_checkpoint(_save(tmp_path / "w.pt", RRRLConfig())))
    # a layout that does not describe the network, on save and on load
    with pytest.raises(ArtefactError, match="does not describe a 8-input"):
        _save(tmp_path / "bad.pt", LATERAL, layout="wrench")
    raw = torch.load(path, weights_only=True)
    for layout, message in (("wrench", "has 6 channels, the network 8"), ("forces", "unknown")):
        raw["state_layout"] = layout
        with pytest.raises(ArtefactError, match=message):
            load_checkpoint(_as_file(raw, tmp_path / f"{layout}.pt"))


def test_the_env_observes_the_lateral_state_of_the_tcp():
    env = InsertionEnv(rrrl=LATERAL, env=InsertionEnvConfig(offset_mm=(4.0, 4.0)))
    assert env.observation_space.shape == (8,)
    obs, _ = env.reset(seed=2)
    ctrl = env.controller
    np.testing.assert_allclose(obs[:6], env.robot.wrench(), atol=1e-5)
    start = ctrl._base_T_start
    for a in (0, 0, 0, 1):
        obs, *_ = env.step(a)
    moved = lateral_displacement(start, env.robot.tcp_pose(), env.base_T_dfp)
    assert np.linalg.norm(moved) > 1e-3  # three 10 N pushes moved the part
    np.testing.assert_allclose(obs[6:], moved, atol=1e-6)
    # the wrench-only env is unchanged: 6 channels, the wrench
    plain = InsertionEnv()
    obs6, _ = plain.reset(seed=2)
    assert obs6.shape == (6,)
    np.testing.assert_allclose(obs6, plain.robot.wrench(), atol=1e-5)


def test_the_leaf_takes_the_layout_from_the_policy_or_refuses_a_given_mismatch(tmp_path: Path):
    path = _save(tmp_path / "lat.pt", LATERAL)
    env = start_above_dfp((0.002, 0.0), NS)
    with pytest.raises(CheckpointError, match="state layout"):
        RRRLInsert(namespace=NS, rrrl=RRRLConfig(radius_d_m=0.007), policy_path=path).setup(
            robot=env.robot
        )
    leaf = RRRLInsert(namespace=NS, policy_path=path)
    root = py_trees.composites.Sequence("tend", memory=True, children=[leaf])
    result = run_tree(root, env.robot, timeout_s=1.5, namespace=NS)
    assert leaf.search.state_layout == "wrench+lateral" and leaf.search.radius_d_m == 0.007
    log = result.blackboard[keys.STEP_LOG]
    assert len(log) >= 3
    assert all(len(r["state"]) == 8 and len(r["wrench"]) == 6 for r in log)
    assert log[0]["state"][6:] == pytest.approx([0.0, 0.0], abs=5e-4)  # just after the approach
    assert log[-1]["state"][:6] == log[-1]["wrench"]


@pytest.mark.slow
def test_learning_through_ur_rtde_carries_the_lateral_state(tmp_path: Path):
    """Through the real ur_rtde client (no simulator truth on that side): the search computes
    the 8-channel state from the reported TCP pose, learns from it and checkpoints its layout."""
    pytest.importorskip("rtde_control")
    from tendtree.experiments.explore import explore_via_ursim
    from tendtree.experiments.train import default_dqn_config
    from tendtree.sim.config import CameraConfig, CellConfig
    from tendtree.trees.exploration_training import ExplorationConfig

    start = _save(tmp_path / "start.pt", LATERAL)
    out = tmp_path / "ursim.pt"
    cell = CellConfig(camera=CameraConfig(width=160, height=120))
    dqn = default_dqn_config().replace(learning_starts=8, batch_size=8)
    res = explore_via_ursim(cell, out, ExplorationConfig(episodes=2, seed=3), init=start, dqn=dqn)
    assert res.status == "SUCCESS", res.reason
    assert len(res.success) == 2 and res.env_steps > 8
    ckpt, first = load_checkpoint(out), load_checkpoint(start)
    assert ckpt.state_layout == "wrench+lateral" and ckpt.normaliser == LATERAL.normaliser
    assert any(not torch.equal(ckpt.state_dict[k], first.state_dict[k]) for k in first.state_dict)
