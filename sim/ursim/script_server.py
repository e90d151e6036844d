"""The script port (30003): receives URScript programs, as the real-time/secondary interface does.

A program is a top-level ``def name():`` or ``sec name():`` block closed by an unindented ``end``;
a line outside such a block is a one-line program. Each complete program is handed to the
controller, which recognises ur_rtde's control script by its header and runs its register
handshake itself (nothing here interprets URScript).
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable

log = logging.getLogger(__name__)


class ProgramSplitter:
    """Cuts a byte stream into complete URScript programs."""

    def __init__(self) -> None:
        self._buf = ""
        self._lines: list[str] = []
        self._in_block = False

    def feed(self, text: str) -> list[str]:
        """Add received text; return the programs it completed."""
        self._buf += text
        done: list[str] = []
        while "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            stripped = line.strip()
            top_level = bool(line) and not line[0].isspace()
            if not self._in_block:
                if not stripped:
                    continue
                if top_level and (stripped.startswith("def ") or stripped.startswith("sec ")):
                    self._in_block = True
                    self._lines = [line]
                else:
                    done.append(line + "\n")
                continue
            self._lines.append(line)
            if top_level and stripped == "end":
                self._in_block = False
                done.append("\n".join(self._lines) + "\n")
                self._lines = []
        return done


class ScriptServer:
    """Accepts script connections and forwards every complete program to ``on_program``."""

    def __init__(
        self, on_program: Callable[[str], None], host: str = "127.0.0.1", port: int = 30003
    ) -> None:
        self.on_program = on_program
        self.host = host
        self.port = port
        self._sock: socket.socket | None = None
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()

    def start(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(8)
        s.settimeout(0.1)
        self._sock = s
        self._running.set()
        t = threading.Thread(target=self._accept_loop, name="script-accept", daemon=True)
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
            t = threading.Thread(target=self._serve, args=(c,), name="script-client", daemon=True)
            t.start()
            self._threads.append(t)

    def _serve(self, c: socket.socket) -> None:
        splitter = ProgramSplitter()
        try:
            while self._running.is_set():
                chunk = c.recv(65536)
                if not chunk:
                    break
                for program in splitter.feed(chunk.decode(errors="replace")):
                    self.on_program(program)
        except OSError:
            pass
        finally:
            with self._lock:
                if c in self._clients:
                    self._clients.remove(c)
            c.close()

    def drop_connections(self) -> None:
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def stop(self, join_timeout: float = 1.0) -> None:
        self._running.clear()
        if self._sock is not None:
            self._sock.close()
        self.drop_connections()
        for t in self._threads:
            if t.is_alive():
                t.join(join_timeout)
