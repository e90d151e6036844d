"""The shipped policy is what SHIPPED_COMMAND trains: its recorded settings match the command."""

from __future__ import annotations

import argparse
import shlex

import pytest

from tendtree.cli import train as train_cmd
from tendtree.experiments.train import UNCERTAINTY_MM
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
    assert "init" not in training and not args.init and not args.randomise
    assert training["env"]["offset_mm"] == list(args.offset_mm or UNCERTAINTY_MM)
    default = RRRLConfig()
    assert ckpt.state_layout == (args.state or default.state_layout)
    assert ckpt.radius_d_m == pytest.approx((args.radius_d_mm or 1e3 * default.radius_d_m) * 1e-3)
    # the rest of the search is the default one: the command has no flag for it
    assert RRRLConfig.from_checkpoint(ckpt) == default.with_policy_of(ckpt)
    # a record written before a field existed lacks it: state layouts, the force ceiling (its
    # default, 50 N, is never reached by the 10 N actions: the law the policy was trained with)
    recorded = training["rrrl"]
    expected = to_dict(default.with_policy_of(ckpt))
    assert set(expected) - set(recorded) <= {"state_layout", "force_limit_n"}
    assert recorded == {k: v for k, v in expected.items() if k in recorded}
