"""What the view tests share: a free loopback port, and a page that reads the view's frames."""

from __future__ import annotations

import json
import socket
import time
from typing import Any


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def read_frames(port: int, frames: list[dict[str, Any]], timeout_s: float = 60.0) -> None:
    """What the page does: connect to the view on ``port`` (retrying until it listens) and
    append every frame to ``frames`` until the ``end`` frame or ``timeout_s``."""
    from websockets.sync.client import connect

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            ws = connect(f"ws://127.0.0.1:{port}/ws", open_timeout=2)
        except OSError:
            time.sleep(0.02)
            continue
        with ws:
            for text in ws:
                frames.append(json.loads(text))
                if frames[-1]["type"] == "end":
                    return
