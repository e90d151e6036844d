"""The baselines of the paper's Table II: the tending tree with other insertion leaves.

Nothing here builds a different tree: a baseline is :func:`tendtree.trees.tending.tending_tree`
with another leaf in the insertion slot, so the comparison changes one thing only.

- ``none``: ``InsertTaughtPose`` (press at the taught pose) - the paper's "Only teach" rows;
- ``spiral``: ``InsertSpiral`` (spiral search) - "+ spiral searching";
- ``rrrl``: the RRRL leaf (``tendtree.behaviours.rrrl_insert``) - "Our method".

With a teaching method in front (``tendtree bench --teaching``), a row is (teaching, insertion)
and :func:`row_label` names it as the paper does ("Teach-pendant + spiral searching").
"""

from __future__ import annotations

from typing import Any

import py_trees

from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.tending import tending_tree

#: Table II row label of each insertion leaf.
ROW_LABELS = {
    "none": "Taught pose only (no search)",
    "spiral": "Taught pose + spiral searching",
    "rrrl": "Taught pose + RRRL (ours)",
}

#: Table II row label of each (teaching method, insertion leaf), as in the paper.
PAPER_ROW_LABELS = {
    ("pendant", "none"): "Only teach-pendant",
    ("pendant", "spiral"): "Teach-pendant + spiral searching",
    ("pendant", "rrrl"): "Teach-pendant + RRRL",
    ("hand-guiding", "none"): "Only hand-guiding",
    ("hand-guiding", "spiral"): "Hand-guiding + spiral searching",
    ("hand-guiding", "rrrl"): "Hand-guiding + RRRL",
    ("ibvs", "none"): "Only IBVS",
    ("ibvs", "spiral"): "IBVS + spiral searching",
    ("ibvs", "rrrl"): "IBVS + RRRL (ours)",
}

#: The paper's Table II: (successes perfect, successes uncertainty) [%], max contact force [N].
PAPER_TABLE2 = {
    ("pendant", "none"): ((55, 17), 15.0),
    ("hand-guiding", "none"): ((33, 5), 15.0),
    ("pendant", "spiral"): ((69, 47), 35.0),
    ("hand-guiding", "spiral"): ((51, 33), 35.0),
    ("ibvs", "rrrl"): ((95, 91), 15.0),
}

#: The teaching of a skill loaded from a directory (``tendtree bench --skill DIR``).
LOADED_SKILL = "skill"


def row_label(teaching: str, insertion: str) -> str:
    """The Table II label of a bench row: the paper's wording for a teaching method and an
    insertion leaf; the leaf's label alone for a loaded skill."""
    if teaching == LOADED_SKILL:
        return ROW_LABELS.get(insertion, insertion)
    return PAPER_ROW_LABELS.get((teaching, insertion), f"{teaching} + {insertion}")


def taught_pose_only_tree(
    skill: TaughtSkill, *, namespace: str = DEFAULT_NAMESPACE, **cfgs: Any
) -> py_trees.behaviour.Behaviour:
    """Tending with a straight press at the taught pose (no search)."""
    return tending_tree(skill, "none", namespace=namespace, **cfgs)


def spiral_tree(
    skill: TaughtSkill, *, namespace: str = DEFAULT_NAMESPACE, **cfgs: Any
) -> py_trees.behaviour.Behaviour:
    """Tending with a spiral search around the taught pose."""
    return tending_tree(skill, "spiral", namespace=namespace, **cfgs)
