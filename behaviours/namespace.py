"""An episode's blackboard namespace: read it whole, clear it.

py_trees' blackboard is a process-wide singleton; every episode works under its own namespace
(``/bench/spiral/perfect/3``), and whoever runs episodes one after another clears the namespace
when one ends. These helpers go through py_trees' own API (``Blackboard.keys``, ``get``,
``unset``), never into its storage.
"""

from __future__ import annotations

from typing import Any

from py_trees.blackboard import Blackboard


def _prefix(namespace: str) -> str:
    return "/" + namespace.strip("/") + "/"


def namespace_keys(namespace: str) -> list[str]:
    """The absolute keys under ``namespace`` that hold a value, sorted."""
    prefix = _prefix(namespace)
    return sorted(k for k in Blackboard.keys() if k.startswith(prefix) and Blackboard.exists(k))


def snapshot(namespace: str) -> dict[str, Any]:
    """The values under ``namespace`` by their names relative to it."""
    prefix = _prefix(namespace)
    return {k[len(prefix) :]: Blackboard.get(k) for k in namespace_keys(namespace)}


def clear_namespace(namespace: str) -> None:
    """Unset every value under ``namespace`` (the keys' registrations stay with their clients)."""
    for k in namespace_keys(namespace):
        Blackboard.unset(k)
