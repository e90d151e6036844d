"""What the speed benchmarks share: one CPU, the load average, cProfile summaries, JSON rows.

On a shared machine a speed figure means little without the load it was measured under, and
ratios should be taken within one run; every speed benchmark therefore prints the load average
with its table and writes it, and the CPUs it ran on, beside its rows.
"""

from __future__ import annotations

import cProfile
import io
import os
import pstats
from typing import Any


def pin_to_one_cpu(pin: bool) -> list[int]:
    """Pin the process to its lowest CPU when ``pin`` (the project's figures are for one core);
    returns the CPUs it may run on."""
    if not hasattr(os, "sched_setaffinity"):
        return []
    if pin:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    return sorted(os.sched_getaffinity(0))


def load_text() -> str:
    """``load average a b c`` (1, 5 and 15 minutes)."""
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def profile_report(prof: cProfile.Profile, title: str, lines: int = 25) -> str:
    """The top functions of a profile by own time and by cumulative time."""
    s = io.StringIO()
    st = pstats.Stats(prof, stream=s)
    s.write(f"\n=== cProfile: {title} ===\n")
    st.sort_stats("tottime").print_stats(lines)
    st.sort_stats("cumulative").print_stats(lines)
    return s.getvalue()


def write_rows(
    path: str | None, rows: list[dict[str, Any]], cpus: list[int], **fields: Any
) -> None:
    """Write ``{"rows": rows, ..fields, "cpus", "loadavg"}`` as JSON to ``path`` (if given)."""
    if not path:
        return
    from tendtree.skills.jsonio import write_json

    write_json(path, {"rows": rows, **fields, "cpus": cpus, "loadavg": list(os.getloadavg())})
