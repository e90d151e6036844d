"""Proportional prioritized experience replay (Schaul et al., ICLR 2016), on a :class:`SumTree`.

A transition ``i`` with priority ``p_i = |δ_i| + ε`` is drawn with probability
``P(i) = p_i^α / Σ_k p_k^α`` and its loss is scaled by the importance weight
``w_i = (N · P(i))^-β / max_j w_j`` (the max over the sampled batch), with β annealed linearly
from ``beta_start`` to ``beta_end`` so the bias correction is complete at the end of training.

Demonstrations (DQfD, Hester et al. AAAI 2018) are added before any own transition with
``demo=True``: they take the first slots and are never overwritten (the FIFO cycles over the
slots after them), their priority gets the bonus ``demo_bonus`` on top of ``|δ| + ε`` so they
keep being replayed, and a batch says which of its samples are demonstrations.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from tendtree.skills.config_io import check_value
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.sumtree import SumTree

#: The paper's replay memory size [transitions].
DEFAULT_CAPACITY = 20_000


class Batch(NamedTuple):
    """A sampled minibatch; every field has the batch size B as first dimension."""

    obs: np.ndarray  # (B, obs_dim) float32, state s_t
    actions: np.ndarray  # (B,) int64, discrete action index a_t
    rewards: np.ndarray  # (B,) float32, r_t
    next_obs: np.ndarray  # (B, obs_dim) float32, state s_{t+1}
    dones: np.ndarray  # (B,) float32, 1 if s_{t+1} is terminal (no bootstrap)
    weights: np.ndarray  # (B,) float32, importance-sampling weights, max 1
    indices: np.ndarray  # (B,) int64, buffer slots, for update_priorities
    steps: np.ndarray | None = None  # (B,) float32, rewards k in r (n-step); None: all 1
    demo: np.ndarray | None = None  # (B,) float32, 1 for a demonstration; None: none


class PrioritizedReplayBuffer:
    """Fixed-size FIFO transition store with proportional prioritized, stratified sampling.

    New transitions get the largest priority seen so far, so each is replayed at least about
    once before its TD error is known. Sampling is stratified: the total priority mass is cut
    into B equal segments and one transition is drawn uniformly by mass inside each, which keeps
    the proportional marginals but lowers the variance of a batch.

    Args:
        obs_dim: size of one observation.
        capacity: number of transitions kept; the oldest is overwritten when full.
        alpha: priority exponent α (0 = uniform replay) [1].
        beta_start: importance-sampling exponent β at step 0 [1].
        beta_end: β reached after ``beta_steps`` steps and kept afterwards [1].
        beta_steps: number of steps over which β is annealed linearly [env steps].
        eps: constant ε added to |δ| so no transition gets zero probability [1].
        seed: seed of the buffer's own ``numpy.random.Generator``.
        demo_bonus: priority added to a demonstration's ``|δ| + ε`` (DQfD's ε_d) [1].
    """

    def __init__(
        self,
        obs_dim: int,
        capacity: int = DEFAULT_CAPACITY,
        alpha: float = 0.6,
        beta_start: float = 0.4,
        beta_end: float = 1.0,
        beta_steps: int = 10_000,
        eps: float = 1e-6,
        seed: int | np.random.SeedSequence = 0,
        demo_bonus: float = 1.0,
    ) -> None:
        sizes = (("obs_dim", obs_dim), ("capacity", capacity), ("beta_steps", beta_steps))
        for key, value in sizes:
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"replay {key} must be a positive integer, got {value!r}")
        for key, fraction in (("alpha", alpha), ("beta_start", beta_start), ("beta_end", beta_end)):
            check_value(f"replay {key}", fraction, bounds=(0.0, 1.0))
        check_value("replay eps", eps, positive=True)  # so that every priority is positive
        check_value("replay demo_bonus", demo_bonus, bounds=(0.0, None))
        self.demo_bonus = float(demo_bonus)
        self.obs_dim = obs_dim
        self.capacity = capacity
        self.alpha = float(alpha)
        self.beta_start = float(beta_start)
        self.beta_end = float(beta_end)
        self.beta_steps = beta_steps
        self.eps = float(eps)
        self._rng = np.random.default_rng(seed)
        self._tree = SumTree(capacity)
        self._obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self._next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self._actions = np.zeros(capacity, dtype=np.int64)
        self._rewards = np.zeros(capacity, dtype=np.float32)
        self._dones = np.zeros(capacity, dtype=np.float32)
        self._steps = np.ones(capacity, dtype=np.float32)
        self._demo = np.zeros(capacity, dtype=np.float32)
        self.n_demo = 0  # slots [0, n_demo) hold demonstrations, kept for good
        self._priorities = np.zeros(capacity, dtype=np.float64)  # raw, kept for inspection
        self._next = 0  # slot written by the next add()
        self._len = 0
        # Raw priority |δ| + ε (before the exponent α); 1 is the usual starting value.
        self._max_priority = 1.0

    def __len__(self) -> int:
        return self._len

    @property
    def max_priority(self) -> float:
        """Largest raw priority ``|δ| + ε`` seen so far (1 before any update)."""
        return self._max_priority

    def priorities(self) -> np.ndarray:
        """Raw priorities ``|δ| + ε`` of the stored transitions, in slot order (len,)."""
        return self._priorities[: self._len].copy()

    def probabilities(self) -> np.ndarray:
        """Sampling probability P(i) of each stored transition, in slot order (len,)."""
        return self._tree.values()[: self._len] / self._tree.total

    def beta_at(self, step: int) -> float:
        """Importance-sampling exponent β after ``step`` steps (linear, then constant)."""
        frac = min(max(step, 0) / self.beta_steps, 1.0)
        return self.beta_start + frac * (self.beta_end - self.beta_start)

    def add(
        self,
        obs: np.ndarray,
        action: int,
        reward: float,
        next_obs: np.ndarray,
        done: bool,
        steps: int = 1,
        demo: bool = False,
    ) -> int:
        """Store one transition with the maximal priority so far and return its slot.

        Args:
            obs: state s_t (obs_dim,).
            action: index of the action taken.
            reward: reward r_t.
            next_obs: state s_{t+1} (obs_dim,).
            done: True if s_{t+1} is terminal (the episode ended by success or failure, not by
                a time limit), which disables bootstrapping from it.
            steps: number k of rewards summed in ``reward`` (an n-step transition,
                :mod:`tendtree.skills.rrrl.nstep`); ``next_obs`` is then s_{t+k}.
            demo: a demonstration, kept for good; only before any own transition.

        Raises:
            ConfigError: a demonstration after own transitions, or one that would fill the
                buffer (no slot left for own transitions).
        """
        check_value("replay steps", steps, bounds=(1, None), integer=True)
        if demo:
            if self._len > self.n_demo:
                raise ConfigError("demonstrations go into the replay buffer before any own step")
            if self.n_demo + 1 >= self.capacity:
                raise ConfigError(
                    f"{self.n_demo + 1} demonstrations would fill the replay buffer "
                    f"(capacity {self.capacity}); keep them fewer than the capacity"
                )
            self.n_demo += 1
        slot = self._next
        self._obs[slot] = obs
        self._next_obs[slot] = next_obs
        self._actions[slot] = action
        self._rewards[slot] = reward
        self._dones[slot] = float(done)
        self._steps[slot] = steps
        self._demo[slot] = float(demo)
        priority = self._max_priority + (self.demo_bonus if demo else 0.0)
        self._priorities[slot] = priority
        self._tree.update(slot, priority**self.alpha)
        self._next = slot + 1 if slot + 1 < self.capacity else self.n_demo  # demos stay
        self._len = min(self._len + 1, self.capacity)
        return slot

    def sample(self, batch_size: int, beta: float) -> Batch:
        """Draw a stratified, priority-proportional minibatch (with replacement).

        Args:
            batch_size: number B of transitions.
            beta: importance-sampling exponent β in [0, 1], usually ``beta_at(step)``.
        """
        if self._len == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        total = self._tree.total
        segment = total / batch_size
        prefix = (np.arange(batch_size) + self._rng.random(batch_size)) * segment
        indices = np.asarray(self._tree.find(prefix), dtype=np.int64)
        probs = np.asarray(self._tree[indices]) / total
        weights = (self._len * probs) ** (-beta)
        weights /= weights.max()
        return Batch(
            obs=self._obs[indices].copy(),
            actions=self._actions[indices].copy(),
            rewards=self._rewards[indices].copy(),
            next_obs=self._next_obs[indices].copy(),
            dones=self._dones[indices].copy(),
            weights=weights.astype(np.float32),
            indices=indices,
            steps=self._steps[indices].copy(),
            demo=self._demo[indices].copy(),
        )

    def stored(self) -> Batch:
        """All stored transitions in slot order, with weights 1 (copies; for inspection)."""
        n = self._len
        return Batch(
            obs=self._obs[:n].copy(),
            actions=self._actions[:n].copy(),
            rewards=self._rewards[:n].copy(),
            next_obs=self._next_obs[:n].copy(),
            dones=self._dones[:n].copy(),
            weights=np.ones(n, dtype=np.float32),
            indices=np.arange(n, dtype=np.int64),
            steps=self._steps[:n].copy(),
            demo=self._demo[:n].copy(),
        )

    def state_dict(self) -> dict[str, Any]:
        """The buffer's whole state as numpy arrays and plain values: the stored
        transitions, their priorities and sum-tree leaves, the FIFO position, the largest
        priority and the sampling stream, so that a loaded buffer samples what this one would."""
        n = self._len
        return {
            "obs_dim": self.obs_dim,
            "capacity": self.capacity,
            "alpha": self.alpha,
            "len": n,
            "next": self._next,
            "n_demo": self.n_demo,
            "max_priority": self._max_priority,
            "obs": self._obs[:n].copy(),
            "next_obs": self._next_obs[:n].copy(),
            "actions": self._actions[:n].copy(),
            "rewards": self._rewards[:n].copy(),
            "dones": self._dones[:n].copy(),
            "steps": self._steps[:n].copy(),
            "demo": self._demo[:n].copy(),
            "priorities": self._priorities[:n].copy(),
            "leaves": self._tree.values()[:n],
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`'s state into this buffer (same size, capacity and α).

        Raises:
            ConfigError: a state of another buffer layout, or one that does not hold together.
        """
        for key in ("obs_dim", "capacity", "alpha"):
            if state.get(key) != getattr(self, key):
                raise ConfigError(
                    f"replay state has {key} {state.get(key)!r}, this buffer {getattr(self, key)!r}"
                )
        n = int(state["len"])
        arrays: dict[str, tuple[np.ndarray | None, tuple[int, ...]]] = {
            "obs": (self._obs, (n, self.obs_dim)),
            "next_obs": (self._next_obs, (n, self.obs_dim)),
            "actions": (self._actions, (n,)),
            "rewards": (self._rewards, (n,)),
            "dones": (self._dones, (n,)),
            "steps": (self._steps, (n,)),
            "demo": (self._demo, (n,)),
            "priorities": (self._priorities, (n,)),
            "leaves": (None, (n,)),
        }
        for key, (_, shape) in arrays.items():
            got = np.shape(state[key])
            if tuple(got) != shape:
                raise ConfigError(f"replay state {key} has shape {tuple(got)}, not {shape}")
        n_demo, nxt = int(state["n_demo"]), int(state["next"])
        if not (0 <= n_demo <= n <= self.capacity and n_demo <= nxt < self.capacity):
            raise ConfigError(f"replay state positions do not hold together: {n_demo=} {nxt=} {n=}")
        leaves = np.asarray(state["leaves"], dtype=np.float64)
        if not np.all(np.isfinite(leaves)) or np.any(leaves < 0):
            raise ConfigError("replay state priorities must be finite and >= 0")
        max_priority = float(state["max_priority"])
        if not (math.isfinite(max_priority) and max_priority > 0.0):
            raise ConfigError(
                f"replay state max_priority must be finite and > 0, got {max_priority}"
            )
        for key, (dest, _) in arrays.items():
            if dest is not None:
                dest[:] = 0 if key != "steps" else 1
                dest[:n] = np.asarray(state[key])
        self._tree = SumTree(self.capacity)
        if n:  # parents are sums of their children: the same tree as the one saved
            self._tree.update(np.arange(n, dtype=np.int64), leaves)
        self._len, self._next, self.n_demo = n, nxt, n_demo
        self._max_priority = max_priority
        self._rng.bit_generator.state = state["rng"]

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set the priorities of sampled transitions to ``|δ| + ε`` (+ the demonstration bonus).

        Args:
            indices: slots from :attr:`Batch.indices` (B,).
            td_errors: TD errors δ of those transitions (B,).
        """
        td = np.abs(np.asarray(td_errors, dtype=np.float64))
        if td.shape != np.shape(indices):
            raise ValueError(f"td_errors shape {td.shape} != indices shape {np.shape(indices)}")
        if not np.all(np.isfinite(td)):
            raise ValueError("TD errors must be finite (diverging Q-network?)")
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self._len):
            raise IndexError(f"replay slots must be in [0, {self._len}), got {indices}")
        priorities = td + self.eps + self.demo_bonus * self._demo[idx]
        self._priorities[idx] = priorities
        self._tree.update(idx, priorities**self.alpha)
        # New own transitions start at the largest |δ| + ε, without the demonstrations' bonus.
        self._max_priority = max(self._max_priority, float((td + self.eps).max(initial=0.0)))
