"""Train, save and evaluate RRRL insertion policies in the simulated cell.

:func:`train_policy` runs the paper's Algorithm 1 (:func:`tendtree.skills.rrrl.train`) on an
:class:`~tendtree.sim.insertion_env.InsertionEnv` and writes a checkpoint with everything needed
to act with it, plus a learning-curve PNG beside it. :func:`evaluate_policy` runs a greedy
policy for a number of trials in one δP group and reports success and holder-side forces.
The shipped policy (:mod:`tendtree.skills.rrrl.shipped`, ``skills/rrrl/data/rrrl_default.pt``)
is what its ``SHIPPED_COMMAND`` trains.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.sim.config import CellConfig
from tendtree.sim.insertion_env import PERFECT_MM, UNCERTAINTY_MM, InsertionEnv, InsertionEnvConfig
from tendtree.sim.oracle_demos import Demonstrations, collect_demonstrations
from tendtree.skills.config_io import to_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl import DQNConfig, EpisodeStats, Policy, save_checkpoint, train
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.shipped import load_default_policy
from tendtree.skills.rrrl.trainer import torch_single_thread

#: Seed of the shipped policy's training run.
DEFAULT_SEED = 0
#: Training episodes M (paper: 200).
DEFAULT_EPISODES = 200
#: Window of the running success rate in reports [episodes].
CURVE_WINDOW = 20
#: Demonstrations of a run with seed S are recorded from env seed S + DEMO_SEED_OFFSET.
DEMO_SEED_OFFSET = 10_000


def paper_dqn_config() -> DQNConfig:
    """The paper's learner: double DQN with proportional prioritized replay, one update per step.

    Paper: replay 20 000, batch 64, γ 0.5 (and M 200, k_max 50 in the env). Not in the paper,
    chosen here: Adam lr 1e-3, two hidden layers of 64, ε from 1 to 0.05 over the first 1 500 env
    steps (about a third of a 200-episode run; the rest exploits), C1 = 1 update per step,
    C2 = 100 steps between target syncs, learning after 128 transitions. The shipped policy
    (``SHIPPED_COMMAND``) was trained with it.
    """
    return DQNConfig(lr=1e-3, epsilon_decay_steps=1_500)


#: The default learner's changes to :func:`paper_dqn_config` (uniform replay, C1 = 2): with
#: :data:`DEFAULT_DEMO_EPISODES` demonstrations, 0.97 mean greedy success after 100 searches over
#: 5 seeds, against 0.46 for the paper's learner (``benchmarks/train_efficiency.py``).
DEFAULT_DQN_CHANGES: dict[str, Any] = {"per_alpha": 0.0, "updates_per_step": 2}
#: Demonstration searches of a new ``tendtree train`` run in simulation (sim truth: not on a
#: robot). ``train_policy`` itself records none unless asked.
DEFAULT_DEMO_EPISODES = 10


def default_dqn_config() -> DQNConfig:
    """The learner of new trainings: :func:`paper_dqn_config` with uniform replay (PER α = 0)
    and two updates per env step (:data:`DEFAULT_DQN_CHANGES`)."""
    return paper_dqn_config().replace(**DEFAULT_DQN_CHANGES)


def fine_tune_dqn_config(hidden_sizes: tuple[int, ...] = (64, 64)) -> DQNConfig:
    """The learner of a fine-tuning run: the policy already acts, so exploration starts low
    (ε 0.2 → 0.02 over 300 env steps, about ten searches) and learning starts after 64 stored
    transitions; the rest as :func:`default_dqn_config`."""
    return default_dqn_config().replace(
        epsilon_start=0.2,
        epsilon_end=0.02,
        epsilon_decay_steps=300,
        learning_starts=64,
        hidden_sizes=tuple(hidden_sizes),
    )


@dataclass
class TrainReport:
    """Outcome of :func:`train_policy` (plain data in :meth:`to_json`).

    Attributes:
        episodes: episodes run.
        success: per-episode success flags.
        wall_s: wall time of the whole run, env included [s].
        checkpoint: where the policy was written, or None.
        curve_png: where the learning curve was drawn, or None.
        summary: the trainer's summary (env steps, updates, ...).
        reset_s_mean: mean wall time of one env reset [s].
    """

    episodes: int
    success: list[bool]
    wall_s: float
    checkpoint: Path | None
    curve_png: Path | None
    summary: dict[str, Any] = field(default_factory=dict)
    reset_s_mean: float = 0.0

    @property
    def final_success_rate(self) -> float:
        """Success rate over the last ``CURVE_WINDOW`` training episodes."""
        tail = self.success[-CURVE_WINDOW:]
        return float(np.mean(tail)) if tail else 0.0

    def success_curve(self) -> list[float]:
        """Running success rate over the last ``CURVE_WINDOW`` episodes, one per episode."""
        flags = np.asarray(self.success, dtype=float)
        out = []
        for i in range(len(flags)):
            out.append(float(flags[max(0, i + 1 - CURVE_WINDOW) : i + 1].mean()))
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` summary of ``tendtree train``."""
        return {
            "episodes": self.episodes,
            "final_success_rate": self.final_success_rate,
            "wall_s": self.wall_s,
            "success_curve": self.success_curve(),
            "checkpoint": str(self.checkpoint) if self.checkpoint else None,
            "curve_png": str(self.curve_png) if self.curve_png else None,
            "reset_s_mean": self.reset_s_mean,
            "training": self.summary,
        }


def train_policy(
    *,
    episodes: int = DEFAULT_EPISODES,
    seed: int = DEFAULT_SEED,
    cell: CellConfig | None = None,
    rrrl: RRRLConfig | None = None,
    env_config: InsertionEnvConfig | None = None,
    dqn: DQNConfig | None = None,
    out: str | os.PathLike[str] | None = None,
    on_episode: Callable[[int, EpisodeStats], None] | None = None,
    init: str | os.PathLike[str] | None = None,
    demo_episodes: int = 0,
    command: str | None = None,
) -> TrainReport:
    """Train an RRRL policy in the simulated cell; write it to ``out`` if given.

    Deterministic for ``seed``: the seed drives δP, sensor noise, network initialisation,
    exploration and replay sampling (torch runs on one thread).

    Args:
        episodes: training episodes M.
        seed: seed of the run.
        cell: the cell (default: the default cell).
        rrrl: the search parameters (default: ``RRRLConfig()``).
        env_config: δP range and start pose (default: the 2-4 mm uncertainty group).
        dqn: learner hyper-parameters (default: :func:`default_dqn_config`).
        out: checkpoint path; the learning curve goes to the same path with ``.png``.
        on_episode: progress callback ``(episode, stats)``.
        init: a policy checkpoint to fine-tune: the network starts from its weights, the
            search's policy fields (action set, amplitude, D, k_max, state scaling) are its
            own, and the learner defaults to :func:`fine_tune_dqn_config`.
        demo_episodes: searches of the bore-aware demonstrator
            (:mod:`tendtree.sim.oracle_demos`, env seed ``seed + DEMO_SEED_OFFSET``) put into
            the replay buffer before training (DQfD); their env steps are in the summary
            (``demo_env_steps``), not in ``env_steps``. 0: none.
        command: the command line that started the run, recorded in the checkpoint.

    Raises:
        ConfigError: ``rrrl`` that does not match the ``init`` checkpoint.
        ArtefactError: an ``init`` checkpoint that cannot be read.
    """
    import time

    init_network = None
    if init is not None:
        start = Policy.from_file(init).checkpoint
        if rrrl is None:
            depth = (cell or CellConfig()).hole.depth_mm * 1e-3
            rrrl = RRRLConfig.from_checkpoint(start, bore_depth_m=depth)
        rrrl.check_matches(start)
        dqn = dqn if dqn is not None else fine_tune_dqn_config(start.hidden_sizes)
        init_network = start.state_dict
    rrrl = rrrl if rrrl is not None else RRRLConfig()
    dqn = dqn if dqn is not None else default_dqn_config()
    env = InsertionEnv(cell, rrrl, env_config)
    resets: list[float] = []
    demos = None
    if demo_episodes:
        demos = collect_demonstrations(env, demo_episodes, seed + DEMO_SEED_OFFSET)

    def hook(i: int, stats: EpisodeStats) -> None:
        resets.append(env.reset_time_s)
        if on_episode is not None:
            on_episode(i, stats)

    t0 = time.perf_counter()
    result = train(
        env,
        dqn,
        episodes,
        seed,
        hook,
        k_max=rrrl.k_max,
        normaliser=rrrl.normaliser,
        init_network=init_network,
        demonstrations=demos.steps if demos is not None else (),
    )
    wall = time.perf_counter() - t0
    report = TrainReport(
        episodes=episodes,
        success=list(result.success),
        wall_s=wall,
        checkpoint=None,
        curve_png=None,
        summary=result.summary() | _demo_summary(demos),
        reset_s_mean=float(np.mean(resets)) if resets else 0.0,
    )
    if out is not None:
        assert result.agent is not None
        path = Path(out)
        training = {
            **report.summary,
            "success_curve": report.success_curve(),
            "env": to_dict(env.env_config),
            "rrrl": to_dict(rrrl),
        }
        if init is not None:
            training["init"] = str(init)
        if command is not None:
            training["command"] = command
        report.checkpoint = save_checkpoint(
            path,
            result.agent,
            action_set=rrrl.actions,
            normaliser=rrrl.normaliser,
            radius_d_m=rrrl.radius_d_m,
            amplitude_n=rrrl.amplitude_n,
            k_max=rrrl.k_max,
            training=training,
            cell=env.cell_summary(),
            state_layout=rrrl.state_layout,
        )
        report.curve_png = plot_learning_curve(report, path.with_suffix(".png"))
    return report


def _demo_summary(demos: Demonstrations | None) -> dict[str, Any]:
    if demos is None:
        return {}
    return {
        "demo_episodes": len(demos.success),
        "demo_env_steps": demos.env_steps,
        "demo_success": sum(demos.success),
    }


def plot_learning_curve(report: TrainReport, path: str | os.PathLike[str]) -> Path:
    """Draw per-episode success and its running rate to a PNG; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    flags = np.asarray(report.success, dtype=float)
    x = np.arange(1, len(flags) + 1)
    fig, ax = plt.subplots(figsize=(6.0, 3.2), dpi=100)
    ax.scatter(x, flags, s=4, color="0.6", label="episode success")
    ax.plot(x, report.success_curve(), color="C0", label=f"success rate (last {CURVE_WINDOW})")
    ax.set_xlabel("training episode")
    ax.set_ylabel("success")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"RRRL training: {len(flags)} episodes, {report.wall_s:.0f} s")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(dest)
    plt.close(fig)
    return dest


@dataclass
class EvalReport:
    """Outcome of :func:`evaluate_policy` for one δP group.

    Attributes:
        trials: number of trials.
        successes: trials that seated the part.
        max_force_n: per-trial maximum holder-side force [N].
        decisions: per-trial number of decisions.
        reasons: count of each end reason.
        true_depth_m: per-trial true depth of the part at the end [m].
    """

    trials: int
    successes: int
    max_force_n: list[float]
    decisions: list[int]
    reasons: dict[str, int]
    true_depth_m: list[float]

    def to_json(self) -> dict[str, Any]:
        """Plain-data summary."""
        f = np.asarray(self.max_force_n)
        return {
            "trials": self.trials,
            "successes": self.successes,
            "success_rate": self.successes / self.trials if self.trials else 0.0,
            "max_force_n": float(f.max()) if f.size else 0.0,
            "mean_max_force_n": float(f.mean()) if f.size else 0.0,
            "p95_max_force_n": float(np.percentile(f, 95)) if f.size else 0.0,
            "mean_decisions": float(np.mean(self.decisions)) if self.decisions else 0.0,
            "reasons": dict(self.reasons),
        }


def evaluate_policy(
    policy: Policy | str | os.PathLike[str] | None = None,
    *,
    trials: int = 100,
    offset_mm: tuple[float, float] = UNCERTAINTY_MM,
    seed: int = 12345,
    cell: CellConfig | None = None,
    env_config: InsertionEnvConfig | None = None,
    rrrl: RRRLConfig | None = None,
    on_trial: Callable[[int, dict[str, Any]], None] | None = None,
) -> EvalReport:
    """Run the greedy policy for ``trials`` searches with |δP| in ``offset_mm``.

    Args:
        policy: a Policy, a checkpoint path, or None for the shipped default.
        trials: number of searches.
        offset_mm: the δP group ([2, 4] uncertainty, [0, 0] perfect) [mm].
        seed: seed of the δP draws and sensor noise (use one other than training's).
        cell: the cell (default: the default cell).
        env_config: start pose parameters (its ``offset_mm`` is replaced by ``offset_mm``).
        rrrl: search parameters; default: matching the policy's checkpoint.
        on_trial: called as ``on_trial(i, info)`` after each trial with the last step's info.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    if isinstance(policy, Policy):
        pol = policy
    else:
        pol = load_default_policy() if policy is None else Policy.from_file(policy)
    rrrl = rrrl if rrrl is not None else RRRLConfig.from_checkpoint(pol.checkpoint)
    rrrl.check_matches(pol.checkpoint)
    env_cfg = (env_config or InsertionEnvConfig()).replace(offset_mm=tuple(offset_mm))
    env = InsertionEnv(cell, rrrl, env_cfg)
    report = EvalReport(trials, 0, [], [], {}, [])
    with torch_single_thread():
        obs, info = env.reset(seed=seed)
        for i in range(trials):
            if i > 0:
                obs, info = env.reset()
            while True:
                obs, _, terminated, truncated, info = env.step(pol.act(obs.astype(np.float64)))
                if terminated or truncated:
                    break
            report.successes += int(info["success"])
            report.max_force_n.append(float(info["max_holder_force_n"]))
            report.decisions.append(int(info["k"]))
            report.true_depth_m.append(float(info["true_depth_m"]))
            key = str(info["reason"]).split(":")[0]
            report.reasons[key] = report.reasons.get(key, 0) + 1
            if on_trial is not None:
                on_trial(i, info)
    return report


__all__ = [
    "CURVE_WINDOW",
    "DEFAULT_EPISODES",
    "DEFAULT_SEED",
    "PERFECT_MM",
    "UNCERTAINTY_MM",
    "EvalReport",
    "TrainReport",
    "DEFAULT_DEMO_EPISODES",
    "DEFAULT_DQN_CHANGES",
    "default_dqn_config",
    "paper_dqn_config",
    "fine_tune_dqn_config",
    "evaluate_policy",
    "plot_learning_curve",
    "train_policy",
]
