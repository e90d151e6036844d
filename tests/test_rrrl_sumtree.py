"""Sum tree and proportional prioritized replay: sums, prefix search, sampling, weights."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.replay import PrioritizedReplayBuffer
from tendtree.skills.rrrl.sumtree import SumTree

# ---------------------------------------------------------------------------------- sum tree


def test_total_after_updates_and_overwrites() -> None:
    tree = SumTree(5)  # not a power of two
    tree.update(np.array([0, 1, 2, 3, 4]), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    assert tree.total == 15.0
    tree.update(2, 10.0)
    assert tree.total == 22.0
    tree.update(np.array([0, 4]), 0.0)
    assert tree.total == 16.0
    np.testing.assert_array_equal(tree.values(), [0.0, 2.0, 10.0, 4.0, 0.0])
    assert tree[3] == 4.0


def test_random_updates_match_a_flat_reference() -> None:
    rng = np.random.default_rng(0)
    tree = SumTree(37)
    ref = np.zeros(37)
    for _ in range(200):
        idx = rng.integers(0, 37, size=int(rng.integers(1, 9)))  # repeats allowed
        vals = rng.uniform(0.0, 3.0, size=idx.size)
        tree.update(idx, vals)
        ref[idx] = vals  # numpy fancy assignment: the last of repeated indices wins, as in update
    np.testing.assert_allclose(tree.values(), ref, rtol=0, atol=0)
    assert tree.total == pytest.approx(ref.sum(), rel=1e-12)
    # find() inverts the cumulative sum over leaf order.
    prefixes = rng.uniform(0.0, ref.sum(), size=1000)
    expected = np.searchsorted(np.cumsum(ref), prefixes, side="right")
    np.testing.assert_array_equal(tree.find(prefixes), expected)


def test_prefix_find_golden_values() -> None:
    tree = SumTree(6)
    tree.update(np.arange(4), np.array([1.0, 0.0, 2.0, 3.0]))  # leaves 4, 5 stay 0
    assert tree.find(0.0) == 0
    assert tree.find(0.999) == 0
    assert tree.find(1.0) == 2  # the zero-valued leaf 1 is never returned
    assert tree.find(2.5) == 2
    assert tree.find(3.0) == 3
    assert tree.find(5.999) == 3
    # At or past the total (rounding in u * total): the last positive leaf, not padding.
    assert tree.find(6.0) == 3
    assert tree.find(1e9) == 3
    np.testing.assert_array_equal(tree.find(np.array([[0.5, 1.5], [3.5, 6.0]])), [[0, 2], [3, 3]])


def test_capacity_one() -> None:
    tree = SumTree(1)
    tree.update(0, 2.5)
    assert tree.total == 2.5
    assert tree.find(1.0) == 0


def test_sum_tree_rejects_bad_input() -> None:
    with pytest.raises(ConfigError, match="capacity"):
        SumTree(0)
    tree = SumTree(4)
    with pytest.raises(ValueError, match="empty"):
        tree.find(0.0)
    with pytest.raises(ValueError, match=">= 0"):
        tree.update(1, -1.0)
    with pytest.raises(ValueError, match="finite"):
        tree.update(1, np.nan)
    with pytest.raises(IndexError):
        tree.update(4, 1.0)


# ---------------------------------------------------------------------------- replay buffer


def _filled(priorities: np.ndarray, alpha: float = 0.6, seed: int = 0) -> PrioritizedReplayBuffer:
    """Buffer holding one transition per priority, with raw priority ``p`` (so |δ| = p − ε)."""
    buf = PrioritizedReplayBuffer(obs_dim=2, capacity=100, alpha=alpha, seed=seed)
    for i in range(len(priorities)):
        buf.add(np.array([i, 0.0]), i % 4, float(i), np.array([i, 1.0]), False)
    buf.update_priorities(np.arange(len(priorities)), priorities - buf.eps)
    return buf


def test_new_transitions_get_the_max_priority_so_far() -> None:
    buf = PrioritizedReplayBuffer(obs_dim=2, capacity=10)
    for _ in range(3):
        buf.add(np.zeros(2), 0, 0.0, np.zeros(2), False)
    np.testing.assert_array_equal(buf.priorities(), [1.0, 1.0, 1.0])  # no TD error known yet
    buf.update_priorities(np.array([0, 1, 2]), np.array([0.5, -3.0, 0.1]))  # |δ| + ε
    np.testing.assert_allclose(buf.priorities(), [0.5 + 1e-6, 3.0 + 1e-6, 0.1 + 1e-6])
    slot = buf.add(np.zeros(2), 0, 0.0, np.zeros(2), False)
    assert slot == 3
    assert buf.priorities()[3] == pytest.approx(3.0 + 1e-6)
    # The max is the largest ever seen, even after that transition's priority drops.
    buf.update_priorities(np.array([1, 3]), np.array([0.2, 0.2]))
    buf.add(np.zeros(2), 0, 0.0, np.zeros(2), False)
    assert buf.priorities()[4] == pytest.approx(3.0 + 1e-6)
    p = buf.priorities() ** 0.6
    np.testing.assert_allclose(buf.probabilities(), p / p.sum())


def test_sampling_frequencies_are_proportional_to_priority_power_alpha() -> None:
    priorities = np.array([0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0])
    buf = _filled(priorities, alpha=0.6, seed=1)
    counts = np.zeros(len(priorities))
    for _ in range(2000):
        counts += np.bincount(buf.sample(64, beta=0.4).indices, minlength=len(priorities))
    n = counts.sum()

    def chi2(alpha: float) -> float:
        expected = n * priorities**alpha / np.sum(priorities**alpha)
        return float(np.sum((counts - expected) ** 2 / expected))

    # 7 degrees of freedom: 24.32 is the 0.1 % critical value. Stratification only lowers the
    # variance, so the test is conservative for the right law and still rejects a wrong α.
    assert chi2(0.6) < 24.32
    assert chi2(1.0) > 1000.0
    assert chi2(0.0) > 1000.0


def test_stratified_sampling_covers_equal_mass_segments() -> None:
    buf = _filled(np.ones(64))
    # 64 strata over 64 equal priorities: each transition is drawn exactly once.
    np.testing.assert_array_equal(np.sort(buf.sample(64, beta=0.4).indices), np.arange(64))


def test_importance_weights_max_one_and_ordering() -> None:
    priorities = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    buf = _filled(priorities, seed=2)
    probs = buf.probabilities()
    for beta in (0.4, 0.7, 1.0):
        batch = buf.sample(32, beta=beta)
        assert batch.weights.max() == pytest.approx(1.0)
        raw = (len(buf) * probs[batch.indices]) ** -beta
        np.testing.assert_allclose(batch.weights, raw / raw.max(), rtol=1e-6)
        # A more likely transition gets a smaller weight.
        order = np.argsort(probs[batch.indices], kind="stable")
        assert np.all(np.diff(batch.weights[order]) <= 1e-7)
        assert batch.weights.min() < 0.9
    assert np.all(buf.sample(32, beta=0.0).weights == 1.0)


def test_beta_is_annealed_linearly() -> None:
    buf = PrioritizedReplayBuffer(obs_dim=2, beta_steps=1000)
    assert buf.beta_at(0) == pytest.approx(0.4)
    assert buf.beta_at(500) == pytest.approx(0.7)
    assert buf.beta_at(1000) == pytest.approx(1.0)
    assert buf.beta_at(5000) == pytest.approx(1.0)


def test_batch_content_and_fifo_overwrite() -> None:
    buf = PrioritizedReplayBuffer(obs_dim=2, capacity=4)
    for i in range(6):
        buf.add(np.array([i, -i]), i % 3, 10.0 * i, np.array([i + 1, 0]), i == 5)
    assert len(buf) == 4
    stored = buf.stored()
    # Slots 0 and 1 were overwritten by transitions 4 and 5.
    np.testing.assert_array_equal(stored.obs[:, 0], [4, 5, 2, 3])
    np.testing.assert_array_equal(stored.rewards, [40.0, 50.0, 20.0, 30.0])
    np.testing.assert_array_equal(stored.dones, [0.0, 1.0, 0.0, 0.0])
    batch = buf.sample(16, beta=0.4)
    assert batch.obs.shape == (16, 2) and batch.obs.dtype == np.float32
    np.testing.assert_array_equal(batch.rewards, 10.0 * batch.obs[:, 0])
    np.testing.assert_array_equal(batch.actions, batch.obs[:, 0].astype(int) % 3)


def test_same_seed_same_samples() -> None:
    a, b, c = (_filled(np.arange(1.0, 20.0), seed=s) for s in (5, 5, 6))
    ia, ib, ic = (buf.sample(64, beta=0.4).indices for buf in (a, b, c))
    np.testing.assert_array_equal(ia, ib)
    assert not np.array_equal(ia, ic)


def test_replay_rejects_bad_input() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        PrioritizedReplayBuffer(obs_dim=2, alpha=1.5)
    with pytest.raises(ConfigError, match="eps"):
        PrioritizedReplayBuffer(obs_dim=2, eps=0.0)
    with pytest.raises(ConfigError, match="capacity"):
        PrioritizedReplayBuffer(obs_dim=2, capacity=0)
    buf = PrioritizedReplayBuffer(obs_dim=2)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4, beta=0.4)
    buf.add(np.zeros(2), 0, 0.0, np.zeros(2), False)
    with pytest.raises(ValueError, match="finite"):
        buf.update_priorities(np.array([0]), np.array([np.nan]))
    with pytest.raises(IndexError):
        buf.update_priorities(np.array([1]), np.array([1.0]))
