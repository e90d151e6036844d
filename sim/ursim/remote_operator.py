"""RemoteOperator: the simulated person of a cell that lives in the simulated controller's process.

With :class:`~tendtree.skills.ur.robot.URRobot` over the simulated controller the MuJoCo cell (and
its demonstrator) runs in another process, so the trees' operator requests travel over the
dashboard's ``sim`` side channel (see :mod:`tendtree.sim.ursim.dashboard`):

- ``define_grasp`` -> ``sim grasp_pose`` (the user's grasp pose, with the cell's human error);
- ``demonstrate`` -> ``sim demonstrate``; done once ``sim demo_status`` answers ``demo done``;
- ``release`` -> ``sim release``.

One persistent connection carries every request. ``done(DEMONSTRATE)`` is polled by the leaves
every tick; the controller is asked at most once per ``poll_interval_s`` of the given clock (the
robot clock in the trees), so the 500 Hz loop sends a handful of dashboard requests per second.
A request is one loopback round trip (well under a control period); a controller that does not
answer within ``timeout_s`` raises :class:`~tendtree.skills.errors.RobotFaultError`.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable

import numpy as np

from tendtree.skills import operator as op
from tendtree.skills.errors import ConfigError, RobotFaultError

WELCOME_PREFIX = "Connected: Universal Robots Dashboard Server"


class DashboardClient:
    """A line-based connection to the (simulated) controller's dashboard server.

    Args:
        host: controller address (loopback for the simulated controller).
        port: dashboard port [29999].
        timeout_s: longest wait for a reply [s].
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 29999, timeout_s: float = 1.0) -> None:
        self.host, self.port, self.timeout_s = host, int(port), float(timeout_s)
        self._sock: socket.socket | None = None
        self._buf = b""

    def connect(self) -> DashboardClient:
        """Open the connection and read the welcome line.

        Raises:
            RobotFaultError: nothing listens, or the server is not a UR dashboard.
        """
        if self._sock is not None:
            return self
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            welcome = self._readline()
        except OSError as e:
            self.close()
            raise RobotFaultError(
                f"cannot reach the dashboard server at {self.host}:{self.port}: {e}"
            ) from e
        if not welcome.startswith(WELCOME_PREFIX):
            self.close()
            raise RobotFaultError(
                f"{self.host}:{self.port} is not a UR dashboard server (it said {welcome!r})"
            )
        return self

    def _readline(self) -> str:
        assert self._sock is not None
        while b"\n" not in self._buf:
            chunk = self._sock.recv(65536)
            if not chunk:
                raise ConnectionError("the dashboard server closed the connection")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode(errors="replace").strip()

    def request(self, line: str) -> str:
        """Send one request line and return the reply line.

        Raises:
            RobotFaultError: not connected, the connection broke, or no reply within the timeout.
        """
        if self._sock is None:
            self.connect()
        assert self._sock is not None
        try:
            self._sock.sendall((line + "\n").encode())
            return self._readline()
        except (OSError, ConnectionError) as e:
            self.close()
            raise RobotFaultError(
                f"dashboard request {line!r} to {self.host}:{self.port} failed: {e}"
            ) from e

    def close(self) -> None:
        """Close the connection (idempotent)."""
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None
                self._buf = b""

    def __enter__(self) -> DashboardClient:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.close()


class RemoteOperator:
    """Implements :class:`tendtree.skills.operator.Operator` through the dashboard side channel.

    Args:
        dashboard: the connection to the simulated controller's dashboard.
        clock: the time base of ``poll_interval_s`` [s] (pass ``lambda: robot.time`` so the
            polling follows the robot clock); default: ``time.monotonic``.
        poll_interval_s: shortest interval between two ``demo_status`` requests [s].
    """

    def __init__(
        self,
        dashboard: DashboardClient,
        *,
        clock: Callable[[], float] | None = None,
        poll_interval_s: float = 0.05,
    ) -> None:
        if not poll_interval_s >= 0.0:
            raise ConfigError(f"poll_interval_s must be >= 0 [s], got {poll_interval_s!r}")
        self.dashboard = dashboard
        self.clock = clock or time.monotonic
        self.poll_interval_s = float(poll_interval_s)
        self._done: set[str] = set()
        self._grasp: np.ndarray | None = None
        self._last_poll = -float("inf")
        #: (clock time, task) of every request, like SimOperator's.
        self.requests: list[tuple[float, str]] = []
        self.notes: list[tuple[float, str]] = []
        #: Dashboard round trips made and their longest wall-clock duration [s].
        self.round_trips = 0
        self.max_round_trip_s = 0.0

    def _ask(self, line: str) -> str:
        t0 = time.perf_counter()
        reply = self.dashboard.request(line)
        self.round_trips += 1
        self.max_round_trip_s = max(self.max_round_trip_s, time.perf_counter() - t0)
        if reply.startswith(("error:", "unknown sim request", "could not understand")):
            raise RobotFaultError(f"the controller refused {line!r}: {reply}")
        return reply

    def request(self, task: str) -> None:
        """Forward ``task`` to the simulated person in the controller's cell.

        Raises:
            ConfigError: an unknown task.
            RobotFaultError: the controller did not answer or refused the request.
        """
        if task not in (op.DEFINE_GRASP, op.DEMONSTRATE, op.RELEASE):
            raise ConfigError(
                f"RemoteOperator: unknown request {task!r}; expected one of "
                f"{op.DEFINE_GRASP}, {op.DEMONSTRATE}, {op.RELEASE}"
            )
        self.requests.append((self.clock(), task))
        if task == op.DEFINE_GRASP:
            reply = self._ask("sim grasp_pose")
            try:
                T = np.array(json.loads(reply)["base_T_tcp"], dtype=float)
            except (ValueError, KeyError, TypeError) as e:
                raise RobotFaultError(f"unexpected grasp_pose reply {reply[:80]!r}") from e
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise RobotFaultError(f"grasp_pose reply is not a 4x4 pose: {reply[:80]!r}")
            self._grasp = T
            self._done.add(task)
        elif task == op.DEMONSTRATE:
            self._done.discard(task)
            self._ask("sim demonstrate")
            self._last_poll = self.clock()
        else:
            self._ask("sim release")
            self._done.add(task)

    def done(self, task: str) -> bool:
        """Whether ``task`` is complete; the demonstration's state is asked at most once per
        ``poll_interval_s`` (the last answer is kept in between)."""
        if task == op.DEMONSTRATE and task not in self._done:
            now = self.clock()
            if now - self._last_poll >= self.poll_interval_s:
                self._last_poll = now
                if self._ask("sim demo_status") == "demo done":
                    self._done.add(task)
        return task in self._done

    def grasp_pose(self) -> np.ndarray | None:
        return None if self._grasp is None else self._grasp.copy()

    def notify(self, message: str) -> None:
        """Keep the feedback (the controller's simulated person does not hear it)."""
        self.notes.append((self.clock(), message))

    def close(self) -> None:
        """Close the dashboard connection."""
        self.dashboard.close()
