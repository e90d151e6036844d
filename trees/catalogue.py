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
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path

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


def _coerce_arg(spec: str, name: str, hint: object, value: object) -> object:
    """A ``--arg`` value (a string) converted by the parameter's annotation: numbers, bools and
    strings; anything else is passed on unchanged."""
    if not isinstance(value, str):
        return value
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    members = typing.get_args(hint) if union else (hint,)
    candidates = [t for t in members if t is not type(None)]
    for t in candidates:
        try:
            if t is bool:
                if value.lower() in ("true", "1", "yes"):
                    return True
                if value.lower() in ("false", "0", "no"):
                    return False
                raise ValueError(value)
            if t in (int, float):
                return t(value)
            if t is str:
                return value
            if t is Path:
                return Path(value)
        except ValueError:
            continue
    if candidates and all(t in (bool, int, float) for t in candidates):
        names = "/".join(getattr(t, "__name__", str(t)) for t in candidates)
        raise ConfigError(f"tree {spec!r}: --arg {name}={value!r} is not a {names}")
    return value


def factory_from_spec(
    spec: str,
    args: Mapping[str, object] | None = None,
    context: Mapping[str, object] | None = None,
) -> Callable[[], Behaviour | py_trees.trees.BehaviourTree]:
    """The tree factory named by ``package.module:function``, checked before it is ever called,
    bound to ``args`` (``--arg KEY=VALUE``: strings converted by the parameters' annotations).

    Only a Python function whose return annotation is a py_trees ``Behaviour`` (or
    ``BehaviourTree``) subclass is accepted, and every parameter without a default must be
    given in ``args``: a name such as ``os:system`` must never be called just to find out that
    it does not build a tree.

    ``context`` holds what the caller can offer (``cell_config`` for ``tendtree run``): an
    entry is passed only to a factory with a parameter of that name that ``args`` leaves out.

    Raises:
        ConfigError: missing module or function, a callable that does not declare a behaviour as
            its result, an unknown argument, or a parameter without default left out.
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
    given = dict(args or {})
    params = inspect.signature(fn).parameters
    for k, v in (context or {}).items():
        if k in params and k not in given:
            given[k] = v
    named = {
        n: p
        for n, p in params.items()
        if p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
        and p.kind is not inspect.Parameter.POSITIONAL_ONLY
    }
    unknown = sorted(set(given) - set(named))
    if unknown and not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        raise ConfigError(
            f"tree {spec!r}: unknown argument(s) {', '.join(unknown)}; the factory takes "
            f"{', '.join(named) or 'none'}"
        )
    required = [
        n
        for n, p in params.items()
        if p.default is inspect.Parameter.empty
        and p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
        and n not in given
    ]
    if required:
        raise ConfigError(
            f"tree {spec!r}: the factory needs arguments without defaults "
            f"({', '.join(required)}); give them with --arg KEY=VALUE"
        )
    try:
        hints = typing.get_type_hints(fn)
    except Exception:  # unresolvable annotations: the values stay strings
        hints = {}
    bound = {k: _coerce_arg(spec, k, hints.get(k, object), v) for k, v in given.items()}
    return functools.partial(fn, **bound)


def build_tree(
    spec: str, *, insertion: str = "rrrl", args: Mapping[str, object] | None = None
) -> Behaviour:
    """Build a tree by name without a robot.

    Args:
        spec: a name of :func:`shipped_trees`, ``tending`` (with ``insertion``), or a factory
            ``package.module:function`` (see :func:`factory_from_spec`) called without
            arguments (it may also return a ``py_trees.trees.BehaviourTree``).
        insertion: the insertion leaf of ``tending``, a registered name.
        args: a factory's arguments (``--arg KEY=VALUE``); only for a factory.

    Raises:
        ConfigError: unknown name, missing module or function, or a factory that does not
            return a behaviour.
    """
    if insertion not in insertion_names():
        raise ConfigError(
            f"--insertion must be one of {', '.join(insertion_names())}, got {insertion!r}"
        )
    if args and ":" not in spec:
        raise ConfigError(f"--arg applies to a factory 'package.module:function', not {spec!r}")
    if ":" in spec:
        root = factory_from_spec(spec, args)()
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
