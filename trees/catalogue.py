"""Every tree tendtree ships, by the name ``tendtree show`` draws it under, built offline.

=========================  =====================================================================
name                       tree
=========================  =====================================================================
``teaching``               the IBVS teaching tree (``teaching-<method>`` for the other registered
                           teaching methods: ``teaching-pendant``, ``teaching-hand-guiding``)
``tending-<insertion>``    the tending tree with a registered insertion leaf
                           (``tending-none``, ``tending-spiral``, ``tending-rrrl``)
``taught-pose-only``,      the tending baselines of :mod:`tendtree.trees.baselines`
``spiral``
=========================  =====================================================================

The names come from the registries (:mod:`tendtree.trees.teaching_methods`,
:mod:`tendtree.behaviours.insertion_leaves`); a factory ``package.module:function`` is drawn too
when it is a Python function annotated to return a py_trees behaviour whose parameters all have
defaults (anything else is refused without being called).
"""

from __future__ import annotations

import functools
import importlib
import inspect
import typing
from collections.abc import Callable

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour

from tendtree.behaviours.insertion_leaves import insertion_names
from tendtree.skills.errors import ConfigError
from tendtree.trees.baselines import BASELINE_TREES
from tendtree.trees.teaching import MarkerSpec
from tendtree.trees.teaching_methods import TEACHING_METHODS
from tendtree.trees.tending import tending_tree

TreeFactory = Callable[[], Behaviour]


class _PosesForDrawing:
    """Stands in for a TaughtSkill when a tending factory needs one to be constructed: the tree's
    structure does not depend on the poses, so a picture needs none of the skill's data."""

    base_T_dgp = np.eye(4)
    base_T_dfp = np.eye(4)


def _teaching(method: str) -> Behaviour:
    return TEACHING_METHODS[method].build(MarkerSpec())


def _tending(insertion: str) -> Behaviour:
    return tending_tree(_PosesForDrawing(), insertion=insertion)


def _baseline(factory: Callable[..., Behaviour]) -> Behaviour:
    return factory(_PosesForDrawing())


def teaching_tree_name(method: str) -> str:
    """The catalogue name of a teaching method's tree (``teaching`` for the paper's method)."""
    return "teaching" if method == "ibvs" else f"teaching-{method}"


def shipped_trees() -> dict[str, TreeFactory]:
    """Every tree tendtree ships, by the name ``tendtree show`` accepts."""
    trees: dict[str, TreeFactory] = {
        teaching_tree_name(m): functools.partial(_teaching, m) for m in TEACHING_METHODS
    }
    for ins in insertion_names():
        trees[f"tending-{ins}"] = functools.partial(_tending, ins)
    for name, factory in BASELINE_TREES.items():
        trees[name] = functools.partial(_baseline, factory)
    return trees


def _returns_behaviour(fn: Callable[..., object]) -> bool:
    """Whether ``fn`` declares (by its return annotation) that it returns a behaviour or tree."""
    try:
        hint = typing.get_type_hints(fn).get("return")
    except Exception:  # an annotation that does not resolve declares nothing usable
        return False
    return isinstance(hint, type) and issubclass(hint, (Behaviour, py_trees.trees.BehaviourTree))


def factory_from_spec(spec: str) -> Callable[[], Behaviour | py_trees.trees.BehaviourTree]:
    """The tree factory named by ``package.module:function``, checked before it is ever called.

    Only a Python function whose return annotation is a py_trees ``Behaviour`` (or
    ``BehaviourTree``) subclass and whose parameters all have defaults is accepted: a name such
    as ``os:system`` must never be called just to find out that it does not build a tree.

    Raises:
        ConfigError: missing module or function, a callable that does not declare a behaviour as
            its result, or parameters without defaults.
    """
    mod_name, _, fn_name = spec.partition(":")
    if not mod_name or not fn_name:
        raise ConfigError(f"tree {spec!r}: expected 'package.module:function'")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as e:
        raise ConfigError(f"cannot import {mod_name!r} for tree {spec!r}: {e}") from e
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise ConfigError(f"{mod_name!r} has no callable {fn_name!r} (tree {spec!r})")
    if not inspect.isfunction(fn) or not _returns_behaviour(fn):
        raise ConfigError(
            f"tree {spec!r}: {fn_name!r} is not a tree factory; a factory is a Python function "
            "annotated to return a py_trees behaviour, e.g. "
            "'def my_tree() -> py_trees.behaviour.Behaviour' (it was not called)"
        )
    required = [
        p.name
        for p in inspect.signature(fn).parameters.values()
        if p.default is inspect.Parameter.empty
        and p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    ]
    if required:
        raise ConfigError(
            f"tree {spec!r}: the factory needs arguments without defaults "
            f"({', '.join(required)}); give them defaults to draw it"
        )
    return typing.cast(Callable[[], Behaviour | py_trees.trees.BehaviourTree], fn)


def build_tree(spec: str, *, insertion: str = "rrrl") -> Behaviour:
    """Build a tree by name without a robot.

    Args:
        spec: a name of :func:`shipped_trees`, ``tending`` (with ``insertion``), or a factory
            ``package.module:function`` (see :func:`factory_from_spec`) called without
            arguments (it may also return a ``py_trees.trees.BehaviourTree``).
        insertion: the insertion leaf of ``tending``, a registered name.

    Raises:
        ConfigError: unknown name, missing module or function, or a factory that does not
            return a behaviour.
    """
    if insertion not in insertion_names():
        raise ConfigError(
            f"--insertion must be one of {', '.join(insertion_names())}, got {insertion!r}"
        )
    if ":" in spec:
        root = factory_from_spec(spec)()
    elif spec == "tending":
        root = _tending(insertion)
    else:
        table = shipped_trees()
        if spec not in table:
            raise ConfigError(
                f"unknown tree {spec!r}; known: {', '.join(sorted(table))}, "
                "or a factory 'package.module:function'"
            )
        root = table[spec]()
    if isinstance(root, py_trees.trees.BehaviourTree):
        root = root.root
    if not isinstance(root, Behaviour):
        raise ConfigError(
            f"tree {spec!r}: the factory returned {type(root).__name__}, not a py_trees behaviour"
        )
    return root
