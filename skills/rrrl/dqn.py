"""Double DQN for the RRRL policy: the Q-network, its configuration and the agent.

The algorithm, top to bottom (van Hasselt et al. 2016, with proportional prioritized replay,
Schaul et al. 2016; the paper's Algorithm 1):

1. act ε-greedily on the online network ``Q``;
2. after ``learning_starts`` stored transitions, ``updates_per_step`` (C1) times per env step:
   sample a prioritized batch, build the Double-DQN target
   ``a* = argmax_a Q(s', a)``, ``y = r + γ (1 − done) Q_target(s', a*)`` (with n-step
   transitions ``r`` sums k rewards and the bootstrap is discounted by ``γ^k``),
   minimise the IS-weighted Huber loss of ``Q(s, a) − y`` and give the batch its new priorities
   ``|y − Q(s, a)| + ε``;
3. every ``target_sync_steps`` (C2) env steps, copy ``Q`` into ``Q_target``.

Choosing ``a*`` with the online network but valuing it with the target network removes most of
the over-estimation of ``max_a Q_target(s', a)``. The loop itself lives in
:mod:`tendtree.skills.rrrl.trainer`; this module holds the pieces.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from tendtree.skills.config_io import Config, check_value, field
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.demonstrations import margin_loss
from tendtree.skills.rrrl.replay import Batch


@dataclass
class DQNConfig(Config):
    """Hyper-parameters of the Double DQN learner (paper values where the paper gives them).

    Every field is validated on construction; a bad value raises ConfigError naming the field.
    """

    lr: float = field(5e-4, "Adam learning rate [1/update].", positive=True)
    gamma: float = field(
        0.5,
        "discount factor γ; paper 0.5, an effective horizon of ~2 steps [1].",
        bounds=(0.0, 1.0),
    )
    batch_size: int = field(64, "minibatch size, paper P_batch [transitions].", bounds=(1, None))
    buffer_size: int = field(
        20_000, "replay capacity, paper P_replay [transitions].", bounds=(1, None)
    )
    learning_starts: int = field(
        128,
        "stored transitions before the first update [transitions]; a paper run has at most "
        "200 x 50 = 10 000, so cleanrl's 10 000 would never train.",
        bounds=(1, None),
    )
    updates_per_step: int = field(
        1, "C1: gradient updates per env step once learning [1/step].", bounds=(1, None)
    )
    target_sync_steps: int = field(
        100, "C2: period of the target-network copy [env steps].", bounds=(1, None)
    )
    epsilon_start: float = field(1.0, "exploration rate ε at step 0 [1].", bounds=(0.0, 1.0))
    epsilon_end: float = field(
        0.05, "exploration rate ε after the decay, kept afterwards [1].", bounds=(0.0, 1.0)
    )
    epsilon_decay_steps: int = field(
        2_000, "length of the linear ε decay [env steps].", bounds=(1, None)
    )
    huber_delta: float = field(
        1.0, "Huber loss threshold between quadratic and linear [reward].", positive=True
    )
    max_grad_norm: float = field(
        10.0, "gradient clipping of the global L2 norm [1].", positive=True
    )
    hidden_sizes: tuple[int, int] = field(
        (64, 64), "widths of the two hidden ReLU layers [units].", bounds=(1, None)
    )
    per_alpha: float = field(
        0.6, "prioritized replay exponent α (Schaul 2016, proportional) [1].", bounds=(0.0, 1.0)
    )
    per_beta_start: float = field(
        0.4, "importance-sampling exponent β at step 0 [1].", bounds=(0.0, 1.0)
    )
    per_beta_end: float = field(
        1.0, "β at the end of training, annealed linearly [1].", bounds=(0.0, 1.0)
    )
    per_eps: float = field(
        1e-6, "ε added to |δ| so every priority is positive [reward].", positive=True
    )
    n_step: int = field(
        1,
        "n of the n-step returns (tendtree.skills.rrrl.nstep): rewards summed per stored "
        "transition before bootstrapping with γ^n; 1 = the paper's one-step target [steps].",
        bounds=(1, 50),
    )
    double_q: bool = field(
        True,
        "Double-DQN target (the online network picks a*, the target network values it); "
        "False: the plain DQN target max_a Q_target(s', a).",
    )
    demo_loss_weight: float = field(
        1.0,
        "λ_E: weight of the large-margin loss on demonstration samples "
        "(tendtree.skills.rrrl.demonstrations; only with demonstrations given) [1].",
        bounds=(0.0, None),
    )
    demo_margin: float = field(
        0.8, "DQfD's margin l(a_E, a) for the actions not demonstrated [reward].", positive=True
    )
    demo_priority_bonus: float = field(
        1.0, "DQfD's ε_d: priority added to a demonstration's |δ| + ε [reward].", bounds=(0.0, None)
    )
    demo_pretrain_updates: int = field(
        500,
        "gradient updates on the demonstrations alone before the first own step [updates].",
        bounds=(0, None),
    )

    def __post_init__(self) -> None:
        if isinstance(self.hidden_sizes, list):
            self.hidden_sizes = tuple(self.hidden_sizes)
        super().__post_init__()

    def check(self) -> None:
        if not isinstance(self.hidden_sizes, tuple) or len(self.hidden_sizes) != 2:
            raise self.error("hidden_sizes", f"must have 2 entries, got {self.hidden_sizes!r}")
        if any(isinstance(w, bool) or not isinstance(w, int) for w in self.hidden_sizes):
            raise self.error("hidden_sizes", f"must be integers, got {self.hidden_sizes!r}")
        if self.learning_starts > self.buffer_size:
            raise self.error(
                "learning_starts",
                f"({self.learning_starts}) must not exceed buffer_size ({self.buffer_size}): "
                "the buffer could never hold enough transitions",
            )

    def epsilon_at(self, step: int) -> float:
        """ε after ``step`` env steps: linear from ``epsilon_start`` to ``epsilon_end``."""
        frac = min(max(step, 0) / self.epsilon_decay_steps, 1.0)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)


@torch.no_grad()
def clip_grad_norm(params: tuple[torch.Tensor, ...], max_norm: float) -> None:
    """Scale the gradients of ``params`` so that their global L2 norm is at most ``max_norm``.

    The operations of ``torch.nn.utils.clip_grad_norm_`` on CPU tensors of one dtype (the norm
    of the per-tensor norms, ``min(max_norm / (norm + 1e-6), 1)`` applied with foreach ops),
    the same bits, without its grouping of the tensors by device and dtype at every call.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    total = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
    torch._foreach_mul_(grads, torch.clamp(float(max_norm) / (total + 1e-6), max=1.0))


class QNetwork(nn.Module):
    """MLP ``state → Q(state, ·)``: two hidden ReLU layers, one linear output per action.

    Args:
        state_size: size of the (normalised) state, 6 for the wrench.
        n_actions: number of discrete actions.
        hidden_sizes: widths of the hidden layers.
    """

    def __init__(
        self, state_size: int = 6, n_actions: int = 4, hidden_sizes: tuple[int, ...] = (64, 64)
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = state_size
        for h in hidden_sizes:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, n_actions))
        self.net = nn.Sequential(*layers)
        self._linears = tuple(m for m in layers if isinstance(m, nn.Linear))
        self.state_size = state_size
        self.n_actions = n_actions
        self.hidden_sizes = tuple(hidden_sizes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Q-values (B, n_actions) of states (B, state_size)."""
        # the Sequential's linear and ReLU ops called directly: the same ops (the same bits)
        # without a module call per layer, which cost 40 % of a forward pass on these sizes
        *hidden, out = self._linears
        for layer in hidden:
            x = torch.relu(F.linear(x, layer.weight, layer.bias))
        return F.linear(x, out.weight, out.bias)


class DoubleDQN:
    """Double DQN agent: online and target Q-networks, Adam, the weighted Huber update.

    Network initialisation is seeded with ``seed`` without touching torch's global RNG state
    (``torch.random.fork_rng``), so two agents with the same seed start from the same weights.
    On CPU every operation used here is deterministic; run with ``torch.set_num_threads(1)`` (the
    trainer does) for bit-identical results across machines with other core counts.

    Args:
        state_size: size of the state the networks see.
        n_actions: number of discrete actions.
        config: hyper-parameters.
        seed: seed of the network initialisation.
    """

    def __init__(
        self, state_size: int, n_actions: int, config: DQNConfig | None = None, seed: int = 0
    ) -> None:
        check_value("state_size", state_size, bounds=(1, None), integer=True)
        check_value("n_actions", n_actions, bounds=(2, None), integer=True)
        self.config = config if config is not None else DQNConfig()
        self.state_size = state_size
        self.n_actions = n_actions
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.q_network = QNetwork(state_size, n_actions, self.config.hidden_sizes)
            # Its random init is overwritten below, but it would still draw from torch's RNG.
            self.target_network = QNetwork(state_size, n_actions, self.config.hidden_sizes)
        self.target_network.load_state_dict(self.q_network.state_dict())
        self.target_network.requires_grad_(False)
        # foreach: the per-tensor Adam's ops, each applied to the same tensors (the same bits),
        # in a few calls instead of a Python loop over the six tensors
        self._params = tuple(self.q_network.parameters())
        self.optimizer = torch.optim.Adam(self._params, lr=self.config.lr, foreach=True)
        self.n_updates = 0
        self.last_loss = float("nan")

    @torch.no_grad()
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Online Q-values (n_actions,) of one state (state_size,), or (B, n) of a batch."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        q = self.q_network(x.reshape(-1, self.state_size))
        return q.numpy().reshape(*x.shape[:-1], self.n_actions)

    def greedy(self, obs: np.ndarray) -> int:
        """Index of the action with the largest online Q-value (the first one on ties)."""
        return int(np.argmax(self.q_values(obs)))

    def act(self, obs: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
        """ε-greedy action: uniform with probability ``epsilon``, greedy otherwise.

        The uniform draw is made at every call, so the random stream (and therefore a seeded
        run) does not depend on the network's answers.
        """
        explore = rng.random() < epsilon
        random_action = int(rng.integers(self.n_actions))
        return random_action if explore else self.greedy(obs)

    @torch.no_grad()
    def td_target(
        self,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        dones: torch.Tensor,
        steps: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Double-DQN target ``y = r + γ^k (1 − done) Q_target(s', argmax_a Q(s', a))`` (B,).

        ``steps`` holds k, the rewards summed in ``r`` (n-step transitions; None: k = 1). With
        ``double_q`` off the bootstrap is ``max_a Q_target(s', a)``.
        """
        target_q = self.target_network(next_obs)  # (B, n_actions)
        if self.config.double_q:
            best_actions = self.q_network(next_obs).argmax(dim=1, keepdim=True)  # (B, 1)
            next_q = target_q.gather(1, best_actions).squeeze(1)  # (B,)
        else:
            next_q = target_q.max(dim=1).values
        gamma = self.config.gamma
        discount = gamma if steps is None else gamma**steps
        return rewards + discount * (1.0 - dones) * next_q

    def update(self, batch: Batch) -> np.ndarray:
        """One gradient step on ``batch``; returns its TD errors ``y − Q(s, a)`` before the step.

        The Huber loss of each transition is multiplied by its importance weight, which undoes
        the bias of prioritized sampling as β → 1. Demonstration samples add ``λ_E · J_E``
        (:func:`tendtree.skills.rrrl.demonstrations.margin_loss`).
        """
        obs = torch.as_tensor(batch.obs, dtype=torch.float32)
        actions = torch.as_tensor(batch.actions, dtype=torch.int64)
        rewards = torch.as_tensor(batch.rewards, dtype=torch.float32)
        next_obs = torch.as_tensor(batch.next_obs, dtype=torch.float32)
        dones = torch.as_tensor(batch.dones, dtype=torch.float32)
        weights = torch.as_tensor(batch.weights, dtype=torch.float32)
        steps = None if batch.steps is None else torch.as_tensor(batch.steps, dtype=torch.float32)

        target = self.td_target(rewards, next_obs, dones, steps)
        q_all = self.q_network(obs)  # (B, n_actions)
        q_taken = q_all.gather(1, actions.unsqueeze(1)).squeeze(1)  # (B,)
        per_sample = F.huber_loss(q_taken, target, reduction="none", delta=self.config.huber_delta)
        if batch.demo is not None and self.config.demo_loss_weight > 0 and batch.demo.any():
            demo = torch.as_tensor(batch.demo, dtype=torch.float32)
            j_e = margin_loss(q_all, actions, self.config.demo_margin)
            per_sample = per_sample + self.config.demo_loss_weight * demo * j_e
        loss = (weights * per_sample).mean()

        for p in self._params:  # what optimizer.zero_grad() does, without its wrappers
            p.grad = None
        loss.backward()
        clip_grad_norm(self._params, self.config.max_grad_norm)
        self.optimizer.step()
        self.n_updates += 1
        self.last_loss = float(loss.item())
        return (target - q_taken).detach().numpy().astype(np.float64)

    def training_state(self) -> dict[str, Any]:
        """What a resumed run needs to go on exactly: both networks, the optimiser's moments
        and step counts, the update count (tensors are copies)."""
        return {
            "q_network": {k: v.detach().clone() for k, v in self.q_network.state_dict().items()},
            "target_network": {
                k: v.detach().clone() for k, v in self.target_network.state_dict().items()
            },
            "optimizer": copy.deepcopy(self.optimizer.state_dict()),
            "n_updates": self.n_updates,
        }

    def load_training_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`training_state`'s state (networks of this shape).

        Raises:
            ConfigError: networks or an optimiser state that do not fit this agent.
        """
        try:
            self.q_network.load_state_dict(dict(state["q_network"]))
            self.target_network.load_state_dict(dict(state["target_network"]))
            self.optimizer.load_state_dict(dict(state["optimizer"]))
        except (KeyError, RuntimeError, ValueError) as e:
            raise ConfigError(f"the saved learner state does not fit this agent: {e}") from e
        for group in self.optimizer.param_groups:  # the config's rate, not the saved one
            group["lr"] = self.config.lr
        self.n_updates = int(state["n_updates"])

    def sync_target(self) -> None:
        """Copy the online weights into the target network (hard update, τ = 1)."""
        self.target_network.load_state_dict(self.q_network.state_dict())
