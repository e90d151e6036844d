"""The shipped policy is what SHIPPED_COMMAND trains: its recorded settings match the command."""

from __future__ import annotations

import argparse
import shlex

import pytest

from tendtree.cli import train as train_cmd
from tendtree.experiments.train import (
    DEFAULT_DEMO_EPISODES,
    UNCERTAINTY_MM,
    default_dqn_config,
)
from tendtree.sim.population import ranges_summary
from tendtree.skills.config_io import to_dict
from tendtree.skills.rrrl.insertion import RRRLConfig
from tendtree.skills.rrrl.shipped import SHIPPED_COMMAND, load_default_policy


def _parse(command: str) -> argparse.Namespace:
    words = shlex.split(command)
    assert words[:2] == ["tendtree", "train"]
    parser = argparse.ArgumentParser()
    train_cmd.register(parser.add_subparsers())
    return parser.parse_args(words[1:])


def test_the_shipped_checkpoint_records_the_shipped_command():
    args = _parse(SHIPPED_COMMAND)
    ckpt = load_default_policy().checkpoint
    training = ckpt.training
    assert training["command"] == SHIPPED_COMMAND
    assert training["seed"] == args.seed and training["episodes"] == args.episodes
    assert "init" not in training and not args.init
    assert training["env"]["offset_mm"] == list(args.offset_mm or UNCERTAINTY_MM)
    assert training["env"]["randomise"] == bool(args.randomise)
    if args.randomise:  # the checkpoint records the ranges it was trained over
        assert ckpt.cell["randomised"]["ranges"] == ranges_summary()
    # the learner: the command's flags, else tendtree train's defaults
    dqn, default_dqn = training["dqn_config"], default_dqn_config()
    assert dqn["per_alpha"] == (default_dqn.per_alpha if args.per_alpha is None else args.per_alpha)
    ups = default_dqn.updates_per_step if args.updates_per_step is None else args.updates_per_step
    assert dqn["updates_per_step"] == ups
    demos = DEFAULT_DEMO_EPISODES if args.demo_episodes is None else args.demo_episodes
    assert training.get("demo_episodes", 0) == demos
    assert {k: v for k, v in dqn.items() if k not in ("per_alpha", "updates_per_step")} == {
        k: v
        for k, v in to_dict(default_dqn).items()
        if k in dqn and k not in ("per_alpha", "updates_per_step")
    }
    default = RRRLConfig()
    assert ckpt.state_layout == (args.state or default.state_layout)
    assert ckpt.radius_d_m == pytest.approx((args.radius_d_mm or 1e3 * default.radius_d_m) * 1e-3)
    # the rest of the search is the default one: the command has no flag for it
    assert RRRLConfig.from_checkpoint(ckpt) == default.with_policy_of(ckpt)
    # a record written before a field existed lacks it: state layouts, the force ceiling (its
    # default, 50 N, is never reached by the 10 N actions: the law the policy was trained with)
    recorded = training["rrrl"]
    ceiling = args.force_limit_n or default.force_limit_n
    expected = to_dict(default.with_policy_of(ckpt).replace(force_limit_n=ceiling))
    # ... the limit-cycle breakers' execution fields (off by default: the trained law) and the
    # execution decision budget (0: k_max, the trained search's length)
    breakers = {
        "max_decisions",
        "push_reliefs",
        "stall_window",
        "stall_move_m",
        "relief_fraction",
        "relief_decisions",
        "tabu_decisions",
        "cycle_period",
        "cycle_decisions",
        "exit_rotation",
        "home_return_m",
    }
    assert set(expected) - set(recorded) <= {"state_layout", "force_limit_n"} | breakers
    off = ("stall_window", "tabu_decisions", "cycle_period", "exit_rotation", "push_reliefs")
    assert not any(expected[k] for k in off)
    assert expected["home_return_m"] == 0.0
    assert expected["max_decisions"] == 0
    assert recorded == {k: v for k, v in expected.items() if k in recorded}
