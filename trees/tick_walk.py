"""One tick of a py_trees tree as plain calls: py_trees' semantics without its generators.

py_trees ticks a tree through nested generators: every node's ``tick()`` is a generator that
yields its descendants and then itself, so a tick of a depth-3 tree costs a generator per node,
a ``next`` per yield at every level above it, a debug f-string per node (built even when debug
logging is off) and a ``list(Status)`` per status check. At 500 Hz that was about a quarter of
the tick of a tending episode.

:func:`tick` walks the tree with one function call per node and calls ``visit(node)`` exactly
where py_trees' ``root.tick()`` yields ``node``: the same nodes, in the same order, with the
same statuses, and the same ``initialise``/``update``/``terminate``/``stop`` calls in the same
order (tests/test_tick_walk.py compares both on random trees with random leaf statuses and
pre-emptions). Each walker below is a transcription of the py_trees 2.x ``tick`` it replaces:
the leaf (``Behaviour.tick``), ``Sequence``, ``Selector``, ``Parallel``, ``Decorator`` and our
:class:`~tendtree.behaviours.force_guard.ForceGuard`; the comparisons ``==``/``!=`` on
``Status`` are written ``is``/``is not`` (an ``Enum`` compares by identity). A node of another
class whose ``tick`` is its own (``EternalGuard``, ``OneShot``, a user's composite) is ticked
by its own generator, its nodes visited as they are yielded; like every py_trees tick, it must
yield itself last. With py_trees' debug logging on (``py_trees.logging.level`` below INFO) the
whole tick runs through py_trees' generators, so its debug output is unchanged.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import py_trees
from py_trees import logging as pt_logging
from py_trees.behaviour import Behaviour
from py_trees.common import ParallelPolicy, Status

from tendtree.behaviours.force_guard import ForceGuard

#: Called for every node ticked, at the point where py_trees' tick generator yields it.
Visit = Callable[[Behaviour], None]
_Walker = Callable[[Any, Visit], None]

_RUNNING = Status.RUNNING
_SUCCESS = Status.SUCCESS
_FAILURE = Status.FAILURE
_INVALID = Status.INVALID
_STATUSES = tuple(Status)


def tick(root: Behaviour, visit: Visit) -> None:
    """Tick ``root`` once, calling ``visit(node)`` for every node as py_trees' tick yields it."""
    if pt_logging.level < pt_logging.Level.INFO:
        for node in root.tick():
            visit(node)
        return
    _walk(root, visit)


def _walk(node: Behaviour, visit: Visit) -> None:
    cls = type(node)
    walker = _BY_CLASS.get(cls)
    if walker is None:
        walker = _BY_CLASS[cls] = _BY_TICK.get(cls.tick, _generator)
    walker(node, visit)


def _generator(node: Behaviour, visit: Visit) -> None:
    for n in node.tick():
        visit(n)


def _checked(node: Behaviour, new_status: Status) -> Status:
    if new_status not in _STATUSES:
        node.logger.error(
            "A behaviour returned an invalid status, setting to INVALID "
            f"[{new_status}][{node.name}]"
        )
        return _INVALID
    return new_status


def _update(node: Behaviour, visit: Visit) -> None:
    # the end of Behaviour.tick and Decorator.tick: update, stop unless running, yield
    new_status = node.update()
    if new_status not in _STATUSES:
        new_status = _checked(node, new_status)
    if new_status is not _RUNNING:
        node.stop(new_status)
    node.status = new_status
    visit(node)


def _leaf(node: Behaviour, visit: Visit) -> None:
    # Behaviour.tick
    if node.status is not _RUNNING:
        node.initialise()
    _update(node, visit)


def _decorator(node: py_trees.decorators.Decorator, visit: Visit) -> None:
    # Decorator.tick
    if node.status is not _RUNNING:
        node.initialise()
    _walk(node.decorated, visit)
    _update(node, visit)


def _force_guard(node: ForceGuard, visit: Visit) -> None:
    # ForceGuard.tick
    if node.trip():
        visit(node)
        return
    _decorator(node, visit)


def _sequence(node: py_trees.composites.Sequence, visit: Visit) -> None:
    # Sequence.tick
    children = node.children
    index = 0
    if node.status is not _RUNNING:
        node.current_child = children[0] if children else None
        for child in children:
            if child.status is not _INVALID:
                child.stop(_INVALID)
        node.initialise()
    elif node.memory and node.current_child is not None:
        index = children.index(node.current_child)
    else:
        node.current_child = children[0] if children else None
    if not children:
        node.current_child = None
        node.stop(_SUCCESS)
        visit(node)
        return
    for child in itertools.islice(children, index, None):
        _walk(child, visit)
        if child.status is not _SUCCESS:
            if not node.memory:
                for later in itertools.islice(children, index + 1, None):
                    if later.status is not _INVALID:
                        later.stop(_INVALID)
            if child.status is not _RUNNING:
                node.stop(child.status)
            else:
                node.status = child.status
            visit(node)
            return
        try:
            node.current_child = children[index + 1]
            index += 1
        except IndexError:
            pass
    node.stop(_SUCCESS)
    visit(node)


def _selector(node: py_trees.composites.Selector, visit: Visit) -> None:
    # Selector.tick
    children = node.children
    if node.status is not _RUNNING:
        node.current_child = children[0] if children else None
        node.initialise()
    if not children:
        node.current_child = None
        node.stop(_FAILURE)
        visit(node)
        return
    if node.memory:
        assert node.current_child is not None
        index = children.index(node.current_child)
        for child in itertools.islice(children, None, index):
            if child.status is not _INVALID:
                child.stop(_INVALID)
    else:
        index = 0
    previous = node.current_child
    for child in itertools.islice(children, index, None):
        _walk(child, visit)
        if child.status is _RUNNING or child.status is _SUCCESS:
            node.current_child = child
            if previous is None or previous != child:
                # interrupted: invalidate everything of lower priority
                passed = False
                for other in children:
                    if passed and other.status is not _INVALID:
                        other.stop(_INVALID)
                    passed = True if other == child else passed
            if child.status is _SUCCESS:
                node.stop(child.status)
            else:
                node.status = child.status
            visit(node)
            return
    node.stop(_FAILURE)
    node.current_child = children[-1] if children else None
    visit(node)


def _parallel(node: py_trees.composites.Parallel, visit: Visit) -> None:
    # Parallel.tick
    node.validate_policy_configuration()
    children = node.children
    if node.status is not _RUNNING:
        for child in children:
            if child.status is not _INVALID:
                child.stop(_INVALID)
        node.current_child = None
        node.initialise()
    if not children:
        node.current_child = None
        node.stop(_SUCCESS)
        visit(node)
        return
    policy = node.policy
    for child in children:
        if policy.synchronise and child.status is _SUCCESS:
            continue
        _walk(child, visit)
    new_status = _RUNNING
    node.current_child = children[-1]
    failed = next((c for c in children if c.status is _FAILURE), None)
    if failed is not None:
        node.current_child = failed
        new_status = _FAILURE
    elif isinstance(policy, ParallelPolicy.SuccessOnAll):
        if all(c.status is _SUCCESS for c in children):
            new_status = _SUCCESS
            node.current_child = children[-1]
    elif isinstance(policy, ParallelPolicy.SuccessOnOne):
        for child in reversed(children):
            if child.status is _SUCCESS:
                new_status = _SUCCESS
                node.current_child = child
                break
    elif isinstance(policy, ParallelPolicy.SuccessOnSelected):
        if all(c.status is _SUCCESS for c in policy.children):
            new_status = _SUCCESS
            node.current_child = policy.children[-1]
    else:
        raise RuntimeError(
            f"this parallel has been configured with an unrecognised policy [{type(policy)}]"
        )
    if new_status is not _RUNNING:
        node.stop(new_status)
    node.status = new_status
    visit(node)


#: The walker of each py_trees ``tick`` transcribed above, by the function object.
_BY_TICK: dict[object, _Walker] = {
    Behaviour.tick: _leaf,
    py_trees.decorators.Decorator.tick: _decorator,
    ForceGuard.tick: _force_guard,
    py_trees.composites.Sequence.tick: _sequence,
    py_trees.composites.Selector.tick: _selector,
    py_trees.composites.Parallel.tick: _parallel,
}
_BY_CLASS: dict[type, _Walker] = {}
