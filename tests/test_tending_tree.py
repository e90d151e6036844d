"""The tending tree end to end in the simulated cell, and its leaf factory."""

from __future__ import annotations

import py_trees
import pytest

from tendtree.behaviours import insertion_leaves
from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.behaviours.insertion import InsertionLeaf
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.errors import ConfigError
from tendtree.trees.structure import SLOT_ATTR
from tendtree.trees.tending import tending_tree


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


@pytest.mark.parametrize("name", insertion_leaves.insertion_names())
def test_every_registered_leaf_fills_the_slot_and_records_its_registry_name(skill, name):
    assert set(insertion_leaves.insertion_names()) >= {"none", "spiral", "rrrl"}
    root = tending_tree(skill, name, namespace="/reg")
    (leaf,) = [n for n in root.iterate() if getattr(n, SLOT_ATTR, None) == "insertion"]
    assert isinstance(leaf, InsertionLeaf) and leaf.leaf_name == name
    assert leaf.namespace == "/reg"


def test_a_registered_leaf_is_found_by_name_and_names_are_unique(skill, monkeypatch):
    monkeypatch.setattr(insertion_leaves, "_REGISTRY", dict(insertion_leaves._REGISTRY))
    insertion_leaves.register_insertion_leaf(
        "my-spiral", lambda config, *, namespace, **o: InsertSpiral(config, namespace=namespace)
    )
    root = tending_tree(skill, "my-spiral")
    assert any(isinstance(n, InsertSpiral) for n in root.iterate())
    with pytest.raises(ConfigError, match="already registered"):
        insertion_leaves.register_insertion_leaf("spiral", InsertSpiral)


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
