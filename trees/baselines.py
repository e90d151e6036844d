"""The baselines of the paper's Table II: the tending tree with other insertion leaves.

Nothing here builds a different tree: a baseline is :func:`tendtree.trees.tending.tending_tree`
with another leaf in the insertion slot, so the comparison changes one thing only.

- ``none``: ``InsertTaughtPose`` (press at the taught pose) - the paper's "Only teach" rows;
- ``spiral``: ``InsertSpiral`` (spiral search) - "+ spiral searching";
- ``rrrl``: the RRRL leaf (``tendtree.behaviours.rrrl_insert``) - "Our method".

The rows' labels and the paper's figures are in :mod:`tendtree.experiments.table2`.
"""

from __future__ import annotations

from typing import Any

import py_trees

from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.tending import tending_tree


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


#: The baseline trees by the name ``tendtree show`` draws them under.
BASELINE_TREES = {"taught-pose-only": taught_pose_only_tree, "spiral": spiral_tree}
