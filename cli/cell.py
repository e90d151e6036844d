"""``tendtree cell``: print the effective cell configuration as TOML."""

from __future__ import annotations

import argparse

from tendtree.cli import options
from tendtree.cli.common import add_cell_args, add_population_seed_arg, load_cell


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cell",
        help="print the effective cell configuration as TOML",
        description="Print the cell configuration (the default, or --cell F) as "
        "TOML: a starting point for your own cell. With --population-cell I: cell I of the "
        "population that `tendtree bench --population N --population-seed S` draws (--cell "
        "then supplies the keys the population does not draw), e.g. to tend, bench or "
        "fine-tune on a cell where a population bench failed.",
    )
    add_cell_args(p)
    p.add_argument(
        "--population-cell",
        type=options.integer(0, 9_999),
        metavar="I",
        help="print cell I (0-based, as bench.json's cells and --cells count) of the drawn "
        "population instead",
    )
    add_population_seed_arg(p, "--population-cell: seed of the drawn population (0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.population_cell is None:
        print(load_cell(args).to_toml(), end="")
        return 0
    from tendtree.sim.population import draw_cells

    base = load_cell(argparse.Namespace(cell=args.cell, seed=None))
    cfg = draw_cells(args.population_cell + 1, args.population_seed, base)[-1]
    if args.seed is not None:
        cfg = cfg.replace(seed=int(args.seed))
    print(
        f"# cell {args.population_cell} of the population drawn with population seed "
        f"{args.population_seed} (tendtree.sim.population)"
    )
    print(cfg.to_toml(), end="")
    return 0
