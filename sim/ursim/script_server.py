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

from tendtree.sim.ursim.tcp_server import LineTooLong, TcpServer, read_lines

log = logging.getLogger(__name__)

#: Longest URScript line and program the port accepts [bytes] (ur_rtde's control script is
#: ~60 kB); a client that sends more is closed.
MAX_LINE = 65536
MAX_PROGRAM = 4 * 1024 * 1024


class ProgramSplitter:
    """Cuts a byte stream into complete URScript programs."""

    def __init__(self) -> None:
        self._buf = ""
        self._lines: list[str] = []
        self._in_block = False
        self.pending_bytes = 0  # size of the unfinished program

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
                    self.pending_bytes = len(line) + 1
                else:
                    done.append(line + "\n")
                continue
            self._lines.append(line)
            self.pending_bytes += len(line) + 1
            if top_level and stripped == "end":
                self._in_block = False
                done.append("\n".join(self._lines) + "\n")
                self._lines = []
                self.pending_bytes = 0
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
        try:
            for line in read_lines(c.recv, MAX_LINE):
                if not self._running.is_set():
                    return
                for program in splitter.feed(line.decode(errors="replace") + "\n"):
                    self.on_program(program)
                if splitter.pending_bytes > MAX_PROGRAM:
                    raise LineTooLong(f"a program of more than {MAX_PROGRAM} bytes")
        except LineTooLong as e:
            log.warning("script port: closing a client: %s", e)
