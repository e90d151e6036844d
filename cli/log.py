"""``tendtree log summary|plot|replay PATH``: read episode logs written with ``--log DIR``.

PATH is the folder given to ``--log`` (every episode in it) or one episode folder in it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tendtree.cli import options
from tendtree.cli.common import add_json_arg, write_json
from tendtree.episodes.reader import EpisodeLog, find_episodes
from tendtree.episodes.summary import summarise_episode, summary_text


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "log",
        help="summarise, plot or replay episode logs (written with --log)",
        description="Read the episode logs written by --log DIR. PATH is DIR or "
        "one episode folder in it.",
    )
    lsub = p.add_subparsers(dest="log_command", required=True, metavar="ACTION")
    s = lsub.add_parser("summary", help="outcome, duration, failures and reasons, max force")
    s.add_argument("path", metavar="PATH")
    add_json_arg(s)
    s.set_defaults(func=run_summary)
    pl = lsub.add_parser("plot", help="wrench, contact force, IBVS error and trajectory PNGs")
    pl.add_argument("path", metavar="PATH")
    pl.add_argument(
        "--out",
        type=options.output_dir,
        metavar="DIR",
        help="folder for the figures (default: <episode>/plots)",
    )
    pl.add_argument("--format", choices=("png", "pdf", "svg"), default="png")
    pl.set_defaults(func=run_plot)
    r = lsub.add_parser(
        "replay",
        help="re-run the logged episode in simulation; exit 1 unless "
        "it reproduces (same statuses at the same ticks, outcome)",
    )
    r.add_argument("path", metavar="PATH")
    r.add_argument(
        "--out",
        type=options.new_dir,
        metavar="DIR",
        help="keep the replay's own episode log in DIR (a new folder)",
    )
    r.add_argument(
        "--stream-tol",
        type=options.number(0.0, 1e9),
        metavar="X",
        help="also require the sensor streams to agree within X (absolute)",
    )
    add_json_arg(r)
    r.set_defaults(func=run_replay)


def run_summary(args: argparse.Namespace) -> int:
    eps = [EpisodeLog.open(p) for p in find_episodes(args.path)]
    ds = [summarise_episode(e) for e in eps]
    print("\n".join(summary_text(d) for d in ds))
    if len(ds) > 1:
        counts: dict[str, int] = {}
        for d in ds:
            counts[d["outcome"]] = counts.get(d["outcome"], 0) + 1
        print(f"{len(ds)} episodes: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    write_json(args.json, {"episodes": ds})
    return 0


# --- plot ------------------------------------------------------------------------------------
def run_plot(args: argparse.Namespace) -> int:
    from tendtree.episodes.plots import plot_episode

    paths = find_episodes(args.path)
    for p in paths:
        log = EpisodeLog.open(p)
        out = (
            Path(args.out) / p.name
            if args.out and len(paths) > 1
            else Path(args.out)
            if args.out
            else p / "plots"
        )
        written = plot_episode(log, out, fmt=args.format)
        for name, f in written.items():
            print(f"{name:<14} {f}")
    return 0


# --- replay ----------------------------------------------------------------------------------
def run_replay(args: argparse.Namespace) -> int:
    from tendtree.episodes.replay import replay_episode

    paths = find_episodes(args.path)
    ok = True
    results = []
    for p in paths:
        out = (Path(args.out) / p.name if len(paths) > 1 else Path(args.out)) if args.out else None
        rep = replay_episode(p, out_dir=out, stream_tol=args.stream_tol)
        print(rep.text())
        ok = ok and rep.reproduced
        results.append(
            {
                "path": str(p),
                "reproduced": rep.reproduced,
                "differences": rep.differences,
                "notes": rep.notes,
                "transitions": rep.transitions,
                "stream_deviation": rep.stream_deviation,
            }
        )
    write_json(args.json, {"reproduced": ok, "episodes": results})
    if not ok:
        print("replay: the recorded episode(s) did not reproduce", file=sys.stderr)
    return 0 if ok else 1
