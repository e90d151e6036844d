"""Command-line option types: every option is checked when it is parsed, before any work starts.

argparse calls these with the option's text; a bad value becomes ``tendtree CMD: error:
argument --x: <why>`` and exit status 2. Output paths are checked for being writable here, so a
30-second teaching run never ends in a traceback about its ``--out``.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from tendtree.skills.errors import ConfigError

#: Trials and workers a bench accepts (a billion trials would only build a list of specs).
MAX_TRIALS = 1_000_000
MAX_SEED = 2**31 - 1


def integer(lo: int, hi: int) -> Callable[[str], int]:
    """An integer in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return v

    parse.__name__ = "integer"
    return parse


def number(lo: float, hi: float, *, open_low: bool = False) -> Callable[[str], float]:
    """A finite number in [lo, hi] (or (lo, hi] with ``open_low``); nan and inf are refused."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        low_ok = v > lo if open_low else v >= lo
        if not (math.isfinite(v) and low_ok and v <= hi):
            bracket = "(" if open_low else "["
            raise argparse.ArgumentTypeError(f"{text} is outside {bracket}{lo:g}, {hi:g}]")
        return v

    parse.__name__ = "number"
    return parse


seed = integer(0, MAX_SEED)

#: Seeds a sweep accepts in one list.
MAX_SEEDS = 10_000


def seed_list(text: str) -> list[int]:
    """Seeds as ``0-9``, ``0,3,7`` or ``0-4,10``: in order, duplicates dropped."""
    out: list[int] = []
    for part in text.split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            a = seed(lo)
            b = seed(hi) if dash else a
        except argparse.ArgumentTypeError as e:
            raise argparse.ArgumentTypeError(f"{text!r}: {e}; give seeds as 0-9 or 0,3,7") from None
        if b < a:
            raise argparse.ArgumentTypeError(f"{text!r}: the range {part.strip()} is empty")
        if len(out) + b - a + 1 > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"{text!r}: more than {MAX_SEEDS} seeds")
        out.extend(range(a, b + 1))
    return list(dict.fromkeys(out))


def names(
    choices: Callable[[], Sequence[str]] | Sequence[str],
    check: Callable[[str], object] | None = None,
) -> Callable[[str], list[str]]:
    """A non-empty comma-separated list of known names (order kept, duplicates dropped); with
    ``check``, an item is valid when ``check(item)`` raises no ConfigError (e.g. an insertion
    chain ``rrrl+spiral``) instead of when it is one of ``choices``."""

    def parse(text: str) -> list[str]:
        known = list(choices() if callable(choices) else choices)
        items = [s.strip() for s in text.split(",")]
        if not text.strip() or any(not s for s in items):
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a comma-separated list of names; use {','.join(known)}"
            )
        if check is not None:
            for item in items:
                checked(check)(item)
            return list(dict.fromkeys(items))
        bad = [s for s in items if s not in known]
        if bad:
            raise argparse.ArgumentTypeError(
                f"unknown {', '.join(bad)}; choose from {', '.join(known)}"
            )
        return list(dict.fromkeys(items))

    parse.__name__ = "names"
    return parse


def checked(check: Callable[[str], object]) -> Callable[[str], str]:
    """An argument that ``check`` accepts (its ConfigError becomes argparse's usage error)."""

    def parse(text: str) -> str:
        try:
            check(text)
        except ConfigError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return text

    parse.__name__ = getattr(check, "__name__", "value")
    return parse


def _writable_parent(p: Path) -> None:
    parent = p.parent
    while not parent.exists():  # the first existing ancestor must let us create the rest
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{p}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{p}: cannot write in {parent} (permission denied)")


def output_file(text: str) -> Path:
    """A file to write: not a folder, in a folder that exists or can be created, writable."""
    p = Path(text)
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{p} is a folder; give a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise argparse.ArgumentTypeError(f"{p} exists and is read-only")
    _writable_parent(p)
    return p


def output_dir(text: str) -> Path:
    """A folder to write into: an existing writable folder, or one that can be created."""
    p = Path(text)
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path")
    if p.exists():
        if not p.is_dir():
            raise argparse.ArgumentTypeError(f"{p} exists and is not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{p} is a read-only folder")
        return p
    _writable_parent(p)
    return p


def new_dir(text: str) -> Path:
    """A folder that does not exist yet or is empty (nothing in it is ever overwritten)."""
    p = output_dir(text)
    if p.exists() and any(p.iterdir()):
        raise argparse.ArgumentTypeError(f"{p} is not empty; give a new folder")
    return p


def skill_dir_out(text: str) -> Path:
    """Where a taught skill goes: a new or empty folder, or a taught skill to replace."""
    from tendtree.skills.taught_skill import SKILL_JSON

    p = output_dir(text)
    if p.exists() and any(p.iterdir()) and not (p / SKILL_JSON).is_file():
        raise argparse.ArgumentTypeError(
            f"{p} is not empty and holds no taught skill ({SKILL_JSON}); it is never replaced"
        )
    return p


def key_value(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` (a factory's argument): KEY a Python identifier."""
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with KEY a name, got {text!r}")
    return key, value


def add_arg_option(p: argparse.ArgumentParser) -> None:
    """``--arg KEY=VALUE`` (repeatable): arguments of a tree factory."""
    p.add_argument(
        "--arg",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an argument of the tree factory (repeatable); converted by its annotation",
    )


def factory_args(pairs: Sequence[tuple[str, str]]) -> dict[str, str]:
    """The ``--arg`` pairs as a dict; a key given twice is refused (a ConfigError)."""

    out: dict[str, str] = {}
    for k, v in pairs:
        if k in out:
            raise ConfigError(f"--arg {k} given twice")
        out[k] = v
    return out
