"""The teaching methods by name: the one registry the bench, Table I, ``show`` and the
simulated runs look names up in.

================  ==========================================  ====================================
name              tree                                        who moves the part
================  ==========================================  ====================================
``ibvs``          :func:`~tendtree.trees.teaching.teaching_tree`, the person carries it, the robot
                  ``follow=`` IBVS (the paper's method)       follows by IBVS (contact-free)
``pendant``       :func:`~tendtree.trees.guided_teaching.      the robot, jogged on the pendant
                  guided_teaching_tree`, ``PendantTeach``
``hand-guiding``  the same with ``HandGuideTeach``            the robot, pushed in freedrive
================  ==========================================  ====================================

Each method builds its tree offline (``build(marker, namespace=..., out_dir=..., metadata=...)``)
and names its swap slot; what answers the tree's requests (a person at the robot, or a
simulated one) is given to ``run_tree`` as ``setup_kwargs={"operator": ...}``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees

from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.hand_guide_teach import HandGuideTeach
from tendtree.behaviours.pendant_teach import PendantTeach
from tendtree.skills.errors import ConfigError
from tendtree.trees.guided_teaching import guided_teaching_tree
from tendtree.trees.teaching import MarkerSpec, teaching_tree

TreeBuilder = Callable[..., py_trees.behaviour.Behaviour]


@dataclass(frozen=True)
class TeachingMethod:
    """A way of teaching a skill.

    Attributes:
        name: the registry name (``teaching_method`` in the skill's metadata).
        label: the paper's name of the method (Table I).
        slot: the factory argument of the leaf that makes the difference ("follow", "guide").
        robot_carries_part: the robot holds the part while it is taught (it picks it first).
        build: ``build(marker, *, namespace, out_dir, metadata) -> tree``.
    """

    name: str
    label: str
    slot: str
    robot_carries_part: bool
    build: TreeBuilder


def _ibvs(
    marker: MarkerSpec,
    *,
    namespace: str = DEFAULT_NAMESPACE,
    out_dir: str | Path | None = None,
    metadata: dict[str, Any] | None = None,
    **options: Any,
) -> py_trees.behaviour.Behaviour:
    return teaching_tree(marker, out_dir=out_dir, metadata=metadata, namespace=namespace, **options)


def _guided(leaf: Callable[..., py_trees.behaviour.Behaviour], method: str) -> TreeBuilder:
    def build(
        marker: MarkerSpec,
        *,
        namespace: str = DEFAULT_NAMESPACE,
        out_dir: str | Path | None = None,
        metadata: dict[str, Any] | None = None,
        **options: Any,
    ) -> py_trees.behaviour.Behaviour:
        return guided_teaching_tree(
            marker,
            leaf(namespace=namespace),
            method=method,
            out_dir=out_dir,
            metadata=metadata,
            namespace=namespace,
            **options,
        )

    return build


#: The teaching methods by name (the paper's method first).
TEACHING_METHODS: dict[str, TeachingMethod] = {
    m.name: m
    for m in (
        TeachingMethod("ibvs", "Our method", "follow", False, _ibvs),
        TeachingMethod("pendant", "Teach-pendant", "guide", True, _guided(PendantTeach, "pendant")),
        TeachingMethod(
            "hand-guiding", "Hand-guiding", "guide", True, _guided(HandGuideTeach, "hand-guiding")
        ),
    )
}


def teaching_method(name: str) -> TeachingMethod:
    """The method registered as ``name``; a ConfigError names the valid ones."""
    try:
        return TEACHING_METHODS[name]
    except KeyError:
        raise ConfigError(
            f"unknown teaching method {name!r}; valid: {', '.join(TEACHING_METHODS)}"
        ) from None
