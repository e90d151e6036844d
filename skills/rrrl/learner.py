"""The learner of Algorithm 1 as an object driven one step at a time: act, then observe.

:func:`tendtree.skills.rrrl.trainer.train` runs it over a gymnasium environment; a
behaviour-tree leaf that learns on a robot (:mod:`tendtree.behaviours.rrrl_learn`) drives it
from inside its ticks. Both then follow the same rules: ε-greedy actions on the step counter's
schedule, only α = 1 transitions stored (π_H's motion is not one of the actions), C1 gradient
updates per step once ``learning_starts`` transitions are stored, a target sync every C2 steps.
With ``n_step`` > 1 the transitions go through an :class:`NStepAccumulator` first; a driver
calls :meth:`Learner.end_episode` when an episode is cut (k_max, a stop), so that no chain spans
two episodes.

The seed is split into three independent streams (network initialisation, ε-greedy choices,
replay sampling), so a seeded run repeats exactly.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import torch

from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.demonstrations import DemoStep
from tendtree.skills.rrrl.dqn import DoubleDQN, DQNConfig
from tendtree.skills.rrrl.nstep import NStepAccumulator, NStepTransition
from tendtree.skills.rrrl.replay import PrioritizedReplayBuffer


class Learner:
    """Double DQN with prioritized replay, one env step at a time.

    Args:
        state_size: size of the (normalised) state.
        n_actions: number of discrete actions.
        config: hyper-parameters.
        seed: seed of the run.
        beta_steps: env steps over which the importance-sampling β is annealed.
        init_network: Q-network weights to start from (fine-tuning or resuming); None: a
            seeded random start.
        start_step: env steps already taken (resuming: ε and β continue their schedules).

    Raises:
        ConfigError: ``init_network`` that does not fit the network.
    """

    def __init__(
        self,
        state_size: int,
        n_actions: int,
        config: DQNConfig,
        seed: int,
        beta_steps: int,
        *,
        init_network: Mapping[str, torch.Tensor] | None = None,
        start_step: int = 0,
    ) -> None:
        agent_seed, action_seed, replay_seed = np.random.SeedSequence(seed).spawn(3)
        self.config = config
        self.rng = np.random.default_rng(action_seed)
        self.agent = DoubleDQN(
            state_size,
            n_actions,
            config,
            seed=int(agent_seed.generate_state(1)[0] & 0x7FFFFFFF),
        )
        self.buffer = PrioritizedReplayBuffer(
            state_size,
            capacity=config.buffer_size,
            alpha=config.per_alpha,
            beta_start=config.per_beta_start,
            beta_end=config.per_beta_end,
            beta_steps=beta_steps,
            eps=config.per_eps,
            seed=replay_seed,
            demo_bonus=config.demo_priority_bonus,
        )
        if init_network is not None:
            try:
                self.agent.q_network.load_state_dict(dict(init_network))
            except RuntimeError as e:
                raise ConfigError(
                    f"the initial network does not fit a {state_size}-input, "
                    f"{config.hidden_sizes} hidden, {n_actions}-action Q-network: {e}"
                ) from e
            self.agent.sync_target()
        self.nstep = NStepAccumulator(config.n_step, config.gamma)
        self.step = int(start_step)  # env steps so far: drives ε, β, C1 updates and C2 syncs
        self.epsilon = config.epsilon_at(self.step)

    def act(self, obs: np.ndarray) -> int:
        """The ε-greedy action for ``obs`` at the current step."""
        self.epsilon = self.config.epsilon_at(self.step)
        return self.agent.act(obs, self.epsilon, self.rng)

    def observe(
        self,
        obs: np.ndarray,
        action: int,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        alpha: int = 1,
    ) -> bool:
        """Count one env step: store it if the RL policy acted (α = 1), learn, sync the target.

        ``terminated`` (the search ended for good) stops bootstrapping; a truncation at k_max
        is not terminal. Returns whether the step was kept (with n-step returns it reaches the
        buffer once its chain of n steps, or a shorter one at its end, is complete).
        """
        stored = int(alpha) == 1
        if stored:
            self._store(self.nstep.push(obs, action, float(reward), next_obs, bool(terminated)))
        else:  # π_H moved: the chain of RL steps ends here, bootstrapping from this state
            self._store(self.nstep.flush())
        self.step += 1
        config = self.config
        if len(self.buffer) >= config.learning_starts:
            beta = self.buffer.beta_at(self.step)
            for _ in range(config.updates_per_step):
                batch = self.buffer.sample(config.batch_size, beta)
                td_errors = self.agent.update(batch)
                self.buffer.update_priorities(batch.indices, td_errors)
        if self.step % config.target_sync_steps == 0:
            self.agent.sync_target()
        return stored

    def add_demonstrations(self, steps: Iterable[DemoStep]) -> int:
        """Put demonstrations (normalised states) into the replay buffer for good, then run
        ``demo_pretrain_updates`` updates on them alone (a target sync every C2 of them and at
        the end). Call before the first own step; the env-step counter is not advanced.

        Returns the number of transitions stored.

        Raises:
            ConfigError: own steps already stored, or more demonstrations than the buffer holds.
        """
        chain = NStepAccumulator(self.config.n_step, self.config.gamma)
        stored = 0
        for st in steps:
            if int(st.alpha) == 1:
                out = chain.push(st.obs, st.action, float(st.reward), st.next_obs, st.terminated)
            else:
                out = chain.flush()
            if st.last:
                out += chain.flush()
            stored += self._store(out, demo=True)
        stored += self._store(chain.flush(), demo=True)
        if stored:
            self.pretrain(self.config.demo_pretrain_updates)
        return stored

    def pretrain(self, updates: int) -> None:
        """``updates`` gradient updates on the buffer as it is (β at its start value)."""
        config = self.config
        for i in range(updates):
            batch = self.buffer.sample(config.batch_size, self.buffer.beta_start)
            self.buffer.update_priorities(batch.indices, self.agent.update(batch))
            if (i + 1) % config.target_sync_steps == 0:
                self.agent.sync_target()
        if updates:
            self.agent.sync_target()

    def end_episode(self) -> None:
        """The episode was cut (k_max, a stop): store its pending n-step transitions, each
        bootstrapping from the last state reached. Nothing to do with one-step returns or after
        a terminal step."""
        self._store(self.nstep.flush())

    def state_dict(self) -> dict[str, Any]:
        """The learner's whole state between episodes: the agent's training state, the replay
        buffer, the ε-greedy stream and the step counter. Loaded into a learner of the same
        sizes and hyper-parameters (:meth:`load_state_dict`), the run goes on as if never cut.

        Raises:
            ConfigError: n-step transitions still pending (call :meth:`end_episode` first).
        """
        if len(self.nstep):
            raise ConfigError("the learner's state is saved between episodes (n-step pending)")
        return {
            "step": self.step,
            "rng": self.rng.bit_generator.state,
            "agent": self.agent.training_state(),
            "buffer": self.buffer.state_dict(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`'s state.

        Raises:
            ConfigError: a state that does not fit this learner's network or buffer.
        """
        try:
            step, rng = int(state["step"]), state["rng"]
            agent, buffer = state["agent"], state["buffer"]
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(f"learner state is missing or has a bad entry: {e}") from e
        self.agent.load_training_state(agent)
        self.buffer.load_state_dict(buffer)
        self.rng.bit_generator.state = rng
        self.step = step
        self.epsilon = self.config.epsilon_at(self.step)

    def _store(self, transitions: list[NStepTransition], demo: bool = False) -> int:
        for t in transitions:
            self.buffer.add(t.obs, t.action, t.reward, t.next_obs, t.done, t.steps, demo)
        return len(transitions)
