"""``tendtree view LOG``: open an episode log in the web view (slider, steps, jump to failure)."""

from __future__ import annotations

import argparse
import sys

from tendtree.view.live import add_host_port_args, require_server


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="replay an episode log in the web view (tree, blackboard, plots, failure)",
        description="Serve a read-only web page showing the episode tick by tick: the tree with "
        "each node's status, the blackboard at the tick, the logged streams with a shared "
        "cursor, steps by tick or by status change and a jump to the failure. For a live view "
        "of a run, give --view to teach or tend.",
    )
    p.add_argument(
        "log",
        metavar="LOG",
        help="one episode folder (or a --log folder holding exactly one episode)",
    )
    add_host_port_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tendtree.episodes.reader import EpisodeLog, find_episodes
    from tendtree.skills.errors import ConfigError
    from tendtree.view.replay_doc import replay_document
    from tendtree.view.security import is_loopback, new_token
    from tendtree.view.server import ViewServer, make_app

    require_server()
    paths = find_episodes(args.log)
    if len(paths) > 1:
        names = ", ".join(p.name for p in paths[:5]) + (" …" if len(paths) > 5 else "")
        raise ConfigError(f"{args.log} holds {len(paths)} episodes ({names}): give one of them")
    doc = replay_document(EpisodeLog.open(paths[0]))
    token = new_token(args.host)
    server = ViewServer(
        make_app(replay=doc, token=token, loopback=is_loopback(args.host)), args.host, args.port
    )
    print(f"web view of {paths[0]}: {server.url(token)}  (Ctrl-C to stop)", file=sys.stderr)
    if token:
        print(f"access token: {token}", file=sys.stderr)
    server.serve_forever()
    return 0
