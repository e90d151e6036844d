"""n-step returns: folding the last n steps of one episode into one replay transition.

A stored transition ``(s_t, a_t, R, s_{t+k}, done, k)`` with ``R = Σ_{i<k} γ^i r_{t+i}`` is
bootstrapped as ``y = R + γ^k (1 − done) Q_target(s_{t+k}, ·)`` (Sutton & Barto 7.1; Rainbow,
Hessel et al. 2018). With n = 1 it is the ordinary one-step transition. ``k`` is n except at
the end of a chain:

- the search ended for good (``terminated``): every pending transition is emitted with
  ``done = 1`` and as many rewards as remained, so none bootstraps from the terminal state;
- the episode was cut (k_max, an operator stop) or the RL policy stopped acting (α = 0, π_H
  moves, and its motion is not one of the actions): the pending transitions are emitted with
  ``k < n`` and bootstrap from the last state the chain reached.

A chain never spans two episodes or a π_H step, so every reward in ``R`` followed an action of
the policy being learned from the state it was taken in.
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

import numpy as np

from tendtree.skills.config_io import check_value


class NStepTransition(NamedTuple):
    """One replay transition of up to n steps."""

    obs: np.ndarray  # (obs_dim,) state s_t
    action: int  # a_t
    reward: float  # R = Σ_{i<k} γ^i r_{t+i}
    next_obs: np.ndarray  # (obs_dim,) state s_{t+k}
    done: bool  # s_{t+k} is terminal: no bootstrap
    steps: int  # k, the number of rewards in R: bootstrap with γ^k


class NStepAccumulator:
    """The pending one-step transitions of the current chain, emitted as n-step ones.

    Args:
        n: the number of steps n >= 1 (1: every transition is emitted as it comes).
        gamma: discount factor γ used inside ``R`` [1].
    """

    def __init__(self, n: int, gamma: float) -> None:
        check_value("n_step", n, bounds=(1, None), integer=True)
        check_value("gamma", gamma, bounds=(0.0, 1.0))
        self.n = int(n)
        self.gamma = float(gamma)
        self._pending: deque[tuple[np.ndarray, int, float, np.ndarray]] = deque()

    def __len__(self) -> int:
        return len(self._pending)

    def push(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> list[NStepTransition]:
        """Add one step of the chain; returns the transitions it completes (oldest first).

        Without ``terminated`` that is the n-step transition of the step n − 1 back, once n
        steps are pending; with it, every pending transition, each ending at the terminal state.
        """
        self._pending.append((obs, int(action), float(reward), next_obs))
        if terminated:
            return self._drain(done=True)
        if len(self._pending) < self.n:
            return []
        out = self._fold(done=False)
        self._pending.popleft()
        return [out]

    def flush(self) -> list[NStepTransition]:
        """End the chain without a terminal state (truncation or α = 0): the pending transitions,
        each bootstrapping from the chain's last state with ``k < n``."""
        return self._drain(done=False)

    def _fold(self, done: bool) -> NStepTransition:
        obs, action = self._pending[0][0], self._pending[0][1]
        ret = sum(self.gamma**i * step[2] for i, step in enumerate(self._pending))
        return NStepTransition(obs, action, ret, self._pending[-1][3], done, len(self._pending))

    def _drain(self, done: bool) -> list[NStepTransition]:
        out = []
        while self._pending:
            out.append(self._fold(done))
            self._pending.popleft()
        return out
