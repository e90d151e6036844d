"""The ``tendtree`` command line. Each command lives in its own module of :mod:`tendtree.cli`,
named after the command (``tendtree bench`` is :mod:`tendtree.cli.bench`), which exposes
``register(subparsers)``; this module only collects them."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from tendtree.skills.errors import TendtreeError

#: Command modules, in the order ``tendtree --help`` lists them.
COMMANDS = (
    "demo",
    "teach",
    "tend",
    "bench",
    "run",
    "train",
    "show",
    "log",
    "view",
    "cell",
    "doctor",
    "ursim",
    "calibrate",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tendtree",
        description="Teach and tend contact-rich tasks with behaviour trees (MuJoCo cell or UR5e).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"tendtree.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv[1:]  # the command's own arguments (a command that forwards them re-parses)
    try:
        return int(args.func(args) or 0)
    except TendtreeError as e:
        print(f"tendtree {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a file the command reads or writes: name it, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"tendtree {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tendtree {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
