"""The structure of a behaviour tree as data: pre-order walk, node kinds, swap slots.

*Swap slots* are the leaves a factory lets you replace by argument (``teaching_tree(follow=...)``,
the insertion leaf of the tending tree). A factory marks them with :func:`mark_slot`, which sets
the attribute :data:`SLOT_ATTR` (``swap_slot``) on the node to the argument's name; pictures
(:mod:`tendtree.trees.show`) draw them dashed red.

The node numbering of :func:`tree_structure` (pre-order, root 0) is the one episode logs use.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour

#: Attribute naming the factory argument that replaces a node (e.g. ``"follow"``).
SLOT_ATTR = "swap_slot"


def mark_slot(node: Behaviour, argument: str) -> Behaviour:
    """Mark ``node`` as the swap slot filled by the factory argument ``argument``; returns it."""
    setattr(node, SLOT_ATTR, argument)
    return node


def walk(root: Behaviour) -> Iterator[tuple[int, int, Behaviour]]:
    """Pre-order walk: ``(index, parent index or -1, node)``, the root first (index 0)."""
    stack: list[tuple[int, Behaviour]] = [(-1, root)]
    index = 0
    while stack:
        parent, node = stack.pop()
        yield index, parent, node
        me = index
        index += 1
        for child in reversed(list(node.children)):
            stack.append((me, child))


def kind_of(node: Behaviour) -> str:
    """``"sequence"``, ``"selector"``, ``"parallel"``, ``"decorator"`` or ``"leaf"``."""
    if isinstance(node, py_trees.composites.Sequence):
        return "sequence"
    if isinstance(node, py_trees.composites.Selector):
        return "selector"
    if isinstance(node, py_trees.composites.Parallel):
        return "parallel"
    if isinstance(node, py_trees.decorators.Decorator):
        return "decorator"
    if isinstance(node, py_trees.composites.Composite):
        return "composite"
    return "leaf"


def tree_structure(root: Behaviour) -> list[dict[str, Any]]:
    """JSON-native description of the tree, one dict per node in pre-order.

    Each dict holds ``id`` (pre-order index), ``parent`` (-1 for the root), ``name``, ``type``
    (the class's qualified name), ``kind`` (:func:`kind_of`), and where they apply ``memory``,
    ``policy`` (a parallel's policy class) and ``slot`` (the swap-slot argument).
    """
    nodes = []
    for i, parent, node in walk(root):
        d: dict[str, Any] = {
            "id": i,
            "parent": parent,
            "name": node.name,
            "type": f"{type(node).__module__}.{type(node).__qualname__}",
            "kind": kind_of(node),
        }
        if hasattr(node, "memory"):
            d["memory"] = bool(node.memory)
        policy = getattr(node, "policy", None)
        if policy is not None:
            d["policy"] = type(policy).__name__
        slot = getattr(node, SLOT_ATTR, None)
        if slot:
            d["slot"] = str(slot)
        nodes.append(d)
    return nodes
