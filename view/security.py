"""Who may open the web view: the loopback address by default, an access token for any other.

The view binds 127.0.0.1 unless ``--host`` says otherwise. Bound elsewhere it prints a random
token; every request must present it (``?token=`` in the address, which the page turns into a
same-site cookie, or the ``X-Tendtree-Token`` header), compared in constant time. The ``Host``
header is checked on loopback so that a page on another site cannot reach the view through a
name that resolves to 127.0.0.1 (DNS rebinding).
"""

from __future__ import annotations

import secrets
from collections.abc import Awaitable, Callable, MutableMapping
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

from tendtree.skills.errors import ConfigError

LOOPBACK = ("127.0.0.1", "localhost", "::1")
COOKIE = "tendtree_view_token"
HEADER = "x-tendtree-token"

Scope = MutableMapping[str, Any]
ASGIApp = Callable[[Scope, Any, Any], Awaitable[None]]


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")


def check_port(port: int) -> int:
    if not 0 <= int(port) <= 65535:
        raise ConfigError(f"--port {port} is not a TCP port (0..65535; 0 picks a free one)")
    return int(port)


def new_token(host: str) -> str | None:
    """A random access token for a view bound to ``host``; None on loopback (no token)."""
    return None if is_loopback(host) else secrets.token_urlsafe(18)


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}


def presented_token(scope: Scope) -> str:
    """The token a request presents (query, header or cookie), "" if none."""
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    if query.get("token"):
        return query["token"][0]
    headers = _headers(scope)
    if headers.get(HEADER):
        return headers[HEADER]
    cookie: SimpleCookie = SimpleCookie()
    try:
        cookie.load(headers.get("cookie", ""))
    except Exception:  # noqa: BLE001 - a malformed cookie header presents no token
        return ""
    morsel = cookie.get(COOKIE)
    return morsel.value if morsel else ""


class AccessGuard:
    """ASGI middleware: refuses requests without the token (when there is one) and, on loopback,
    requests whose ``Host`` is not a loopback name."""

    def __init__(self, app: ASGIApp, token: str | None, loopback: bool) -> None:
        self.app = app
        self.token = token
        self.loopback = loopback

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self.problem(scope)
        if problem is None:
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem})
            return
        body = problem.encode()
        await send(
            {
                "type": "http.response.start",
                "status": 403,
                "headers": [
                    (b"content-type", b"text/plain; charset=utf-8"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    def problem(self, scope: Scope) -> str | None:
        if self.loopback:
            host = _headers(scope).get("host", "")
            name = host.rsplit(":", 1)[0] if not host.startswith("[") else host[1:].split("]")[0]
            if name not in LOOPBACK:
                return f"this view answers on 127.0.0.1 only (Host {host!r})"
        if self.token is not None:
            given = presented_token(scope)
            if not given or not secrets.compare_digest(given, self.token):
                return "this view needs its access token: open the address tendtree printed"
        return None
