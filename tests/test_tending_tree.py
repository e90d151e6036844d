"""The tending tree end to end in the simulated cell, and its leaf factory."""

from __future__ import annotations

import py_trees
import pytest

from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.errors import ConfigError
from tendtree.trees import tending
from tendtree.trees.tending import tend_in_sim, tending_tree


@pytest.fixture(scope="module")
def skill():
    return oracle_skill(SimCell(CellConfig()))


def test_taught_pose_only_seats_the_part_when_the_holder_is_where_taught(skill):
    res = tend_in_sim(skill, CellConfig(), "none")
    assert res.success, res.reason
    assert res.tree_success and res.released and res.guard_tripped == ""
    assert res.seated_depth_m >= 0.8 * 0.02
    assert res.insert_time_s < 3.0
    assert res.replay["ratio"] <= 0.5
    assert res.max_holder_force_n < 15.0
    assert len(res.force_t) == len(res.force_n) > 10


def test_taught_pose_only_fails_and_backs_off_with_the_holder_3mm_away(skill):
    res = tend_in_sim(skill, CellConfig(base_error=BaseErrorConfig(offset_mm=(3.0, 0.0))), "none")
    assert not res.success and not res.tree_success
    assert res.reason.startswith("Insert at taught pose: not inserted within 5.0 s")
    assert res.seated_depth_m < 0.002  # still held, resting nowhere near the bottom
    assert not res.released


def test_unknown_insertion_is_a_config_error(skill):
    with pytest.raises(ConfigError, match="unknown insertion 'twist'"):
        tending_tree(skill, "twist")
    with pytest.raises(ConfigError, match="unknown tending option"):
        tending_tree(skill, "none", guard_limit=3.0)


def test_rrrl_by_name_is_lazy_and_explains_when_missing(skill, monkeypatch):
    monkeypatch.setattr(tending, "RRRL_MODULE", "tendtree.behaviours._no_such_rrrl_leaf")
    with pytest.raises(ConfigError, match="_no_such_rrrl_leaf"):
        tending_tree(skill, "rrrl")
    tending_tree(skill, "spiral")  # the other names need nothing extra


def test_a_user_leaf_swaps_in_and_the_tree_renders_offline(skill):
    leaf = InsertSpiral(name="My spiral", namespace="/mine")
    root = tending_tree(skill, leaf, namespace="/mine")
    text = py_trees.display.ascii_tree(root)
    for name in (
        "Approach DGP",
        "Pick",
        "Replay trajectory",
        "Force guard",
        "My spiral",
        "Release",
        "Back off with the part",
        "Retreat",
    ):
        assert name in text
    guard = next(n for n in root.iterate() if n.name == "Force guard")
    assert guard.children == [leaf]
    assert leaf.namespace == "/mine"
