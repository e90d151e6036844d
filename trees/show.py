"""Render behaviour trees without a robot: text (ASCII / Unicode), Graphviz DOT, PNG and SVG.

Trees are built offline (a leaf's ``__init__`` does no I/O), so any tree factory can be drawn:

    >>> from tendtree.trees.catalogue import build_tree
    >>> from tendtree.trees.show import render
    >>> print(render(build_tree("teaching"), "ascii"))  # doctest: +SKIP

Swap slots (:mod:`tendtree.trees.structure`) are drawn with a dashed red outline and the
argument name; the text formats list them under the tree.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour

from tendtree.skills.errors import ConfigError
from tendtree.trees.structure import SLOT_ATTR, tree_structure, walk

#: Output formats of :func:`render`.
FORMATS = ("ascii", "unicode", "dot", "png", "svg")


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
