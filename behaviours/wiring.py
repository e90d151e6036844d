"""Who writes and who reads each blackboard key of a tree, and the check that every input has a
writer.

A leaf that reads a key nobody writes fails only when it is ticked, after the robot has already
picked and carried the part; the usual cause is a leaf built with another namespace than its
tree. :func:`check_inputs` finds that when the tree is set up: every key a behaviour registers
for reading must be written by some behaviour of the same tree or already hold a value (an input
the caller put on the blackboard). The error names the key, the reader and the writers of the
same key name under other namespaces (the fix is then the reader's ``namespace=``).

Keys are the absolute names py_trees' clients register (``/tendtree/base_T_dgp``); the
registrations are read through the clients' ``read`` and ``write`` sets.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import py_trees
from py_trees.blackboard import Blackboard

from tendtree.skills.errors import TendtreeError


class WiringError(TendtreeError):
    """A behaviour reads a blackboard key that nothing in its tree writes."""


@dataclass(frozen=True)
class KeyUse:
    """One key of a tree: its absolute name and the behaviours that write and read it."""

    key: str
    writers: tuple[str, ...]
    readers: tuple[str, ...]


def node_path(node: py_trees.behaviour.Behaviour) -> str:
    """The node's names from the root, joined by " / " (``Tend / Pick``)."""
    names = []
    n: py_trees.behaviour.Behaviour | None = node
    while n is not None:
        names.append(n.name)
        n = n.parent
    return " / ".join(reversed(names))


def _registrations(node: py_trees.behaviour.Behaviour) -> tuple[set[str], set[str]]:
    reads: set[str] = set()
    writes: set[str] = set()
    for client in node.blackboards:
        reads |= set(client.read)
        writes |= set(client.write) | set(client.exclusive)
    return reads, writes


def key_uses(root: py_trees.behaviour.Behaviour) -> list[KeyUse]:
    """Every key the tree under ``root`` registers, sorted by name."""
    writers: dict[str, list[str]] = {}
    readers: dict[str, list[str]] = {}
    for node in root.iterate():
        reads, writes = _registrations(node)
        for k in writes:
            writers.setdefault(k, []).append(node.name)
        for k in reads:
            readers.setdefault(k, []).append(node.name)
    return [
        KeyUse(k, tuple(writers.get(k, ())), tuple(readers.get(k, ())))
        for k in sorted(set(writers) | set(readers))
    ]


def written_keys(root: py_trees.behaviour.Behaviour) -> set[str]:
    """The absolute keys some behaviour of the tree registers for writing."""
    return {u.key for u in key_uses(root) if u.writers}


def input_keys(root: py_trees.behaviour.Behaviour) -> set[str]:
    """The absolute keys the tree reads and no behaviour of it writes (the caller's inputs)."""
    return {u.key for u in key_uses(root) if u.readers and not u.writers}


def _leaf_name(key: str) -> str:
    return key.rstrip("/").rsplit("/", 1)[-1]


def missing_inputs(
    root: py_trees.behaviour.Behaviour, nodes: Iterable[py_trees.behaviour.Behaviour] | None = None
) -> list[str]:
    """One message per key read by ``nodes`` (default: every node of the tree) that no
    behaviour of the tree writes and that holds no value."""
    uses = key_uses(root)
    written = {u.key for u in uses if u.writers}
    by_name: dict[str, list[KeyUse]] = {}
    for u in uses:
        if u.writers:
            by_name.setdefault(_leaf_name(u.key), []).append(u)
    problems = []
    for node in root.iterate() if nodes is None else nodes:
        reads, _ = _registrations(node)
        for key in sorted(reads - written):
            if Blackboard.exists(key):
                continue
            elsewhere = by_name.get(_leaf_name(key), [])
            if elsewhere:
                hint = "; ".join(
                    f"'{w}' writes it as {u.key}" for u in elsewhere for w in u.writers
                )
                fix = f" (build '{node.name}' with the namespace of its tree: {hint})"
            else:
                fix = (
                    " and no behaviour of the tree writes a key of that name: add its writer "
                    "before the leaf, or set the key before the run"
                )
            problems.append(f"'{node_path(node)}' reads {key}, which nothing writes{fix}")
    return problems


def check_inputs(root: py_trees.behaviour.Behaviour) -> None:
    """Raise :class:`WiringError` listing every unwritten input of the tree (see the module
    docstring)."""
    problems = missing_inputs(root)
    if problems:
        raise WiringError("blackboard inputs without a writer: " + "; ".join(problems))
