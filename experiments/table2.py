"""The paper's Table II in the simulated cell: the rows, their labels as the paper words them,
the paper's own figures, and the Markdown table of a bench's rows.

A row is (teaching method, insertion leaf): ``("ibvs", "rrrl")`` is "IBVS + RRRL (ours)". Its
groups are ``perfect`` (the holder where taught) and ``uncertainty`` (the holder displaced
2-4 mm, unknown to the robot); :mod:`tendtree.experiments.bench` runs them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: The two groups of trials.
GROUPS = ("perfect", "uncertainty")

#: Table II row label of each insertion leaf.
ROW_LABELS = {
    "none": "Taught pose only (no search)",
    "spiral": "Taught pose + spiral searching",
    "rrrl": "Taught pose + RRRL (ours)",
}

#: Table II row label of each (teaching method, insertion leaf), as in the paper.
PAPER_ROW_LABELS = {
    ("pendant", "none"): "Only teach-pendant",
    ("pendant", "spiral"): "Teach-pendant + spiral searching",
    ("pendant", "rrrl"): "Teach-pendant + RRRL",
    ("hand-guiding", "none"): "Only hand-guiding",
    ("hand-guiding", "spiral"): "Hand-guiding + spiral searching",
    ("hand-guiding", "rrrl"): "Hand-guiding + RRRL",
    ("ibvs", "none"): "Only IBVS",
    ("ibvs", "spiral"): "IBVS + spiral searching",
    ("ibvs", "rrrl"): "IBVS + RRRL (ours)",
}

#: The paper's Table II: (successes perfect, successes uncertainty) [%], max contact force [N].
PAPER_TABLE2 = {
    ("pendant", "none"): ((55, 17), 15.0),
    ("hand-guiding", "none"): ((33, 5), 15.0),
    ("pendant", "spiral"): ((69, 47), 35.0),
    ("hand-guiding", "spiral"): ((51, 33), 35.0),
    ("ibvs", "rrrl"): ((95, 91), 15.0),
}

#: The teaching of a skill loaded from a directory (``tendtree bench --skill DIR``).
LOADED_SKILL = "skill"


def row_label(teaching: str, insertion: str) -> str:
    """The Table II label of a bench row: the paper's wording for a teaching method and an
    insertion leaf; the leaf's label alone for a loaded skill."""
    if teaching == LOADED_SKILL:
        return ROW_LABELS.get(insertion, insertion)
    return PAPER_ROW_LABELS.get((teaching, insertion), f"{teaching} + {insertion}")


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """Table II: success per group and the maximum contact force, one line per (teaching,
    leaf), labelled as in the paper; the paper's figures beside the rows it has."""
    groups = [g for g in GROUPS if any(r["group"] == g for r in rows)]
    lines_of = list(dict.fromkeys((r.get("teaching", LOADED_SKILL), r["insertion"]) for r in rows))
    with_paper = any(k in PAPER_TABLE2 for k in lines_of)
    head = (
        "| Execution phase | "
        + " | ".join(f"Success {g}" for g in groups)
        + " | Max contact force | Mean insertion time |"
        + (" Paper (perfect / uncertainty, max force) |" if with_paper else "")
    )
    lines = [head, "|" + "---|" * (len(groups) + 3 + with_paper)]
    for teaching, leaf in lines_of:
        mine = {
            r["group"]: r
            for r in rows
            if r.get("teaching", LOADED_SKILL) == teaching and r["insertion"] == leaf
        }
        cells = [
            f"{mine[g]['successes']}/{mine[g]['trials']}" if g in mine else "–" for g in groups
        ]
        force = max(r["max_force_n"] for r in mine.values())
        times = [r["mean_insert_time_s"] for r in mine.values() if r["mean_insert_time_s"]]
        t = f"{np.mean(times):.1f} s" if times else "–"
        line = f"| {row_label(teaching, leaf)} | " + " | ".join(cells) + f" | {force:.1f} N | {t} |"
        if with_paper:
            paper = PAPER_TABLE2.get((teaching, leaf))
            line += f" {paper[0][0]} % / {paper[0][1]} %, {paper[1]:.0f} N |" if paper else " – |"
        lines.append(line)
    return "\n".join(lines) + "\n"
