"""The insertion leaves by name: the one registry the tending tree, the CLI, ``show``, the demo
and the bench look names up in.

=========  ==============================================  =====================================
name       leaf                                            the paper's row
=========  ==============================================  =====================================
``none``   :class:`~.insert_taught_pose.InsertTaughtPose`  "Only teach" (press, no search)
``spiral`` :class:`~.insert_spiral.InsertSpiral`           "+ spiral searching"
``rrrl``   :class:`~.rrrl_insert.RRRLInsert`                "Our method" (imported when built:
                                                           it loads torch)
=========  ==============================================  =====================================

A factory takes the shared :class:`~.insertion.InsertionConfig` (or None), the episode's
``namespace`` and the leaf's own keyword options, and returns an
:class:`~.insertion.InsertionLeaf` whose ``leaf_name`` is its registry name (the ``leaf`` of the
INSERTION record). :func:`register_insertion_leaf` adds one.
"""

from __future__ import annotations

from typing import Any, Protocol

from tendtree.behaviours.insert_spiral import InsertSpiral
from tendtree.behaviours.insert_taught_pose import InsertTaughtPose
from tendtree.behaviours.insertion import InsertionConfig, InsertionLeaf
from tendtree.skills.errors import ConfigError


class LeafFactory(Protocol):
    def __call__(
        self, config: InsertionConfig | None, *, namespace: str, **options: Any
    ) -> InsertionLeaf: ...


def _rrrl(config: InsertionConfig | None, *, namespace: str, **options: Any) -> InsertionLeaf:
    from tendtree.behaviours.rrrl_insert import RRRLInsert  # torch: only when asked for

    return RRRLInsert(config, namespace=namespace, **options)


_REGISTRY: dict[str, LeafFactory] = {
    "none": InsertTaughtPose,
    "spiral": InsertSpiral,
    "rrrl": _rrrl,
}


def insertion_names() -> tuple[str, ...]:
    """The registered insertion leaves, in registration order (``none``, ``spiral``, ``rrrl``)."""
    return tuple(_REGISTRY)


def register_insertion_leaf(name: str, factory: LeafFactory) -> None:
    """Make ``factory`` available as the insertion leaf ``name``.

    Raises:
        ConfigError: the name is taken.
    """
    if name in _REGISTRY:
        raise ConfigError(f"insertion leaf {name!r} is already registered")
    _REGISTRY[name] = factory


def make_insertion_leaf(
    name: str,
    config: InsertionConfig | None = None,
    *,
    namespace: str,
    **options: Any,
) -> InsertionLeaf:
    """Build the insertion leaf registered as ``name``.

    Raises:
        ConfigError: an unknown name (the message lists the known ones).
    """
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ConfigError(
            f"unknown insertion {name!r}; choose one of {', '.join(_REGISTRY)}"
        ) from None
    return factory(config, namespace=namespace, **options)
