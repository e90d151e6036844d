"""The prioritized replay buffer's saved state (the learner file's buffer): a round trip samples
what the original would, and a state that does not hold together is refused."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.replay import PrioritizedReplayBuffer


def _filled(n: int = 15, capacity: int = 10) -> PrioritizedReplayBuffer:
    buf = PrioritizedReplayBuffer(obs_dim=2, capacity=capacity, seed=3)
    rng = np.random.default_rng(0)
    for i in range(n):  # more than the capacity: the FIFO has wrapped
        buf.add(rng.normal(size=2), i % 4, float(i), rng.normal(size=2), i % 5 == 0)
    buf.update_priorities(np.arange(4), np.array([0.1, 2.0, 0.5, 3.0]))
    return buf


def test_a_loaded_buffer_samples_what_the_saved_one_would():
    saved = _filled()
    loaded = PrioritizedReplayBuffer(obs_dim=2, capacity=10, seed=99)
    loaded.load_state_dict(saved.state_dict())
    assert len(loaded) == len(saved) and loaded.max_priority == saved.max_priority
    a, b = saved.sample(6, beta=0.4), loaded.sample(6, beta=0.4)
    for field in a._fields:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("capacity", 20, "capacity"),
        ("next", 10, "positions"),
        ("leaves", None, "finite"),
        ("max_priority", float("nan"), "max_priority"),
        ("max_priority", 0.0, "max_priority"),
    ],
)
def test_a_state_that_does_not_hold_together_is_refused(key, value, match):
    state = _filled().state_dict()
    if key == "leaves":
        state["leaves"] = state["leaves"].copy()
        state["leaves"][2] = np.nan
    else:
        state[key] = value
    with pytest.raises(ConfigError, match=match):
        PrioritizedReplayBuffer(obs_dim=2, capacity=10).load_state_dict(state)
