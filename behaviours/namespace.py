"""An episode's blackboard namespace: read it whole, clear it.

py_trees' blackboard is a process-wide singleton; every episode works under its own namespace
(``/bench/spiral/perfect/3``), and whoever runs episodes one after another clears the namespace
when one ends. These helpers go through py_trees' own API (``Blackboard.keys``, ``get``,
``unset``), never into its storage.

A tree carries its namespace (:func:`tag_namespace`, set by the tree factories), so that it is
given once: :func:`tree_namespace` reads it back and refuses a leaf built with another one.
"""

from __future__ import annotations

from typing import Any

from py_trees.blackboard import Blackboard

from tendtree.skills.errors import TendtreeError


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


#: The attribute of a tree's root that names the namespace its episode works under.
_TAG = "tendtree_namespace"


def normalised(namespace: str) -> str:
    """``/a/b`` for ``a/b``, ``/a/b/`` and ``/a/b``."""
    return "/" + namespace.strip("/")


def tag_namespace(root: Any, namespace: str) -> Any:
    """Mark ``root`` as a tree whose episode works under ``namespace``; returns ``root``.

    The tree factories tag what they build, so that the runner reads the namespace from the tree
    (it is given once, to the factory)."""
    setattr(root, _TAG, normalised(namespace))
    return root


def _node_namespaces(root: Any) -> list[tuple[str, str]]:
    """(node name, namespace) of every node that declares one (the tendtree leaves)."""
    out = []
    for node in root.iterate():
        ns = getattr(node, "namespace", None)
        if isinstance(ns, str):
            out.append((node.name, normalised(ns)))
    return out


def tree_namespace(root: Any) -> str | None:
    """The namespace of the tree under ``root``: its tag, else the one its leaves share, else
    None (a tree of behaviours that declare none).

    Raises:
        TendtreeError: the leaves disagree (with the tag or with one another); the message names
            the leaf and the namespace it should have been built with.
    """
    tagged = getattr(root, _TAG, None)
    nodes = _node_namespaces(root)
    ns = tagged if tagged is not None else (nodes[0][1] if nodes else None)
    if ns is None:
        return None
    for name, node_ns in nodes:
        if node_ns != ns:
            where = "tagged on the tree" if tagged is not None else f"of '{nodes[0][0]}'"
            raise TendtreeError(
                f"'{name}' works under the blackboard namespace {node_ns}, but the tree "
                f"'{root.name}' runs under {ns} ({where}): build it with namespace='{ns}'"
            )
    return ns
