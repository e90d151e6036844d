"""A small threaded TCP server on loopback: one accept thread, one thread per client, bounded.

The dashboard, the script port and the camera stream are this server with their own
``_serve(client)``; clients are tracked so that ``drop_connections`` and ``stop`` can cut them.
A local client must not be able to exhaust the controller's process: the number of clients is
capped (a client beyond the cap is closed at once), a client that sends nothing for
``idle_timeout_s`` is closed, and line-based servers bound the length of a line
(:func:`read_lines`). IPv6 loopback (``::1``) binds an IPv6 socket.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable, Iterator

log = logging.getLogger(__name__)

#: Clients served at once per server (UR's own servers admit a handful).
MAX_CLIENTS = 16


class ThrottledLog:
    """A logger for what a client can make happen at will (refused connections, malformed
    packages): each kind of message at most once per ``interval_s``, the next one saying how
    many were held back, so a hostile client cannot turn the log into work for the process.

    Args:
        logger: where the messages go.
        interval_s: shortest time between two messages of one kind [s].
    """

    def __init__(self, logger: logging.Logger, interval_s: float = 1.0) -> None:
        self._log = logger
        self.interval_s = interval_s
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}
        self._lock = threading.Lock()

    def __call__(self, level: int, kind: str, msg: str, *args: object) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(kind, -1e9) < self.interval_s:
                self._held[kind] = self._held.get(kind, 0) + 1
                return
            self._last[kind] = now
            held = self._held.pop(kind, 0)
        if held:
            msg += f" ({held} more like it in the last {self.interval_s:g} s not logged)"
        self._log.log(level, msg, *args)


throttled = ThrottledLog(log)


class LineTooLong(OSError):
    """A client sent more than the allowed bytes without a newline."""


def address_family(host: str) -> socket.AddressFamily:
    """``AF_INET6`` for an IPv6 address (``::1``), ``AF_INET`` otherwise."""
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def listen(host: str, port: int, backlog: int = 64) -> socket.socket:
    """A listening socket on ``host:port`` (IPv4 or IPv6), with a 0.1 s accept time-out."""
    s = socket.socket(address_family(host), socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind((host, port))
        s.listen(backlog)
    except OSError:
        s.close()
        raise
    s.settimeout(0.1)  # lets the accept loop notice stop()
    return s


def read_lines(recv: Callable[[int], bytes], max_line: int) -> Iterator[bytes]:
    """Lines (without the newline) from a byte stream, each at most ``max_line`` bytes.

    Only the newly received bytes are searched for a newline, so a long partial line costs
    its length once, not once per packet.

    Raises:
        LineTooLong: more than ``max_line`` bytes arrived without a newline.
    """
    buf = b""
    while True:
        chunk = recv(4096)
        if not chunk:
            return
        start = len(buf)
        buf += chunk
        while (i := buf.find(b"\n", start)) >= 0:
            line, buf = buf[:i], buf[i + 1 :]
            start = 0
            if len(line) > max_line:
                raise LineTooLong(f"line of {len(line)} bytes (limit {max_line})")
            yield line
        if len(buf) > max_line:
            raise LineTooLong(f"more than {max_line} bytes without a newline")


class TcpServer:
    """Listens on ``host:port`` and serves every client in its own daemon thread.

    Args:
        host: address to bind (loopback by default).
        port: TCP port.
        name: thread-name prefix.
        backlog: listen backlog.
        max_clients: clients served at once; further ones are closed on accept.
        idle_timeout_s: a client silent for this long is closed [s] (None: never, for clients
            that only receive, such as a camera viewer).
    """

    def __init__(
        self,
        host: str,
        port: int,
        name: str,
        backlog: int = 64,
        max_clients: int = MAX_CLIENTS,
        idle_timeout_s: float | None = None,
    ) -> None:
        self.host = host
        self.port = port
        self._name = name
        self._backlog = backlog
        self.max_clients = max_clients
        self.idle_timeout_s = idle_timeout_s
        self._sock: socket.socket | None = None
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        self.refused = 0

    def start(self) -> None:
        """Bind, listen and start accepting."""
        self._sock = listen(self.host, self.port, self._backlog)
        self._running.set()
        self._spawn(self._accept_loop, f"{self._name}-accept")

    def _spawn(self, target: Callable[..., None], name: str, *args: object) -> None:
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        with self._lock:
            self._threads = [x for x in self._threads if x.is_alive()] + [t]

    def _accept_loop(self) -> None:
        assert self._sock is not None
        while self._running.is_set():
            try:
                c, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            with self._lock:
                full = len(self._clients) >= self.max_clients
                if not full:
                    self._clients.append(c)
            if full:
                self.refused += 1
                throttled(
                    logging.WARNING,
                    f"{self._name}-refused",
                    "%s: %d clients already, closing a new one",
                    self._name,
                    self.max_clients,
                )
                c.close()
                continue
            c.settimeout(self.idle_timeout_s)
            self._spawn(self._serve_client, f"{self._name}-client", c)

    def _serve_client(self, c: socket.socket) -> None:
        try:
            self._serve(c)
        except TimeoutError:
            throttled(
                logging.INFO,
                f"{self._name}-idle",
                "%s: closing a client idle for %s s",
                self._name,
                self.idle_timeout_s,
            )
        except OSError:
            pass
        finally:
            with self._lock:
                if c in self._clients:
                    self._clients.remove(c)
            c.close()

    def _serve(self, c: socket.socket) -> None:
        """Talk to one client until it leaves (OSError ends it quietly)."""
        raise NotImplementedError

    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    def drop_connections(self) -> None:
        """Cut every client (the server keeps listening)."""
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def stop(self, join_timeout: float = 1.0) -> None:
        """Stop listening, cut the clients and join the threads."""
        self._running.clear()
        if self._sock is not None:
            self._sock.close()
        self.drop_connections()
        with self._lock:
            threads = list(self._threads)
        for t in threads:
            if t.is_alive():
                t.join(join_timeout)
