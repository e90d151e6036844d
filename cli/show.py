"""``tendtree show``: draw a tree without a robot (text, DOT, PNG or SVG)."""

from __future__ import annotations

import argparse
import sys

from tendtree.behaviours.insertion_leaves import insertion_names
from tendtree.cli import options
from tendtree.trees.catalogue import build_tree, shipped_trees
from tendtree.trees.show import FORMATS, render


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "show",
        help="render a behaviour tree (ascii, unicode, dot, png, svg) without a robot",
        description="Render a tree offline. TREE is 'teaching', 'tending' (with --insertion), a "
        "baseline's name, or a factory 'package.module:function' (its arguments "
        "with --arg KEY=VALUE; anything that is not a function annotated to return a py_trees "
        "behaviour is refused without being called). Swap slots (the "
        "leaves a factory lets you replace) are drawn dashed red. PNG/SVG need "
        "Graphviz (apt-get install graphviz).",
    )
    p.add_argument("tree", metavar="TREE", nargs="?", help="the tree to draw (--list: the names)")
    p.add_argument("--format", choices=FORMATS, default="unicode", help="output format")
    p.add_argument("--out", metavar="F", help="write to F (required for png)")
    p.add_argument(
        "--insertion",
        choices=insertion_names(),
        default="rrrl",
        help="the tending tree's insertion leaf",
    )
    options.add_arg_option(p)
    p.add_argument("--list", action="store_true", help="list the shipped trees and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.list or not args.tree:
        print("\n".join(sorted(shipped_trees())))
        return 0 if args.list else 2
    root = build_tree(args.tree, insertion=args.insertion, args=options.factory_args(args.arg))
    title = f"{args.tree}" + (f" (insertion={args.insertion})" if args.tree == "tending" else "")
    pictured = args.format in ("png", "svg")
    result = render(root, args.format, args.out, title=title if pictured else None)
    if args.out:
        print(f"{args.format} written to {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(result)
    return 0
