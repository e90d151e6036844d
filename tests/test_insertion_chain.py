"""Insertion chains ("rrrl+spiral"): leaves tried in turn by the tending tree, the bench and the
CLI; a failed search backs off and the next starts again from the pre-insertion pose."""

from __future__ import annotations

import argparse

import py_trees
import pytest

from tendtree.behaviours.insertion_leaves import (
    check_insertions,
    insertion_chain,
    leaf_options,
    register_insertion_leaf,
)
from tendtree.cli import options
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.errors import ConfigError
from tendtree.trees.tending import tending_tree


@pytest.fixture(scope="module")
def skill():
    return oracle_skill(SimCell(CellConfig()))


def test_a_chain_names_registered_leaves_and_anything_else_is_refused() -> None:
    assert insertion_chain("rrrl") == ("rrrl",)
    assert insertion_chain("rrrl+spiral") == ("rrrl", "spiral")
    assert insertion_chain(" none + rrrl + rrrl ") == ("none", "rrrl", "rrrl")
    with pytest.raises(ConfigError, match="empty leaf name"):
        insertion_chain("rrrl+")
    with pytest.raises(ConfigError, match="'wiggle'.*choose from none, spiral, rrrl"):
        insertion_chain("rrrl+wiggle")
    with pytest.raises(ConfigError, match="'wiggle'"):
        check_insertions(["spiral", "spiral+wiggle"])
    with pytest.raises(ConfigError, match="without '\\+'"):
        register_insertion_leaf("a+b", lambda config, *, namespace, **o: None)  # type: ignore[arg-type,return-value]


def test_leaf_options_reach_only_the_leaf_they_are_for() -> None:
    opts = {"policy_path": "p.pt"}
    assert leaf_options("rrrl", "rrrl", opts) == opts
    assert leaf_options("rrrl+spiral", "rrrl", opts) == {"rrrl": opts}
    assert leaf_options("spiral", "rrrl", opts) == {}


def test_the_cli_takes_chains_and_names_a_bad_one() -> None:
    parse = options.names(lambda: ("none", "spiral", "rrrl"), check=insertion_chain)
    assert parse("rrrl,rrrl+spiral") == ["rrrl", "rrrl+spiral"]
    with pytest.raises(argparse.ArgumentTypeError, match="'wigle'"):
        parse("rrrl+wigle")
    assert options.checked(insertion_chain)("none+spiral") == "none+spiral"
    with pytest.raises(argparse.ArgumentTypeError, match="empty leaf name"):
        options.checked(insertion_chain)("+spiral")


def test_the_tree_tries_the_chain_in_turn_then_releases(skill) -> None:
    root = tending_tree(skill, "none+spiral", namespace="/chain_tree")
    insert = next(n for n in root.children if n.name == "Insert and release")
    attempts, release = insert.children
    assert isinstance(attempts, py_trees.composites.Selector) and release.name == "Release"
    leaves = [n for n in attempts.iterate() if getattr(n, "leaf_name", "")]
    assert [n.leaf_name for n in leaves] == ["none", "spiral"]
    assert leaves[1].name.endswith("attempt 2")
    with pytest.raises(ConfigError, match="'spirla' is not a leaf of the chain"):
        tending_tree(skill, "none+spiral", namespace="/chain_tree2", leaf={"spirla": {}})


def test_a_failed_press_is_recovered_by_the_spiral(skill) -> None:
    """The holder 2 mm from where the robot believes it: the press at the taught pose fails, the
    tree backs off, returns to the pre-insertion pose and the spiral finds the bore."""
    cell = CellConfig(base_error=BaseErrorConfig(offset_mm=(2.0, 0.0)))
    res = tend_in_sim(skill, cell, "none+spiral", namespace="/chain_run")
    assert res.success and res.tree_success, res.reason
    assert res.insertion == "none+spiral" and res.reason == ""
    assert res.max_holder_force_n < 35.0
    # the insertion time spans both searches: more than the spiral's own record
    spiral_only = tend_in_sim(skill, cell, "spiral", namespace="/chain_run_spiral")
    assert spiral_only.success
    assert res.insert_time_s > spiral_only.insert_time_s + 0.5
    assert res.episode_time_s > spiral_only.episode_time_s + 1.0


def test_tend_inserts_with_rrrl_then_the_gentle_spiral_unless_told():
    from tendtree.cli.main import build_parser

    parse = build_parser().parse_args
    assert insertion_chain(parse(["tend", "--skill", "s"]).insertion) == ("rrrl", "gentle-spiral")
    assert parse(["tend", "--skill", "s", "--insertion", "rrrl"]).insertion == "rrrl"
