"""Demonstrations for the learner (DQfD, Hester et al. AAAI 2018): the recorded steps and the
large-margin loss that makes the demonstrated action the greedy one.

A demonstrator (in simulation, :func:`tendtree.sim.oracle_demos.collect_demonstrations`) records
searches as :class:`DemoStep` s. :meth:`tendtree.skills.rrrl.learner.Learner.add_demonstrations`
puts them into the replay buffer for good (as n-step transitions when ``n_step`` > 1, with the
same chain rules as the learner's own steps), and every update adds, for the demonstration
samples of the batch, ``λ_E · J_E`` with

    J_E = max_a [Q(s, a) + l(a_E, a)] − Q(s, a_E),   l(a_E, a) = margin if a ≠ a_E else 0,

which is zero once ``Q(s, a_E)`` beats every other action by the margin. The TD loss alone would
only value the demonstrated actions; the margin also pushes the actions never demonstrated in
that state below them, which a few hundred transitions cannot do through bootstrapping.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class DemoStep(NamedTuple):
    """One recorded step of a demonstration (raw, un-normalised states)."""

    obs: np.ndarray  # (state_size,) state s_t
    action: int  # the demonstrated action a_E
    reward: float  # r_t
    next_obs: np.ndarray  # (state_size,) state s_{t+1}
    terminated: bool  # the search ended for good at s_{t+1}
    last: bool  # the demonstration's last step (terminated, or cut at k_max)
    alpha: int = 1  # 0: π_H moved (not stored, it ends the n-step chain)


def margin_loss(q: torch.Tensor, expert_actions: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's supervised loss ``max_a [Q(s, a) + l(a_E, a)] − Q(s, a_E)`` per sample (B,).

    Args:
        q: online Q-values (B, n_actions).
        expert_actions: demonstrated actions a_E (B,) int64.
        margin: l for every action other than a_E [reward].
    """
    a_e = expert_actions.long().unsqueeze(1)  # (B, 1)
    margins = torch.full_like(q, float(margin)).scatter(1, a_e, 0.0)
    return (q + margins).max(dim=1).values - q.gather(1, a_e).squeeze(1)
