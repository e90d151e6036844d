"""Training smoke run: seeded runs repeat exactly; the checkpoint round-trips with metadata."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tendtree.experiments.train import default_dqn_config, train_policy
from tendtree.skills.rrrl import Policy, load_checkpoint
from tendtree.skills.rrrl.insertion import RRRLConfig


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    rrrl = RRRLConfig(k_max=6)
    dqn = default_dqn_config().replace(learning_starts=8, batch_size=8, epsilon_decay_steps=20)
    a = train_policy(episodes=3, seed=11, rrrl=rrrl, dqn=dqn, out=tmp / "a.pt")
    b = train_policy(episodes=3, seed=11, rrrl=rrrl, dqn=dqn, out=tmp / "b.pt")
    return a, b, rrrl


def test_same_seed_same_training(runs):
    a, b, _ = runs
    assert a.success == b.success
    assert a.summary["env_steps"] == b.summary["env_steps"] > 0
    assert a.summary["updates"] == b.summary["updates"] > 0
    assert a.summary["mean_return"] == b.summary["mean_return"]
    wa, wb = load_checkpoint(a.checkpoint).state_dict, load_checkpoint(b.checkpoint).state_dict
    for key in wa:
        assert torch.equal(wa[key], wb[key]), key


def test_checkpoint_round_trip_and_metadata(runs):
    a, _, rrrl = runs
    ckpt = load_checkpoint(a.checkpoint, expected_action_set="paper_4")
    assert ckpt.radius_d_m == rrrl.radius_d_m and ckpt.amplitude_n == rrrl.amplitude_n
    assert ckpt.k_max == 6 and ckpt.normaliser == rrrl.normaliser
    assert ckpt.cell["clearance_mm"] == 0.5 and ckpt.cell["offset_mm"] == [2.0, 4.0]
    assert ckpt.training["episodes"] == 3 and len(ckpt.training["success_curve"]) == 3
    assert ckpt.training["rrrl"]["radius_d_m"] == rrrl.radius_d_m
    # the config rebuilt from the checkpoint matches it; a mismatching one is refused
    RRRLConfig.from_checkpoint(ckpt).check_matches(ckpt)
    with pytest.raises(Exception, match="radius_d_m"):
        rrrl.replace(radius_d_m=0.01).check_matches(ckpt)
    # the greedy policy reads raw wrenches through the stored normaliser
    policy = Policy(ckpt)
    w = np.array([3.0, -2.0, 8.0, 0.05, -0.02, 0.0])
    with torch.no_grad():
        direct = policy.network(torch.as_tensor(rrrl.normaliser(w)).unsqueeze(0))[0].numpy()
    np.testing.assert_allclose(policy.q_values(w), direct)
    assert a.curve_png is not None and a.curve_png.stat().st_size > 1000
    summary = a.to_json()
    assert set(summary) >= {"episodes", "final_success_rate", "wall_s", "success_curve"}
    assert summary["episodes"] == 3 and len(summary["success_curve"]) == 3


def test_fine_tuning_a_checkpoint_keeps_its_policy_fields_and_records_the_start(runs, tmp_path):
    a, _, _ = runs
    tuned = train_policy(episodes=2, seed=3, init=a.checkpoint, out=tmp_path / "tuned.pt")
    start, ckpt = load_checkpoint(a.checkpoint), load_checkpoint(tuned.checkpoint)
    assert ckpt.k_max == start.k_max == 6 and ckpt.radius_d_m == start.radius_d_m
    assert ckpt.training["init"] == str(a.checkpoint)
    assert ckpt.training["dqn_config"]["epsilon_start"] == 0.2  # fine-tuning explores little
    with pytest.raises(Exception, match="k_max"):
        train_policy(episodes=1, init=a.checkpoint, rrrl=RRRLConfig(k_max=7))


def test_tendtree_train_records_the_state_layout_d_and_offsets(tmp_path):
    from tendtree.cli.main import main

    out = tmp_path / "lat.pt"
    argv = ["train", "--episodes", "1", "--seed", "5", "--out", str(out), "--state"]
    assert main([*argv, "wrench+lateral", "--radius-d-mm", "7", "--offset-mm", "3", "5"]) == 0
    ckpt = load_checkpoint(out)
    assert ckpt.state_layout == "wrench+lateral" and ckpt.state_size == 8
    assert ckpt.radius_d_m == pytest.approx(0.007)
    assert ckpt.cell["offset_mm"] == [3.0, 5.0]
    assert ckpt.training["rrrl"]["state_layout"] == "wrench+lateral"
    assert RRRLConfig.from_checkpoint(ckpt).normaliser == ckpt.normaliser
