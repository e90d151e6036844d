"""What the live web view costs a run: tick times without the view, with the view serving and no
page, and with a page open in headless Chromium; and a soak (a page open for many minutes).

A tending episode (the cell's oracle skill, a ground-truth fixture; ``--insertion``) is ticked
by the runner against a ``SimRobot``. ``robot.sync`` is timed from outside, so each control
period splits into the *tick* (the tree's tick and every post-tick hook, the view's capture
among them) and the *sync* (physics). The three conditions are run in turn, ``--rounds`` times,
so that the machine's load drifts over all of them alike; the table gives the median and p95 of
the tick and of the whole period, and their ratio to the run without the view. On a shared
machine the wall time of a tick also holds the time other processes (the browser among them)
took the CPU away; the tick thread's own CPU time (``time.thread_time``) leaves that out and
keeps what the view's code costs the tick.

``--soak-s S`` instead runs episodes back to back for S seconds of wall time with one view and
one page open, and prints, every ``--every-s`` seconds, the process's resident memory, the
page's JavaScript heap, the frames sent and dropped, and the ticks: a tick is never dropped, so
the view's tick count must equal the runner's and every tick's robot time must be one period
after the last. ``--soak-control`` runs the same episodes with no view and no page, to tell
what the episodes themselves do to memory.

The page is Debian's Chromium (``/usr/bin/chromium``) driven by Playwright. This script prints,
it never asserts.

Usage::

    python benchmarks/view_overhead.py [--rounds 3] [--insertion none] [--json F]
    python benchmarks/view_overhead.py --soak-s 600 [--every-s 30] [--soak-control] [--json F]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

CHROMIUM = "/usr/bin/chromium"
NS = "/viewbench"


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@contextmanager
def chromium_page(url: str) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(url)
        page.wait_for_selector("body[data-ready='1']", timeout=30_000)
        try:
            yield page
        finally:
            browser.close()


def episode(skill: Any, cfg: Any, insertion: str, hooks: list[Any]) -> dict[str, Any]:
    """One tending episode; per-period tick and sync times [s] and the run's ticks."""
    from tendtree.behaviours.insertion import InsertionConfig
    from tendtree.behaviours.namespace import clear_namespace
    from tendtree.sim.cell import SimCell
    from tendtree.sim.sim_robot import SimRobot
    from tendtree.trees.runner import run_tree
    from tendtree.trees.tending import tending_tree

    cell = SimCell(cfg)
    robot = SimRobot(cell)
    root = tending_tree(
        skill,
        insertion,
        namespace=NS,
        insert=InsertionConfig(bore_depth_m=cell.geometry.bore_depth),
    )
    starts: list[float] = []
    ends: list[float] = []
    cpu_starts: list[float] = []
    cpu_ends: list[float] = []
    sync = robot.sync

    def timed_sync() -> None:
        cpu_starts.append(time.thread_time())
        starts.append(time.perf_counter())
        sync()
        ends.append(time.perf_counter())
        cpu_ends.append(time.thread_time())

    robot.sync = timed_sync  # type: ignore[method-assign]
    times: list[float] = []
    try:
        run = run_tree(
            root,
            robot,
            timeout_s=120.0,
            namespace=NS,
            post_tick=[*hooks, lambda t, r: times.append(r.time)],
        )
    finally:
        clear_namespace(NS)
        robot.close()
    s, e = np.array(starts), np.array(ends)
    tick = s[1:] - e[:-1]  # from the end of one sync to the start of the next
    period = e[1:] - e[:-1]
    cpu = np.array(cpu_starts[1:]) - np.array(cpu_ends[:-1])  # the tick thread's own CPU time
    steps = np.diff(np.array(times))
    return {
        "tick": tick,
        "tick_cpu": cpu,
        "period": period,
        "ticks": run.ticks,
        "status": run.status.name,
        "clock_gaps": int(np.sum(np.abs(steps - robot.period) > 1e-6 * robot.period)),
    }


def overhead(args: argparse.Namespace, skill: Any, cfg: Any) -> dict[str, Any]:
    from tendtree.view.live import LiveView

    runs: dict[str, dict[str, list[np.ndarray]]] = {
        k: {"tick": [], "tick_cpu": [], "period": []}
        for k in ("no view", "view, no page", "view + page")
    }
    extra: dict[str, Any] = {"frames_sent": 0, "frames_dropped": 0, "client_drops": 0}
    for r in range(args.rounds):
        for cond in runs:
            if cond == "no view":
                res = episode(skill, cfg, args.insertion, [])
            else:
                view = LiveView("bench", port=0, quiet=True)
                if cond == "view + page":
                    with chromium_page(view.url):
                        res = episode(skill, cfg, args.insertion, view.hooks)
                        extra["frames_sent"] += view.feed.sent
                        extra["frames_dropped"] += view.capture.dropped
                        extra["client_drops"] += view.feed.client_drops
                        view.close()
                else:
                    res = episode(skill, cfg, args.insertion, view.hooks)
                    view.close()
            for k in runs[cond]:
                runs[cond][k].append(res[k])
            print(
                f"round {r} {cond:<14} ticks {res['ticks']} {res['status']} "
                f"median tick {np.median(res['tick']) * 1e6:.1f} us",
                flush=True,
            )
    rows = []
    base: dict[str, float] = {}
    for cond, d in runs.items():
        tick = np.concatenate(d["tick"])
        cpu = np.concatenate(d["tick_cpu"])
        period = np.concatenate(d["period"])
        row = {
            "condition": cond,
            "periods": int(len(tick)),
            "tick_median_us": float(np.median(tick) * 1e6),
            "tick_p95_us": float(np.percentile(tick, 95) * 1e6),
            "tick_cpu_median_us": float(np.median(cpu) * 1e6),
            "tick_cpu_mean_us": float(np.mean(cpu) * 1e6),
            "period_median_us": float(np.median(period) * 1e6),
            "period_p95_us": float(np.percentile(period, 95) * 1e6),
        }
        if not base:
            base = dict(row)
        for k in (
            "tick_median_us",
            "tick_p95_us",
            "tick_cpu_median_us",
            "tick_cpu_mean_us",
            "period_median_us",
            "period_p95_us",
        ):
            row[k.replace("_us", "_ratio")] = row[k] / base[k]
        rows.append(row)
    print()
    print(f"{args.insertion} tending episodes, {args.rounds} rounds, load {os.getloadavg()}")
    print(
        "| condition | periods | tick median | tick p95 | tick CPU median | tick CPU mean "
        "| period median | period p95 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(
            f"| {row['condition']} | {row['periods']} "
            f"| {row['tick_median_us']:.1f} us ({row['tick_median_ratio']:.3f}) "
            f"| {row['tick_p95_us']:.1f} us ({row['tick_p95_ratio']:.3f}) "
            f"| {row['tick_cpu_median_us']:.1f} us ({row['tick_cpu_median_ratio']:.3f}) "
            f"| {row['tick_cpu_mean_us']:.1f} us ({row['tick_cpu_mean_ratio']:.3f}) "
            f"| {row['period_median_us']:.1f} us ({row['period_median_ratio']:.3f}) "
            f"| {row['period_p95_us']:.1f} us ({row['period_p95_ratio']:.3f}) |"
        )
    print(f"frames with a page: {extra}")
    return {"rows": rows, "page": extra, "loadavg": os.getloadavg()}


def soak(args: argparse.Namespace, skill: Any, cfg: Any) -> dict[str, Any]:
    from tendtree.view.live import LiveView

    control = args.soak_control
    view = None if control else LiveView("soak", port=0, quiet=True)
    samples = []
    ticks = 0
    episodes = 0
    gaps = 0
    t0 = time.monotonic()
    next_sample = 0.0
    with contextlib.ExitStack() as stack:
        page = None if view is None else stack.enter_context(chromium_page(view.url))
        while time.monotonic() - t0 < args.soak_s:
            res = episode(skill, cfg, args.insertion, view.hooks if view else [])
            ticks += res["ticks"]
            gaps += res["clock_gaps"]
            episodes += 1
            now = time.monotonic() - t0
            if now >= next_sample:
                next_sample = now + args.every_s
                row: dict[str, Any] = {
                    "wall_s": round(now, 1),
                    "episodes": episodes,
                    "run_ticks": ticks,
                    "rss_mb": round(rss_mb(), 1),
                    "clock_gaps": gaps,
                }
                if view is not None and page is not None:
                    heap = page.evaluate(
                        "performance.memory ? performance.memory.usedJSHeapSize : 0"
                    )
                    row |= {
                        "view_ticks": view.capture.ticks,
                        "page_heap_mb": round(heap / 2**20, 2),
                        "frames_sent": view.feed.sent,
                        "dropped_capture": view.capture.dropped,
                        "dropped_page": view.feed.client_drops,
                    }
                samples.append(row)
                print(json.dumps(row), flush=True)
        if view is not None:
            view.close()
    return {"soak_s": args.soak_s, "control": control, "samples": samples}


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CellConfig
    from tendtree.sim.oracle import oracle_skill

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--insertion", default="none")
    p.add_argument("--soak-s", type=float, default=0.0, help="soak for this many seconds")
    p.add_argument("--every-s", type=float, default=30.0)
    p.add_argument(
        "--soak-control",
        action="store_true",
        help="soak without the view and the page (what the episodes alone do to memory)",
    )
    p.add_argument("--json", metavar="F")
    a = p.parse_args()
    cfg = CellConfig()
    skill = oracle_skill(SimCell(cfg))
    out = soak(a, skill, cfg) if a.soak_s > 0 else overhead(a, skill, cfg)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
