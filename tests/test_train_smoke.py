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
    argv = ["train", "--episodes", "1", "--seed", "5", "--out", str(out), "--demo-episodes", "0"]
    argv += ["--state", "wrench+lateral", "--radius-d-mm", "7", "--offset-mm", "3", "5"]
    assert main(argv) == 0
    ckpt = load_checkpoint(out)
    assert ckpt.state_layout == "wrench+lateral" and ckpt.state_size == 8
    assert ckpt.radius_d_m == pytest.approx(0.007)
    assert ckpt.cell["offset_mm"] == [3.0, 5.0]
    assert ckpt.training["rrrl"]["state_layout"] == "wrench+lateral"
    assert RRRLConfig.from_checkpoint(ckpt).normaliser == ckpt.normaliser


def test_tendtree_train_defaults_to_the_sample_efficient_learner_and_records_the_command(
    tmp_path, monkeypatch
):
    from tendtree.cli import train as train_cmd
    from tendtree.cli.main import main
    from tendtree.experiments.train import DEFAULT_DEMO_EPISODES, paper_dqn_config

    seen = {}
    real = train_cmd.train_policy

    def spy(**kw):
        seen.update(kw)
        return real(**kw)

    monkeypatch.setattr(train_cmd, "train_policy", spy)
    out = tmp_path / "d.pt"
    argv = ["train", "--episodes", "1", "--seed", "2", "--out", str(out), "--force-limit-n", "12"]
    monkeypatch.setattr("sys.argv", ["tendtree", *argv, "--demo-episodes", "1"])
    assert main([*argv, "--demo-episodes", "1"]) == 0
    ckpt = load_checkpoint(out)
    assert ckpt.training["command"] == "tendtree " + " ".join([*argv, "--demo-episodes", "1"])
    assert ckpt.training["demo_episodes"] == 1 and ckpt.training["demo_transitions"] > 0
    dqn = ckpt.training["dqn_config"]
    assert dqn["per_alpha"] == 0.0 and dqn["updates_per_step"] == 2  # uniform replay, C1 = 2
    assert ckpt.training["rrrl"]["force_limit_n"] == 12.0

    # without the flag a new training records DEFAULT_DEMO_EPISODES searches first
    class Stop(Exception):
        pass

    def record_only(**kw):
        seen.update(kw)
        raise Stop

    seen.clear()
    monkeypatch.setattr(train_cmd, "train_policy", record_only)
    with pytest.raises(Stop):
        main(["train", "--episodes", "1", "--out", str(tmp_path / "e.pt")])
    assert seen["demo_episodes"] == DEFAULT_DEMO_EPISODES and seen["dqn"] is None
    # the paper's learner, explicitly
    seen.clear()
    with pytest.raises(Stop):
        paper = ["--per-alpha", "0.6", "--updates-per-step", "1", "--demo-episodes", "0"]
        main(["train", "--episodes", "1", "--out", str(tmp_path / "p.pt"), *paper])
    assert seen["dqn"] == paper_dqn_config() and seen["demo_episodes"] == 0


@pytest.mark.parametrize(
    ("extra", "why"),
    [
        (["--robot", "sim", "--demo-episodes", "3"], "needs the simulator's truth"),
        (["--seeds", "0,1", "--per-alpha", "0"], "--per-alpha apply to one training run"),
        (["--grid", "lr=1e-3", "--updates-per-step", "2"], "--grid NAME=V1,V2"),
        (["--seeds", "0,1", "--demo-episodes", "2"], "--demo-episodes apply to one training"),
    ],
)
def test_tendtree_train_refuses_learner_flags_where_they_do_not_apply(tmp_path, capsys, extra, why):
    from tendtree.cli.main import main

    assert main(["train", "--episodes", "1", "--out", str(tmp_path / "x.pt"), *extra]) == 2
    assert why in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing trained, nothing written
