"""A failed search backs off and searches again from the pre-insertion pose
(``building_blocks.insertion_attempts``, the machine-tending tree's ``insert_attempts``)."""

from __future__ import annotations

import pytest

from tendtree.behaviours import keys
from tendtree.behaviours.insertion_leaves import make_insertion_leaf
from tendtree.behaviours.wiring import key_uses, missing_inputs
from tendtree.skills.errors import ConfigError
from tendtree.trees import building_blocks as bb
from tendtree.trees.machine_tending import MachineTendingConfig


def _leaves(n: int) -> list:
    leaves = [make_insertion_leaf("none", namespace="/tries") for _ in range(n)]
    for i, leaf in enumerate(leaves):
        leaf.name = f"Try {i}"
    return leaves


def test_a_second_attempt_starts_again_from_the_pre_insertion_pose() -> None:
    node = bb.insertion_attempts(_leaves(2), namespace="/tries", pre_insert_m=0.025)
    first, second = node.children
    assert [c.name for c in second.children] == [
        "Back to the pre-insertion pose (2)",
        "Insert or back off",
    ]
    again = second.children[0]
    assert [m.name for m in again.children] == [
        "Move above the bore",
        "Move down to the pre-insertion pose",
    ]
    leaves = [n.name for n in node.iterate() if n.name.startswith("Try")]
    assert leaves == ["Try 0", "Try 1"]
    # the second search's PRE_INSERT is written by its own move; the DFP comes from the caller
    uses = {u.key.rsplit("/", 1)[-1]: u for u in key_uses(node)}
    assert list(uses[keys.PRE_INSERT].writers) == ["Move down to the pre-insertion pose"]
    assert {"Try 0", "Try 1"} <= set(uses[keys.PRE_INSERT].readers)
    assert any("base_T_dfp" in m for m in missing_inputs(node))


def test_one_leaf_is_a_plain_guarded_insertion_and_none_is_refused() -> None:
    node = bb.insertion_attempts(_leaves(1), namespace="/tries", pre_insert_m=0.025)
    assert node.name == "Insert or back off" and len(node.children) == 2  # search, back off
    with pytest.raises(ConfigError, match="at least one"):
        bb.insertion_attempts([], namespace="/tries", pre_insert_m=0.025)


def test_the_machine_tending_tree_searches_twice_by_default_and_refuses_zero() -> None:
    assert MachineTendingConfig().insert_attempts == 2
    with pytest.raises(ConfigError, match="insert_attempts"):
        MachineTendingConfig(insert_attempts=0)


@pytest.mark.slow
def test_an_episode_whose_first_search_at_b_fails_is_recovered_by_the_second() -> None:
    """Seed 36 of the machine-tending bench: B displaced 2.7 mm; the first RRRL search misses
    (k_max decisions), backs off; the second, from the pre-insertion pose, inserts."""
    from tendtree.experiments import machine_tending as mt

    cfg = mt.example_cell()
    cell, offsets = mt.displaced(cfg, 36)
    res = mt.machine_tending_in_sim(cell, mt.teach_skills(cfg), "rrrl", offsets_mm=offsets)
    assert res.success, res.truth
    failed = [p for p, why in res.recovered if p.endswith("RRRL insert (B)")]
    assert failed and "k_max" in dict(res.recovered)[failed[0]]
