"""``--view`` for the commands that tick a tree: serve the live web view while the run goes on.

::

    add_view_args(parser)                                   # in register()
    with LiveView.from_args(args, "teach") as view:         # in run()
        res = teach_in_sim(cfg, post_tick=[*other_hooks, *view.hooks])
        view.close(res.run)

The view's hook works for any tree :func:`~tendtree.trees.runner.run_tree` ticks, on any robot
of the Robot protocol. Its STOP button pre-empts the run through the runner (as a time-out).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from tendtree.skills.errors import ConfigError
from tendtree.trees.runner import TickHook
from tendtree.view.capture import CaptureConfig, TickCapture
from tendtree.view.security import check_port, is_loopback, new_token

#: Default TCP port of the web view.
DEFAULT_PORT = 8710
#: Wall time the server keeps running after the run so that the page receives its end [s].
LINGER_S = 1.0


def add_host_port_args(p: Any, prefix: str = "") -> None:
    """``--{prefix}port`` and ``--{prefix}host``."""
    p.add_argument(
        f"--{prefix}port",
        type=check_port,
        default=DEFAULT_PORT,
        metavar="P",
        help=f"TCP port of the web view (default {DEFAULT_PORT}; 0: any free port)",
    )
    p.add_argument(
        f"--{prefix}host",
        default="127.0.0.1",
        metavar="H",
        help="address to listen on (default 127.0.0.1; any other address prints an access "
        "token the page must present)",
    )


def add_view_args(p: Any) -> None:
    """``--view``, ``--view-port P`` and ``--view-host H``."""
    p.add_argument(
        "--view",
        action="store_true",
        help="serve the live web view while the tree ticks (tree, blackboard, forces, camera, "
        "STOP); the address is printed",
    )
    add_host_port_args(p, "view-")


def require_server() -> None:
    """The server's packages are an extra: say how to get them instead of an ImportError."""
    import importlib.util

    missing = [m for m in ("starlette", "uvicorn", "websockets") if not importlib.util.find_spec(m)]
    if missing:
        raise ConfigError(f"the web view needs {', '.join(missing)}: pip install 'tendtree[view]'")


class LiveView:
    """The live web view of one run, or nothing (``enabled`` False: no hooks, no server).

    Args:
        title: shown in the page's header.
        host: the address to listen on.
        port: the TCP port (0: any free one).
        config: the capture's rates and queue size.
        enabled: serve at all.
    """

    def __init__(
        self,
        title: str,
        *,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        config: CaptureConfig | None = None,
        enabled: bool = True,
        quiet: bool = False,
    ) -> None:
        self.enabled = enabled
        self.server: Any = None
        self.token: str | None = None
        self._closed = not enabled
        if not enabled:  # no capture: it would turn py_trees' activity stream on
            self.capture: TickCapture | None = None
            return
        require_server()
        self.capture = TickCapture(config)
        from tendtree.view.server import LiveFeed, ViewServer, make_app

        self.feed = LiveFeed(self.capture, title)
        self.token = new_token(host)
        app = make_app(live=self.feed, token=self.token, loopback=is_loopback(host))
        try:
            self.server = ViewServer(app, host, port).start()
        except BaseException:
            self.capture.close()
            raise
        if not quiet:
            print(f"web view: {self.url}", file=sys.stderr)

    @classmethod
    def from_args(cls, args: argparse.Namespace, title: str) -> LiveView:
        return cls(
            title,
            host=getattr(args, "view_host", "127.0.0.1"),
            port=getattr(args, "view_port", DEFAULT_PORT),
            enabled=bool(getattr(args, "view", False)),
        )

    @property
    def url(self) -> str:
        return self.server.url(self.token) if self.server else ""

    @property
    def hooks(self) -> list[TickHook]:
        """The post-tick hook of the view ([] when disabled)."""
        return [self.capture.on_tick] if self.capture is not None else []

    def close(self, result: Any = None, error: str | None = None) -> None:
        """Send the run's end to the page and stop serving."""
        if self._closed:
            return
        self._closed = True
        assert self.capture is not None  # an enabled view has one
        self.capture.close()
        end: dict[str, Any] = {"type": "end", "ticks": self.capture.ticks, "dropped": 0}
        if result is not None:
            end |= {
                "status": result.status.name,
                "reason": str(result.reason or ""),
                "duration_s": float(result.duration_s),
            }
        else:
            end |= {"status": "ABORTED", "reason": error or "the run raised"}
        final = self.capture.final_frame()
        if final is not None:
            self.capture.push_final(final)
        end["dropped"] = self.capture.dropped
        self.capture.push_final(end)
        deadline = time.monotonic() + LINGER_S
        while not self.feed.delivered() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.1)  # the last frame taken from a page's queue is on its way
        if self.server is not None:
            self.server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        self.close(None, error=f"{exc_type.__name__}: {exc}" if exc_type else "not closed")
