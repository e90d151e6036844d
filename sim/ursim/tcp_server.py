"""A small threaded TCP server on loopback: one accept thread, one thread per client.

The dashboard, the script port and the camera stream are this server with their own
``_serve(client)``; clients are tracked so that ``drop_connections`` and ``stop`` can cut them.
"""

from __future__ import annotations

import socket
import threading


class TcpServer:
    """Listens on ``host:port`` and serves every client in its own daemon thread.

    Args:
        host: address to bind (loopback by default).
        port: TCP port.
        name: thread-name prefix.
        backlog: listen backlog.
    """

    def __init__(self, host: str, port: int, name: str, backlog: int = 8) -> None:
        self.host = host
        self.port = port
        self._name = name
        self._backlog = backlog
        self._sock: socket.socket | None = None
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()

    def start(self) -> None:
        """Bind, listen and start accepting."""
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(self._backlog)
        s.settimeout(0.1)  # lets the accept loop notice stop()
        self._sock = s
        self._running.set()
        self._spawn(self._accept_loop, f"{self._name}-accept")

    def _spawn(self, target, name: str, *args: object) -> None:  # noqa: ANN001
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def _accept_loop(self) -> None:
        assert self._sock is not None
        while self._running.is_set():
            try:
                c, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            c.settimeout(None)
            with self._lock:
                self._clients.append(c)
            self._spawn(self._serve_client, f"{self._name}-client", c)

    def _serve_client(self, c: socket.socket) -> None:
        try:
            self._serve(c)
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
        for t in self._threads:
            if t.is_alive():
                t.join(join_timeout)
