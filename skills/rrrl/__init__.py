"""Region-limited residual RL (RRRL): Double DQN with prioritized replay over force actions.

Pure torch/numpy. The pieces, one module each: :mod:`.sumtree` and :mod:`.replay` (proportional
prioritized replay), :mod:`.dqn` (Q-network, config, agent), :mod:`.actions` (action sets, the
α guard, the reward, the wrench normaliser), :mod:`.checkpoint` (policy files and the greedy
:class:`Policy`) and :mod:`.trainer` (the training loop of the paper's Algorithm 1).
"""

from tendtree.skills.rrrl.actions import (
    ACTION_SETS,
    DEFAULT_AMPLITUDE_N,
    DEFAULT_K_MAX,
    FZ_PLUS_ONE_AXIS,
    OPERATIONAL_SPACE_6D,
    PAPER_4,
    STATE_SIZE,
    ActionSet,
    WrenchNormaliser,
    alpha,
    get_action_set,
    register_action_set,
    reward,
)
from tendtree.skills.rrrl.checkpoint import (
    FORMAT_VERSION,
    Checkpoint,
    Policy,
    load_checkpoint,
    save_checkpoint,
)
from tendtree.skills.rrrl.dqn import DoubleDQN, DQNConfig, QNetwork
from tendtree.skills.rrrl.replay import Batch, PrioritizedReplayBuffer
from tendtree.skills.rrrl.sumtree import SumTree
from tendtree.skills.rrrl.trainer import EpisodeStats, TrainResult, train

__all__ = [
    "ACTION_SETS",
    "DEFAULT_AMPLITUDE_N",
    "DEFAULT_K_MAX",
    "FORMAT_VERSION",
    "FZ_PLUS_ONE_AXIS",
    "OPERATIONAL_SPACE_6D",
    "PAPER_4",
    "STATE_SIZE",
    "ActionSet",
    "Batch",
    "Checkpoint",
    "DQNConfig",
    "DoubleDQN",
    "EpisodeStats",
    "Policy",
    "PrioritizedReplayBuffer",
    "QNetwork",
    "SumTree",
    "TrainResult",
    "WrenchNormaliser",
    "alpha",
    "get_action_set",
    "load_checkpoint",
    "register_action_set",
    "reward",
    "save_checkpoint",
    "train",
]
