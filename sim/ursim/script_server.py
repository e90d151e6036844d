"""The script port (30003): receives URScript programs, as the real-time/secondary interface does.

A program is a top-level ``def name():`` or ``sec name():`` block closed by an unindented ``end``;
a line outside such a block is a one-line program. Each complete program is handed to the
controller, which recognises ur_rtde's control script by its header and runs its register
handshake itself (nothing here interprets URScript).
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable

from tendtree.sim.ursim.tcp_server import TcpServer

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


class ScriptServer(TcpServer):
    """Accepts script connections and forwards every complete program to ``on_program``."""

    def __init__(
        self, on_program: Callable[[str], None], host: str = "127.0.0.1", port: int = 30003
    ) -> None:
        super().__init__(host, port, "script")
        self.on_program = on_program

    def _serve(self, c: socket.socket) -> None:
        splitter = ProgramSplitter()
        while self._running.is_set():
            chunk = c.recv(65536)
            if not chunk:
                break
            for program in splitter.feed(chunk.decode(errors="replace")):
                self.on_program(program)
