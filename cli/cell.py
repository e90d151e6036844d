"""``tendtree cell``: print the effective cell configuration as TOML."""

from __future__ import annotations

import argparse

from tendtree.cli.common import add_cell_args, load_cell


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cell",
        help="print the effective cell configuration as TOML",
        description="Print the cell configuration (the default, or --cell F) as "
        "TOML: a starting point for your own cell.",
    )
    add_cell_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(load_cell(args).to_toml(), end="")
    return 0
