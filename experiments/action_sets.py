"""The paper's action-set comparison: a random policy with each force-action set.

Shi et al. (Action Design) ran a uniformly random policy from δP ∈ [2, 4] mm, 200 trials of at
most 20 steps at 10 N, for three sets: 6-D operational space 32 %, Fz + one axis 60 %, Fz + two
axes (the paper's 4 actions) 69 %. :func:`compare_action_sets` repeats it in the simulated cell.
The region limit is off (D = 1 m): the comparison is about the actions alone, as in the paper.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendtree.sim.config import CellConfig
from tendtree.sim.insertion_env import UNCERTAINTY_MM, InsertionEnv, InsertionEnvConfig
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import FZ_PLUS_ONE_AXIS, OPERATIONAL_SPACE_6D, PAPER_4
from tendtree.skills.rrrl.insertion import RRRLConfig

#: The paper's random-policy success rates by action set [1].
PAPER_RATES = {
    OPERATIONAL_SPACE_6D.name: 0.32,
    FZ_PLUS_ONE_AXIS.name: 0.60,
    PAPER_4.name: 0.69,
}
#: A region so large that the α guard never switches to π_H [m].
NO_REGION_M = 1.0


@dataclass(frozen=True)
class ActionSetResult:
    """Random-policy outcome for one action set.

    Attributes:
        action_set: the set's registry name.
        n_actions: its number of actions.
        trials: trials run.
        successes: trials that seated the part within the step budget.
        mean_max_force_n: mean over trials of the maximum holder-side force [N].
        max_force_n: maximum holder-side force over all trials [N].
        reasons: count of each end reason.
        paper_rate: the paper's success rate for this set, or None.
    """

    action_set: str
    n_actions: int
    trials: int
    successes: int
    mean_max_force_n: float
    max_force_n: float
    reasons: dict[str, int]
    paper_rate: float | None

    @property
    def rate(self) -> float:
        """Success rate [1]."""
        return self.successes / self.trials

    def to_dict(self) -> dict[str, Any]:
        """Plain-data row."""
        return {
            "action_set": self.action_set,
            "n_actions": self.n_actions,
            "trials": self.trials,
            "successes": self.successes,
            "success_rate": self.rate,
            "paper_rate": self.paper_rate,
            "mean_max_force_n": self.mean_max_force_n,
            "max_force_n": self.max_force_n,
            "reasons": dict(self.reasons),
        }


def compare_action_sets(
    trials: int = 200,
    steps: int = 20,
    amplitude: float = 10.0,
    seed: int = 2021,
    *,
    action_sets: tuple[str, ...] = (OPERATIONAL_SPACE_6D.name, FZ_PLUS_ONE_AXIS.name, PAPER_4.name),
    cell: CellConfig | None = None,
    offset_mm: tuple[float, float] = UNCERTAINTY_MM,
    on_trial: Callable[[str, int, bool], None] | None = None,
) -> list[ActionSetResult]:
    """Success of a uniformly random policy with each action set (the paper's comparison).

    Every set sees the same δP draws and sensor noise (the same env seed).

    Args:
        trials: trials per action set (paper: 200).
        steps: maximum decisions per trial (paper: 20).
        amplitude: force on every commanded axis [N] (paper: 10).
        seed: seed of δP, noise and the random actions.
        action_sets: names of the registered sets to compare.
        cell: the cell (default: the default cell).
        offset_mm: range of |δP| [mm].
        on_trial: called as ``on_trial(action_set, trial, success)`` after each trial.

    Returns:
        One result per action set, in the order given.
    """
    for name, value in (("trials", trials), ("steps", steps)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} must be a positive integer, got {value!r}")
    results = []
    for name in action_sets:
        rrrl = RRRLConfig(
            action_set=name, amplitude_n=float(amplitude), k_max=steps, radius_d_m=NO_REGION_M
        )
        env = InsertionEnv(cell, rrrl, InsertionEnvConfig(offset_mm=tuple(offset_mm)))
        rng = np.random.default_rng(seed + 1)
        n = int(env.action_space.n)
        successes, forces = 0, []
        reasons: dict[str, int] = {}
        env.reset(seed=seed)
        for i in range(trials):
            if i > 0:
                env.reset()
            while True:
                _, _, terminated, truncated, info = env.step(int(rng.integers(n)))
                if terminated or truncated:
                    break
            successes += int(info["success"])
            forces.append(float(info["max_holder_force_n"]))
            key = str(info["reason"]).split(":")[0]
            reasons[key] = reasons.get(key, 0) + 1
            if on_trial is not None:
                on_trial(name, i, bool(info["success"]))
        results.append(
            ActionSetResult(
                name,
                n,
                trials,
                successes,
                float(np.mean(forces)),
                float(np.max(forces)),
                reasons,
                PAPER_RATES.get(name),
            )
        )
    return results


def format_table(results: list[ActionSetResult]) -> str:
    """A plain-text table of the comparison, with the paper's figures."""
    lines = [f"{'action set':<22} {'n':>2} {'success':>13} {'paper':>6} {'mean max F':>11}"]
    for r in results:
        paper = f"{100 * r.paper_rate:.0f} %" if r.paper_rate is not None else "-"
        lines.append(
            f"{r.action_set:<22} {r.n_actions:>2} {r.successes:>4}/{r.trials:<4} "
            f"{100 * r.rate:3.0f}% {paper:>6} {r.mean_max_force_n:>9.1f} N"
        )
    return "\n".join(lines)
