"""Resuming a learning-by-exploration run: the learner file beside the checkpoint carries the
replay buffer, the target network, the optimiser and the random streams, so a run cut after
any episode goes on exactly as if it had never stopped."""

from __future__ import annotations

import logging
import shutil

import numpy as np
import pytest
import torch

from tendtree.experiments.train import default_dqn_config
from tendtree.skills.errors import ArtefactError, ConfigError
from tendtree.skills.rrrl import load_checkpoint
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.session import LearningSession, learner_path

# A small buffer, so that the FIFO wraps around within the run.
DQN = default_dqn_config().replace(learning_starts=8, batch_size=8, buffer_size=40)
STEPS = 15


def _episode(session: LearningSession) -> list[int]:
    """One episode on a seeded stream of wrenches (the same for the same episode index): the
    learner picks the actions and learns; returns them."""
    rng = np.random.default_rng(1000 + session.episodes)
    raw = rng.normal(0.0, 3.0, 6)
    actions, total = [], 0.0
    for k in range(STEPS):
        obs = session.state(raw)
        a = session.learner.act(obs)
        raw = raw + rng.normal(0.0, 1.0, 6) + 0.2 * a
        reward = -float(np.abs(raw[:2]).sum()) / 10.0
        session.learner.observe(obs, a, reward, session.state(raw), k == STEPS - 1 and a == 0)
        actions.append(a)
        total += reward
    session.end_episode(bool(actions[-1] == 0), total)
    return actions


def _session(path, seed: int = 4) -> LearningSession:
    return LearningSession(RRRLConfig(), DQN, path, seed=seed, episodes_planned=6)


def _run(path, episodes: int) -> list[list[int]]:
    s = _session(path)
    return [_episode(s) for _ in range(episodes)]


def _weights(path) -> dict[str, np.ndarray]:
    return {k: v.numpy() for k, v in load_checkpoint(path).state_dict.items()}


def test_a_resumed_run_goes_on_exactly_as_an_uninterrupted_one(tmp_path):
    whole = _run(tmp_path / "whole.pt", 6)
    cut = tmp_path / "cut.pt"
    first = _run(cut, 3)
    resumed = _session(cut)
    assert resumed.resumed_exactly and resumed.episodes == 3
    assert len(resumed.learner.buffer) == 40  # the wrapped-around buffer came back
    rest = [_episode(resumed) for _ in range(3)]
    assert first + rest == whole  # the same actions, episode by episode
    w_whole, w_cut = _weights(tmp_path / "whole.pt"), _weights(cut)
    assert all(np.array_equal(w_whole[k], w_cut[k]) for k in w_whole)
    online = load_checkpoint(cut).training["online"]
    assert online["resumed_from"] == 3 and online["resumed_exactly"] is True
    # the learner files agree too: buffer, priorities, optimiser moments
    a = torch.load(learner_path(tmp_path / "whole.pt"), weights_only=True)["state"]
    b = torch.load(learner_path(cut), weights_only=True)["state"]
    for key in ("obs", "actions", "priorities", "leaves"):
        assert torch.equal(a["buffer"][key], b["buffer"][key])
    moments_a = a["agent"]["optimizer"]["state"]
    moments_b = b["agent"]["optimizer"]["state"]
    assert all(torch.equal(moments_a[i]["exp_avg"], moments_b[i]["exp_avg"]) for i in moments_a)


def test_without_the_learner_file_the_run_resumes_from_the_network_alone(tmp_path, caplog):
    whole = _run(tmp_path / "whole.pt", 5)
    cut = tmp_path / "cut.pt"
    first = _run(cut, 3)
    learner_path(cut).unlink()
    with caplog.at_level(logging.WARNING):
        resumed = _session(cut)
    assert not resumed.resumed_exactly and "empty replay buffer" in caplog.text
    assert len(resumed.learner.buffer) == 0 and resumed.learner.step > 0
    rest = [_episode(resumed) for _ in range(2)]
    assert first + rest != whole  # what the learner file is for
    assert load_checkpoint(cut).training["online"]["resumed_exactly"] is False


def test_a_learner_file_out_of_step_with_the_checkpoint_is_not_used(tmp_path, caplog):
    cut = tmp_path / "cut.pt"
    s = _session(cut)
    _episode(s)
    shutil.copy(learner_path(cut), tmp_path / "after_one")
    _episode(s)
    shutil.copy(tmp_path / "after_one", learner_path(cut))  # a stop between the two writes
    with caplog.at_level(logging.WARNING):
        resumed = _session(cut)
    assert not resumed.resumed_exactly and "episode 1" in caplog.text
    assert resumed.episodes == 2


@pytest.mark.parametrize("content", [b"not a torch file", None])
def test_a_damaged_learner_file_is_an_error_that_names_it(tmp_path, content):
    cut = tmp_path / "cut.pt"
    _run(cut, 1)
    path = learner_path(cut)
    if content is None:  # a readable file of something else
        torch.save({"format": "something-else"}, path)
    else:
        path.write_bytes(content)
    before = path.read_bytes()
    with pytest.raises(ArtefactError, match="learner"):
        _session(cut)
    assert path.read_bytes() == before  # nothing is overwritten or lost


def test_a_learner_file_of_other_learner_settings_says_how_to_go_on(tmp_path):
    cut = tmp_path / "cut.pt"
    _run(cut, 1)
    other = DQN.replace(buffer_size=DQN.buffer_size + 1)
    with pytest.raises(ArtefactError, match="remove the file") as err:
        LearningSession(RRRLConfig(), other, cut, seed=4, episodes_planned=6)
    assert str(learner_path(cut)) in str(err.value) and "capacity" in str(err.value)


def test_the_state_is_saved_between_episodes_only(tmp_path):
    s = LearningSession(
        RRRLConfig(), DQN.replace(n_step=3), tmp_path / "n.pt", seed=1, episodes_planned=2
    )
    obs = s.state(np.zeros(6))
    s.learner.observe(obs, 1, -0.1, obs, False)
    with pytest.raises(ConfigError, match="between episodes"):
        s.learner.state_dict()
    s.end_episode(False, -0.1)  # flushes the chain, then saves
    assert learner_path(tmp_path / "n.pt").exists()


def test_resuming_with_other_learner_settings_is_said_and_not_called_exact(tmp_path, caplog):
    cut = tmp_path / "cut.pt"
    _run(cut, 2)
    with caplog.at_level(logging.WARNING):
        other = LearningSession(
            RRRLConfig(), DQN.replace(gamma=0.9), cut, seed=4, episodes_planned=6
        )
    assert not other.resumed_exactly and "gamma" in caplog.text
    assert len(other.learner.buffer) > 0  # the buffer still came back
    # the planned episodes set beta's schedule: they count under prioritized replay only
    per = tmp_path / "per.pt"
    LearningSession(RRRLConfig(), DQN.replace(per_alpha=0.6), per, seed=4, episodes_planned=6)
    s = LearningSession(RRRLConfig(), DQN.replace(per_alpha=0.6), per, seed=4, episodes_planned=6)
    _episode(s)
    again = LearningSession(
        RRRLConfig(), DQN.replace(per_alpha=0.6), per, seed=4, episodes_planned=6
    )
    assert again.resumed_exactly
    longer = LearningSession(
        RRRLConfig(), DQN.replace(per_alpha=0.6), per, seed=4, episodes_planned=9
    )
    assert not longer.resumed_exactly
    assert _session(cut).resumed_exactly  # uniform replay: a longer plan is still exact
    plan = LearningSession(RRRLConfig(), DQN, cut, seed=4, episodes_planned=9)
    assert plan.resumed_exactly
