"""The web view's server: a Starlette app on uvicorn, in its own thread.

Routes (all read-only but one):

``GET /``                 the page (``assets/index.html``)
``GET /assets/NAME``      the page's own files, by name from a fixed list (nothing else on disk)
``GET /api/session``      what the page shows: ``mode`` "live" or "replay", its title
``GET /api/replay``       replay: the episode as one document (:mod:`tendtree.view.replay_doc`)
``WS  /ws``               live: the tree, then frames as the run ticks, then its end
``POST /api/stop``        live: pre-empt the tree (the STOP button); needs the header
                          ``X-Tendtree-Stop: 1``, which a page of another site cannot send
                          without a CORS preflight this server never grants

The live feed takes frames from the capture's bounded queue and hands each to every connected
page through that page's own bounded queue: a slow page drops frames (counted per page), the
others and the tick loop do not wait for it.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import queue
import socket
import threading
import time
from collections.abc import AsyncIterator
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from tendtree.skills.errors import ConfigError
from tendtree.view.capture import TickCapture
from tendtree.view.security import COOKIE, AccessGuard

#: The page's files: name → media type. Nothing else is served from disk.
ASSETS = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "plots.js": "text/javascript; charset=utf-8",
    "tree.js": "text/javascript; charset=utf-8",
    "style.css": "text/css; charset=utf-8",
}
#: Frames waiting for one page before that page's frames are dropped.
CLIENT_QUEUE = 8
#: Widest eye-in-hand image sent to the page [px].
CAMERA_WIDTH = 240
_NO_CACHE = {"cache-control": "no-store", "x-content-type-options": "nosniff"}


def asset(name: str) -> bytes:
    return resources.files("tendtree.view").joinpath("assets", name).read_bytes()


def _jpeg_b64(image: Any) -> str | None:
    import cv2
    import numpy as np

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.size == 0:
        return None
    h, w = img.shape[:2]
    if w > CAMERA_WIDTH:
        size = (CAMERA_WIDTH, max(1, round(h * CAMERA_WIDTH / w)))
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 70])
    return base64.b64encode(buf.tobytes()).decode("ascii") if ok else None


class LiveFeed:
    """Fans the capture's frames out to the connected pages (runs on the server's loop)."""

    def __init__(self, capture: TickCapture, title: str = "") -> None:
        self.capture = capture
        self.title = title
        self.clients: set[asyncio.Queue[str]] = set()
        #: Frames dropped by slow pages, frames sent, and the last frame (for a page that joins).
        self.client_drops = 0
        self.sent = 0
        self.last: str | None = None
        self.end: str | None = None
        self._task: asyncio.Task[None] | None = None
        self._wake = asyncio.Event()

    def hello(self) -> str:
        return json.dumps({"type": "hello", "title": self.title, "nodes": self.capture.nodes})

    def encode(self, frame: dict[str, Any]) -> str:
        if "camera" in frame:
            frame = dict(frame)
            frame["camera"] = _jpeg_b64(frame["camera"])
        return json.dumps(frame, allow_nan=False, default=str)

    async def pump(self) -> None:
        """Move frames from the capture's queue to every page's queue, until cancelled."""
        q = self.capture.frames
        while True:
            if self.capture.tree_changed.is_set():
                self.capture.tree_changed.clear()
                self.broadcast(self.hello())
            try:
                frame = q.get_nowait()
            except queue.Empty:  # sleep until the capture queues a frame (or 0.5 s)
                self._wake.clear()
                if q.empty() and not self.capture.tree_changed.is_set():
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(self._wake.wait(), 0.5)
                continue
            text = self.encode(_finite(frame))
            if frame.get("type") == "end":
                self.end = text
            else:
                self.last = text
            self.broadcast(text)

    def delivered(self) -> bool:
        """The end of the run has been handed to every connected page."""
        return self.end is not None and all(q.empty() for q in list(self.clients))

    def broadcast(self, text: str) -> None:
        for client in self.clients:
            try:
                client.put_nowait(text)
                self.sent += 1
            except asyncio.QueueFull:
                self.client_drops += 1

    async def start(self) -> None:
        loop = asyncio.get_running_loop()

        def wake() -> None:
            with contextlib.suppress(RuntimeError):  # the loop has closed: nobody to wake
                loop.call_soon_threadsafe(self._wake.set)

        self.capture.on_frame = wake
        self._task = loop.create_task(self.pump())

    async def stop(self) -> None:
        self.capture.on_frame = None
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task


def _finite(frame: dict[str, Any]) -> dict[str, Any]:
    from tendtree.skills.jsonio import json_native

    camera = frame.get("camera")
    out: dict[str, Any] = json_native({k: v for k, v in frame.items() if k != "camera"})
    if camera is not None:
        out["camera"] = camera
    return out


def make_app(
    *,
    replay: dict[str, Any] | None = None,
    live: LiveFeed | None = None,
    token: str | None = None,
    loopback: bool = True,
) -> Any:
    """The view's ASGI app: a replay of one document or a live feed (exactly one)."""
    if (replay is None) == (live is None):
        raise ConfigError("the web view shows either a replay or a live run")
    mode = "live" if live is not None else "replay"
    title = (replay or {}).get("title", "") if replay is not None else (live.title if live else "")

    async def page(request: Request) -> Response:
        response = Response(asset("index.html"), media_type=ASSETS["index.html"], headers=_NO_CACHE)
        if token is not None and request.query_params.get("token"):
            response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return response

    async def assets(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in ASSETS:
            return Response("not found", status_code=404, media_type="text/plain")
        return Response(asset(name), media_type=ASSETS[name], headers=_NO_CACHE)

    async def no_icon(request: Request) -> Response:
        return Response(status_code=204)

    async def session(request: Request) -> Response:
        return JSONResponse({"mode": mode, "title": title}, headers=_NO_CACHE)

    replay_text = json.dumps(replay, allow_nan=False) if replay is not None else ""

    async def replay_doc(request: Request) -> Response:
        if replay is None:
            return Response("not a replay", status_code=404, media_type="text/plain")
        return Response(replay_text, media_type="application/json", headers=_NO_CACHE)

    async def stop(request: Request) -> Response:
        if live is None:
            return Response("a replay cannot be stopped", status_code=404, media_type="text/plain")
        if request.headers.get("x-tendtree-stop") != "1":
            return Response("missing X-Tendtree-Stop: 1", status_code=400, media_type="text/plain")
        live.capture.request_stop()
        return JSONResponse({"stopping": True})

    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()
        if live is None:
            await websocket.close(1008, "a replay has no live feed")
            return
        q: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
        for text in (live.hello(), live.last, live.end):
            if text:
                q.put_nowait(text)
        live.clients.add(q)
        try:
            while True:
                await websocket.send_text(await q.get())
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass
        finally:
            live.clients.discard(q)

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> AsyncIterator[None]:
        if live is not None:
            await live.start()
        try:
            yield
        finally:
            if live is not None:
                await live.stop()

    app = Starlette(
        routes=[
            Route("/", page),
            Route("/assets/{name}", assets),
            Route("/favicon.ico", no_icon),
            Route("/api/session", session),
            Route("/api/replay", replay_doc),
            Route("/api/stop", stop, methods=["POST"]),
            WebSocketRoute("/ws", ws),
        ],
        lifespan=lifespan,
    )
    return AccessGuard(app, token, loopback)


class ViewServer:
    """Serves an app on ``host:port`` from a background thread (``port`` 0: a free one).

    Args:
        app: the ASGI app (:func:`make_app`).
        host: the address to bind.
        port: the TCP port, 0 for any free one (see :attr:`port` once started).
    """

    def __init__(self, app: Any, host: str = "127.0.0.1", port: int = 0) -> None:
        import uvicorn

        self.host = host
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host, port))
        except OSError as e:
            self._sock.close()
            raise ConfigError(
                f"the web view cannot listen on {host}:{port} ({e.strerror}); choose another "
                "port (0: any free one)"
            ) from None
        self.port = int(self._sock.getsockname()[1])
        config = uvicorn.Config(app, log_level="warning", lifespan="on", ws="websockets-sansio")
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    def url(self, token: str | None = None) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/" + (f"?token={token}" if token else "")

    def start(self, timeout_s: float = 10.0) -> ViewServer:
        """Start serving in a daemon thread; returns once the server accepts connections."""
        self._thread = threading.Thread(
            target=self._server.run, kwargs={"sockets": [self._sock]}, daemon=True, name="view"
        )
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise ConfigError(f"the web view did not start on {self.host}:{self.port}")
            time.sleep(0.01)
        return self

    def serve_forever(self) -> None:
        """Serve in this thread until interrupted (Ctrl-C)."""
        self._server.run(sockets=[self._sock])

    def close(self, timeout_s: float = 5.0) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout_s)
        self._sock.close()

    def __enter__(self) -> ViewServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
