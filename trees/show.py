"""Render behaviour trees without a robot: text (ASCII / Unicode), Graphviz DOT, PNG and SVG.

Trees are built offline (a leaf's ``__init__`` does no I/O), so any tree factory can be drawn:

    >>> from tendtree.trees.show import build_tree, render
    >>> print(render(build_tree("teaching"), "ascii"))  # doctest: +SKIP

*Swap slots* are the leaves a factory lets you replace by argument (``teaching_tree(follow=...)``,
the insertion leaf of the tending tree). A factory marks them by setting the attribute
:data:`SLOT_ATTR` (``swap_slot``) on the node to the argument's name; :func:`mark_slot` does it.
The pictures draw slots with a dashed red outline and the argument name; the text formats list
them under the tree.

The node numbering of :func:`tree_structure` (pre-order, root 0) is the one episode logs use.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour

from tendtree.skills.errors import ConfigError

#: Attribute naming the factory argument that replaces a node (e.g. ``"follow"``).
SLOT_ATTR = "swap_slot"
#: Output formats of :func:`render`.
FORMATS = ("ascii", "unicode", "dot", "png", "svg")
#: Insertion variants of the tending tree.
INSERTIONS = ("none", "spiral", "rrrl")

TreeFactory = Callable[[], Behaviour]


# --- structure ---------------------------------------------------------------------------------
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


# --- the shipped trees ---------------------------------------------------------------------------
def _teaching() -> Behaviour:
    from tendtree.behaviours.ibvs_follow import IbvsFollow
    from tendtree.behaviours.operator_request import DefineGrasp
    from tendtree.trees.teaching import MarkerSpec, teaching_tree

    root = teaching_tree(MarkerSpec())
    for _, _, node in walk(root):  # the factory's replaceable arguments
        if isinstance(node, IbvsFollow) and not getattr(node, SLOT_ATTR, None):
            mark_slot(node, "follow")
        elif isinstance(node, DefineGrasp) and not getattr(node, SLOT_ATTR, None):
            mark_slot(node, "define_grasp")
    return root


class _PosesForDrawing:
    """Stands in for a TaughtSkill when a tending factory needs one to be constructed: the tree's
    structure does not depend on the poses, so a picture needs none of the skill's data."""

    base_T_dgp = np.eye(4)
    base_T_dfp = np.eye(4)


def _tending(insertion: str) -> Behaviour:
    try:
        mod = importlib.import_module("tendtree.trees.tending")
    except ModuleNotFoundError as e:
        raise ConfigError(
            "the tending tree is not part of this installation (tendtree.trees.tending is missing)"
        ) from e
    try:
        root = mod.tending_tree(None, insertion=insertion)
    except (AttributeError, TypeError):  # the factory reads the skill at construction
        root = mod.tending_tree(_PosesForDrawing(), insertion=insertion)
    _mark_insertion_slot(root)
    return root


def _mark_insertion_slot(root: Behaviour) -> None:
    """The insertion leaf (the force guard's child) is the tending tree's ``insertion=`` slot."""
    if any(getattr(n, SLOT_ATTR, None) for _, _, n in walk(root)):
        return
    for _, _, node in walk(root):
        if type(node).__name__ == "ForceGuard" and node.children:
            mark_slot(node.children[0], "insertion")
            return


def _available_insertions() -> tuple[str, ...]:
    """The insertion variants whose leaves are installed (``rrrl`` lives in its own module)."""
    if importlib.util.find_spec("tendtree.trees.tending") is None:
        return ()
    rrrl = importlib.util.find_spec("tendtree.behaviours.rrrl_insert") is not None
    return tuple(i for i in INSERTIONS if i != "rrrl" or rrrl)


def _guided(guide_class: str) -> Behaviour:
    """A teaching baseline (robot carries the part) with its guide leaf in the slot."""
    from tendtree.trees import teaching_methods as tm
    from tendtree.trees.teaching import MarkerSpec

    if guide_class == "pendant":
        from tendtree.behaviours.pendant_teach import PendantTeach

        guide: Behaviour = PendantTeach()
    else:
        from tendtree.behaviours.hand_guide_teach import HandGuideTeach

        guide = HandGuideTeach()
    return tm.guided_teaching_tree(MarkerSpec(), mark_slot(guide, "guide"), method=guide_class)


def _baselines() -> dict[str, TreeFactory]:
    """The teaching baselines (``teaching_methods``) and the tending baselines (the public
    ``*_tree`` factories of ``tendtree.trees.baselines``), where installed."""
    out: dict[str, TreeFactory] = {}
    if importlib.util.find_spec("tendtree.trees.teaching_methods") is not None:
        out["teaching-pendant"] = functools.partial(_guided, "pendant")
        out["teaching-hand-guiding"] = functools.partial(_guided, "hand-guiding")
    if importlib.util.find_spec("tendtree.trees.baselines") is None:
        return out
    mod = importlib.import_module("tendtree.trees.baselines")
    for attr, fn in sorted(vars(mod).items()):
        if (
            attr.endswith("_tree")
            and not attr.startswith("_")
            and callable(fn)
            and getattr(fn, "__module__", "") == mod.__name__
        ):
            out[attr[:-5].replace("_", "-")] = _with_drawing_skill(fn)
    return out


def _with_drawing_skill(factory: Callable[..., Behaviour]) -> TreeFactory:
    def build() -> Behaviour:
        try:
            root = factory(None)
        except (AttributeError, TypeError):
            root = factory(_PosesForDrawing())
        _mark_insertion_slot(root)
        return root

    return build


def shipped_trees() -> dict[str, TreeFactory]:
    """Every tree tendtree ships, by the name ``tendtree show`` accepts."""
    trees: dict[str, TreeFactory] = {"teaching": _teaching}
    for ins in _available_insertions():
        trees[f"tending-{ins}"] = functools.partial(_tending, ins)
    trees.update(_baselines())
    return trees


def build_tree(spec: str, *, insertion: str = "rrrl") -> Behaviour:
    """Build a tree by name without a robot.

    Args:
        spec: ``teaching``, ``tending`` (with ``insertion``), ``tending-<insertion>``, a
            baseline's name, or a factory ``package.module:function`` called without arguments
            (it may also return a ``py_trees.trees.BehaviourTree``).
        insertion: the tending tree's insertion leaf, one of :data:`INSERTIONS`.

    Raises:
        ConfigError: unknown name, missing module or function, or a factory that does not
            return a behaviour.
    """
    if insertion not in INSERTIONS:
        raise ConfigError(f"--insertion must be one of {', '.join(INSERTIONS)}, got {insertion!r}")
    if ":" in spec:
        mod_name, _, fn_name = spec.partition(":")
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as e:
            raise ConfigError(f"cannot import {mod_name!r} for tree {spec!r}: {e}") from e
        fn = getattr(mod, fn_name, None)
        if not callable(fn):
            raise ConfigError(f"{mod_name!r} has no callable {fn_name!r} (tree {spec!r})")
        root = fn()
    elif spec == "tending" or spec.startswith("tending-") and spec[8:] in INSERTIONS:
        root = _tending(spec[8:] if spec.startswith("tending-") else insertion)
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


# --- rendering -----------------------------------------------------------------------------------
def slots_legend(root: Behaviour) -> str:
    """One line per swap slot: ``swap slot  follow=  ->  IBVS follow (IbvsFollow)``."""
    lines = [
        f"swap slot  {getattr(n, SLOT_ATTR)}=  ->  {n.name} ({type(n).__name__})"
        for _, _, n in walk(root)
        if getattr(n, SLOT_ATTR, None)
    ]
    return "\n".join(lines)


def text(root: Behaviour, *, unicode: bool = False) -> str:
    """The py_trees text rendering, followed by the swap slots."""
    body = (py_trees.display.unicode_tree if unicode else py_trees.display.ascii_tree)(root)
    legend = slots_legend(root)
    return body.rstrip("\n") + "\n" + (f"\n{legend}\n" if legend else "")


_STYLE = {  # kind: shape, fill colour (py_trees' palette, lighter for print)
    "sequence": ("box", "#ffd28f"),
    "selector": ("octagon", "#b5eef5"),
    "parallel": ("parallelogram", "#ffe680"),
    "decorator": ("ellipse", "#ececf6"),
    "composite": ("box", "#dddddd"),
    "leaf": ("box", "#eeeeee"),
}
_SLOT_COLOUR = "#c0392b"
_SLOT_FILL = "#fde2de"


def _html(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _esc(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _label(d: dict[str, Any]) -> str:
    small = '<br/><font point-size="9" color="#444444">{}</font>'
    name = f"<b>{_html(d['name'])}</b>"
    if d["kind"] in ("sequence", "selector"):
        sub = f"{d['kind']}, {'memory' if d.get('memory') else 'reactive'}"
    elif d["kind"] == "parallel":
        sub = f"parallel, {d.get('policy', '')}"
    else:
        sub = d["type"].rsplit(".", 1)[-1]
    label = name + small.format(_html(sub))
    if d.get("slot"):
        label += (
            f'<br/><font point-size="10" color="{_SLOT_COLOUR}"><b>swap slot: '
            f"{_html(d['slot'])}=</b></font>"
        )
    return f"<{label}>"


def dot_source(root: Behaviour, *, title: str | None = None) -> str:
    """Graphviz DOT text of the tree, drawn left to right in child order: composites labelled
    with their kind and memory, leaves with their class, swap slots dashed red with the factory
    argument that replaces them."""
    lines = [
        "digraph tree {",
        "  graph [ordering=out, rankdir=LR, nodesep=0.12, ranksep=0.35, "
        'fontname="Helvetica", fontsize=14, labelloc=t, labeljust=l];',
        '  node [fontname="Helvetica", fontsize=11, style="filled,rounded", penwidth=1.0, '
        'margin="0.12,0.04"];',
        '  edge [arrowsize=0.5, color="#666666"];',
    ]
    if title:
        lines.append(f'  label="{_esc(title)}";')
    for d in tree_structure(root):
        shape, fill = _STYLE[d["kind"]]
        style = "filled,rounded" if d["kind"] == "leaf" else "filled"
        attrs = f'shape={shape}, fillcolor="{fill}", style="{style}", label={_label(d)}'
        if d.get("slot"):
            attrs = (
                f'shape={shape}, fillcolor="{_SLOT_FILL}", style="{style},dashed", '
                f'color="{_SLOT_COLOUR}", penwidth=2.4, label={_label(d)}'
            )
        lines.append(f"  n{d['id']} [{attrs}];")
        if d["parent"] >= 0:
            lines.append(f"  n{d['parent']} -> n{d['id']};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def have_graphviz() -> bool:
    """Whether Graphviz's ``dot`` program is on the PATH."""
    return shutil.which("dot") is not None


def render(
    root: Behaviour, fmt: str, out: str | Path | None = None, *, title: str | None = None
) -> str:
    """Render ``root`` as ``fmt`` (:data:`FORMATS`).

    Args:
        root: the tree.
        fmt: ascii, unicode, dot, png or svg.
        out: the file to write; required for png (binary). When omitted, text formats are only
            returned.
        title: a caption for the picture formats.

    Returns:
        The text (ascii/unicode/dot/svg), or the path written (png).

    Raises:
        ConfigError: unknown format, png without ``out``, or Graphviz missing for png/svg.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt in ("ascii", "unicode"):
        result = text(root, unicode=fmt == "unicode")
    else:
        result = dot_source(root, title=title)
        if fmt in ("png", "svg"):
            if not have_graphviz():
                raise ConfigError(
                    f"--format {fmt} needs Graphviz's 'dot' program (apt-get "
                    "install graphviz); --format dot or ascii work without it"
                )
            if fmt == "png" and out is None:
                raise ConfigError("--format png needs --out FILE")
            proc = subprocess.run(
                ["dot", f"-T{fmt}", "-Gdpi=150"] if fmt == "png" else ["dot", f"-T{fmt}"],
                input=result.encode(),
                capture_output=True,
                check=False,
            )
            if proc.returncode != 0:
                err = proc.stderr.decode(errors="replace").strip()
                raise ConfigError(f"Graphviz failed: {err}")
            if fmt == "png":
                p = Path(out)  # type: ignore[arg-type]
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(proc.stdout)
                return str(p)
            result = proc.stdout.decode()
    if out is not None:
        p = Path(out)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(result)
    return result
