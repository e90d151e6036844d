"""The insertion leaves by name: the one registry the tending tree, the CLI, ``show``, the demo
and the bench look names up in.

=========  ==============================================  =====================================
name       leaf                                            the paper's row
=========  ==============================================  =====================================
``none``   :class:`~.insert_taught_pose.InsertTaughtPose`  "Only teach" (press, no search)
``spiral`` :class:`~.insert_spiral.InsertSpiral`           "+ spiral searching"
``gentle-  :class:`~.insert_spiral.InsertGentleSpiral`     (not in the paper) the spiral with
spiral``                                                   compliant, force-bounded laterals:
                                                           the fallback of ``rrrl+gentle-spiral``
``rrrl``   :class:`~.rrrl_insert.RRRLInsert`                "Our method" (imported when built:
                                                           it loads torch)
=========  ==============================================  =====================================

A factory takes the shared :class:`~.insertion.InsertionConfig` (or None), the episode's
``namespace`` and the leaf's own keyword options, and returns an
:class:`~.insertion.InsertionLeaf` whose ``leaf_name`` is its registry name (the ``leaf`` of the
INSERTION record). :func:`register_insertion_leaf` adds one.

A *chain* ``"a+b"`` names leaves tried in turn (:func:`insertion_chain`): the tending tree
searches with ``a`` and, when it fails, backs off, returns to the pre-insertion pose and searches
with ``b`` (``"rrrl+spiral"``: the fast, gentle policy first, the slow, sure spiral after it).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Protocol

from tendtree.behaviours.insert_spiral import InsertGentleSpiral, InsertSpiral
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
    "gentle-spiral": InsertGentleSpiral,
}


#: The leaves a bench or the demo runs when none are named: the paper's three rows (``none``,
#: ``spiral``, ``rrrl``); ``gentle-spiral`` and leaves registered with ``in_defaults=False`` run
#: only when named.
_NOT_DEFAULT: set[str] = {"gentle-spiral"}


def default_insertions() -> tuple[str, ...]:
    """The registered leaves run when none are named (the paper's rows and leaves registered
    with ``in_defaults=True``), in registration order."""
    return tuple(n for n in _REGISTRY if n not in _NOT_DEFAULT)


def insertion_names() -> tuple[str, ...]:
    """The registered insertion leaves, in registration order (``none``, ``spiral``, ``rrrl``,
    ``gentle-spiral``)."""
    return tuple(_REGISTRY)


#: Separates the leaves of an insertion chain (``"rrrl+spiral"``).
CHAIN_SEP = "+"


def insertion_chain(spec: str) -> tuple[str, ...]:
    """The leaf names of an insertion spec: one registered name, or a chain ``"a+b[+...]"`` of
    them, tried in turn (a name may repeat: ``"rrrl+rrrl"`` searches twice).

    Raises:
        ConfigError: an empty part or an unknown name (the message lists the known ones).
    """
    parts = [p.strip() for p in str(spec).split(CHAIN_SEP)]
    if any(not p for p in parts):
        raise ConfigError(
            f"insertion {spec!r}: empty leaf name; give a leaf or a chain like "
            f"'rrrl{CHAIN_SEP}spiral'"
        )
    bad = [p for p in parts if p not in _REGISTRY]
    if bad:
        raise ConfigError(
            f"unknown insertion {', '.join(map(repr, bad))} in {spec!r}; choose from "
            f"{', '.join(_REGISTRY)}, or chain them with '{CHAIN_SEP}'"
        )
    return tuple(parts)


def leaf_options(spec: str, name: str, options: dict[str, Any]) -> dict[str, Any]:
    """The tending tree's ``leaf=`` that gives ``options`` to the leaf ``name`` of ``spec`` (and
    nothing to the others): ``options`` for a single leaf, ``{name: options}`` for a chain that
    holds it, ``{}`` when ``spec`` does not use ``name``."""
    chain = insertion_chain(spec)
    if name not in chain:
        return {}
    return dict(options) if len(chain) == 1 else {name: dict(options)}


def policy_options(spec: str, policy: str | None) -> dict[str, Any]:
    """The tending tree's keyword arguments that give the rrrl leaf of ``spec`` the policy
    checkpoint ``policy``: ``{"leaf": ...}``, or ``{}`` when there is no policy or ``spec``
    has no rrrl leaf."""
    leaf = leaf_options(spec, "rrrl", {"policy_path": policy}) if policy else {}
    return {"leaf": leaf} if leaf else {}


def check_insertions(specs: Iterable[str]) -> None:
    """Raise ConfigError for the first spec :func:`insertion_chain` refuses."""
    for spec in specs:
        insertion_chain(spec)


def register_insertion_leaf(name: str, factory: LeafFactory, *, in_defaults: bool = True) -> None:
    """Make ``factory`` available as the insertion leaf ``name``.

    Args:
        name: the leaf's name (no ``+``).
        factory: builds the leaf.
        in_defaults: whether a bench or the demo runs it when no leaves are named.

    Raises:
        ConfigError: the name is taken.
    """
    if name in _REGISTRY:
        raise ConfigError(f"insertion leaf {name!r} is already registered")
    if not name or CHAIN_SEP in name:
        raise ConfigError(f"insertion leaf name {name!r} must be non-empty, without '{CHAIN_SEP}'")
    _REGISTRY[name] = factory
    if not in_defaults:
        _NOT_DEFAULT.add(name)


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
