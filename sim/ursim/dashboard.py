"""The dashboard server (port 29999): UR's line-based text protocol, plus fault injection.

Each request is one line (at most :data:`MAX_LINE` bytes); each reply is one line. The replies
are the texts PolyScope 5 sends (ur_rtde parses some of them, e.g. ``PolyscopeVersion`` and
``get serial number``). Requests starting with ``sim `` are this simulator's side channel for
fault injection; a real controller answers them with ``could not understand``:

- ``sim protective_stop [reason]`` - protective stop now (the program stops, motion halts).
- ``sim emergency_stop [reason]`` - emergency stop.
- ``sim drop`` - close every RTDE, dashboard and script connection (cable pulled).
- ``sim stall <seconds>`` - keep the RTDE sockets open but send no state for that long.
- ``sim status`` - one-line summary of the controller state.

The simulated person and the ground truth of the MuJoCo cell (what the operator does in the cell,
and what a test measures; :class:`tendtree.sim.ursim.remote_operator.RemoteOperator` uses them):

- ``sim grasp_pose`` - the user's grasp-pose definition, ``{"base_T_tcp": 4x4}`` as JSON.
- ``sim demonstrate`` - the hand takes the part and carries it into the holder.
- ``sim demo_status`` - ``demo none`` / ``demo running`` / ``demo done`` (hand at rest).
- ``sim release`` - the hand lets go of the part.
- ``sim truth`` - one line of JSON: part pose, seated depth, offset from the bore axis, holder
  force and its maximum, suction state, cell time, loop overruns.
- ``sim reset_max_force`` - restart the maximum holder force.
"""

from __future__ import annotations

import logging
import socket
from typing import Protocol

from tendtree.sim.ursim.tcp_server import LineTooLong, TcpServer, read_lines

log = logging.getLogger(__name__)

WELCOME = "Connected: Universal Robots Dashboard Server"
#: Longest request line [bytes]; a longer one is answered with an error and the client closed.
MAX_LINE = 4096
#: A dashboard client that sends nothing for this long is closed [s].
IDLE_TIMEOUT_S = 300.0


class DashboardBackend(Protocol):
    """What the dashboard needs from the controller."""

    def dashboard_state(self) -> dict[str, str]:
        """``robotmode``, ``safetymode``, ``program_running`` ('true'/'false'), ``program``."""

    def stop_program(self) -> None: ...

    def play_program(self) -> bool: ...

    def power(self, on: bool) -> None: ...

    def brake_release(self) -> None: ...

    def unlock_protective_stop(self) -> tuple[bool, str]: ...

    def inject(self, words: list[str]) -> str:
        """Handle a ``sim ...`` request; return the reply line."""


class DashboardServer(TcpServer):
    """Threaded line server answering dashboard requests from a :class:`DashboardBackend`."""

    def __init__(
        self,
        backend: DashboardBackend,
        host: str = "127.0.0.1",
        port: int = 29999,
        polyscope_version: str = "5.15.0.1234",
        serial: str = "20235500042",
    ) -> None:
        super().__init__(host, port, "dashboard", idle_timeout_s=IDLE_TIMEOUT_S)
        self.backend = backend
        self.polyscope_version = polyscope_version
        self.serial = serial
        self.popups: list[str] = []

    def _serve(self, c: socket.socket) -> None:
        c.sendall((WELCOME + "\n").encode())
        try:
            for line in read_lines(c.recv, MAX_LINE):
                if not self._running.is_set():
                    return
                req = line.decode(errors="replace").strip()
                c.sendall((self.answer(req) + "\n").encode())
                if req == "quit":
                    return
        except LineTooLong as e:
            c.sendall(f"could not understand: {e}\n".encode())

    def answer(self, req: str) -> str:
        """The reply line to one request line."""
        b = self.backend
        low = req.lower()
        st = b.dashboard_state()
        if low == "polyscopeversion":
            return f"URSoftware {self.polyscope_version} (Jan 01 2024)"
        if low == "version":
            return self.polyscope_version
        if low == "get serial number":
            return self.serial
        if low == "get robot model":
            return "UR5"
        if low == "is in remote control":
            return "true"
        if low == "robotmode":
            return f"Robotmode: {st['robotmode']}"
        if low == "safetymode":
            return f"Safetymode: {st['safetymode']}"
        if low == "safetystatus":
            return f"Safetystatus: {st['safetymode']}"
        if low == "running":
            return f"Program running: {st['program_running']}"
        if low == "programstate":
            state = "PLAYING" if st["program_running"] == "true" else "STOPPED"
            return f"{state} {st['program']}"
        if low == "get loaded program":
            return f"Loaded program: /programs/{st['program']}"
        if low == "isprogramsaved":
            return f"true {st['program']}"
        if low == "stop":
            b.stop_program()
            return "Stopped"
        if low == "play":
            return "Starting program" if b.play_program() else "Failed to execute: play"
        if low == "pause":
            b.stop_program()
            return "Pausing program"
        if low == "power on":
            b.power(True)
            return "Powering on"
        if low == "power off":
            b.power(False)
            return "Powering off"
        if low == "brake release":
            b.brake_release()
            return "Brake releasing"
        if low == "unlock protective stop":
            ok, why = b.unlock_protective_stop()
            return (
                "Protective stop releasing" if ok else f"Cannot unlock protective stop until {why}"
            )
        if low == "close safety popup":
            return "closing safety popup"
        if low == "close popup":
            return "closing popup"
        if low.startswith("popup "):
            self.popups.append(req[6:])
            return "showing popup"
        if low.startswith("addtolog "):
            return "Added log message"
        if low == "restart safety":
            return "Restarting safety"
        if low == "get operational mode":
            return "NONE"
        if low == "quit":
            return "Disconnected"
        if low.startswith("sim "):
            return b.inject(req.split()[1:])
        # echoed escaped and cut: a reply is one line, whatever the request held
        return f"could not understand: '{req[:200].encode('unicode_escape').decode('ascii')}'"
