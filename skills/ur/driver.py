"""The ur_rtde client in a process of its own: a crash inside it cannot take the caller down.

Why a process: ur_rtde 1.6.5 can crash the process that uses it. The case that made this module
necessary: after a stalled state stream, ``RTDEReceiveInterface.reconnect()`` opens a new socket
and waits for the controller's answer in ``RTDE::sendStart() -> RTDE::receive()``, while the
interface's old receive thread is still running: when that thread's 2.5 s read deadline
expires it calls ``RTDE::disconnect()``, which resets the very socket ``receive()`` is reading
(``socket_.reset()``), and the reconnecting thread dereferences a null socket (SIGSEGV in
``ur_rtde::RTDE::receive``). No Python-level lock can order two C++ threads of the library, and
destroying such an interface aborts the process as well ("write: Broken pipe"). So every
ur_rtde object lives in a child process (``python -m tendtree.skills.ur.driver FD``); the caller
talks to it over a socket pair. A crash of the child is a lost connection for the caller
(:class:`DriverDied`), recovery is a new child (never ``reconnect()`` on a used interface), and
a child that stops answering is killed.

Wire protocol (both ends in this module): length-prefixed frames
(``multiprocessing.connection.Connection.send_bytes``), JSON payloads, no pickle.

- request ``[id, op, args]``; reply ``[id, "ok", value]`` or ``[id, "err", kind, message]``;
- ``op`` is one of ``connect``, ``sync`` (end the period with ``waitPeriod``, start the next with
  ``initPeriod``, return the state), ``state``, ``rt`` (a real-time call, executed at once),
  ``send`` (a real-time call without a reply: the streaming commands ``servoJ`` and
  ``forceMode``, which the tree sends every period), ``block`` (a call that waits for the
  controller, run in the child's worker thread so real-time calls still pass while it waits),
  ``ping`` and ``close``;
- the state is one flat list (:data:`STATE_FIELDS`), its last item the ``send`` calls that
  failed since the previous state (``[method, message]`` pairs): one round trip per control
  period, as many one-way messages as the tree streams commands.

Each call has a deadline on the caller's side; a reply that comes after its deadline is
recognised by its id and dropped. The 2 ms period is held by ``waitPeriod`` in the child; the
cost of the hop is measured in ``benchmarks/ur_driver_latency.py``.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

#: The state the child returns with every ``sync`` / ``state``, in this order.
STATE_FIELDS = (
    "timestamp",
    "connected",
    "emergency_stopped",
    "protective_stopped",
    "safety_mode",
    "runtime_state",
    "digital_output_bits",
    "digital_input_bits",
    "q",
    "qd",
    "tcp_pose",
    "tcp_force",
    "failed_sends",
)

#: The ur_rtde methods the child will run, per interface (``c`` control, ``r`` receive, ``io``).
ALLOWED = {
    "c": {
        "servoJ",
        "servoStop",
        "forceMode",
        "forceModeStop",
        "forceModeSetDamping",
        "forceModeSetGainScaling",
        "zeroFtSensor",
        "setTcp",
        "setPayload",
        "stopScript",
        "isConnected",
    },
    "r": {"isConnected", "getTimestamp", "getSafetyMode", "getRuntimeState"},
    "io": {"setToolDigitalOut", "setStandardDigitalOut", "setConfigurableDigitalOut"},
}


class DriverError(RuntimeError):
    """The driver process answered a call with an error (ur_rtde raised, or a refusal)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class DriverTimeout(RuntimeError):
    """The driver process did not answer a call within its deadline."""


class DriverDied(RuntimeError):
    """The driver process has ended (crashed, killed, or closed)."""


# --- the caller's side ------------------------------------------------------------------------
class DriverProcess:
    """A child process that owns the ur_rtde interfaces; calls with deadlines.

    Not thread-safe by design beyond one lock around each call: the tick thread is its user.
    """

    def __init__(self) -> None:
        parent, child = socket.socketpair()
        self._sock = parent
        self._conn = Connection(os.dup(parent.fileno()))
        parent.close()
        fd = child.fileno()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tendtree.skills.ur.driver", str(fd)],
            pass_fds=(fd,),
            stdin=subprocess.DEVNULL,
            close_fds=True,
        )
        child.close()
        self._id = 0
        self._lock = threading.Lock()
        self._dead = ""

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return not self._dead and self.proc.poll() is None

    def why_dead(self) -> str:
        """A sentence on how the process ended ('' while it runs)."""
        code = self.proc.poll()
        if code is None:
            return self._dead
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            return f"the ur_rtde driver process was ended by {name}"
        return f"the ur_rtde driver process exited with status {code}"

    def call(self, op: str, *args: Any, timeout: float) -> Any:
        """Send one request and wait up to ``timeout`` [s] for its reply.

        Raises:
            DriverTimeout: no reply in time (the call may still complete later; its reply is
                dropped).
            DriverDied: the process has ended.
            DriverError: the call raised in the child.
        """
        with self._lock:
            if self._dead:
                raise DriverDied(self._dead)
            self._id += 1
            rid = self._id
            try:
                self._conn.send_bytes(json.dumps([rid, op, list(args)]).encode())
            except OSError as e:
                raise self._died(f"cannot write to the ur_rtde driver process ({e})") from e
            deadline = time.monotonic() + timeout
            while True:
                left = deadline - time.monotonic()
                try:
                    ready = self._conn.poll(max(left, 0.0))
                except OSError as e:
                    raise self._died(str(e)) from e
                if not ready:
                    raise DriverTimeout(
                        f"the ur_rtde driver did not answer {op} within {timeout * 1e3:.0f} ms"
                    )
                try:
                    reply = json.loads(self._conn.recv_bytes())
                except (EOFError, OSError) as e:
                    raise self._died("") from e
                if reply[0] != rid:
                    continue  # the late answer to a call whose deadline has passed
                if reply[1] == "ok":
                    return reply[2]
                raise DriverError(reply[2], reply[3])

    def send(self, iface: str, method: str, args: list[Any]) -> None:
        """A one-way streaming command (``servoJ``, ``forceMode``); its failure, if any, comes
        back in the ``failed_sends`` of the next state.

        Raises:
            DriverDied: the process has ended.
        """
        with self._lock:
            if self._dead:
                raise DriverDied(self._dead)
            try:
                self._conn.send_bytes(json.dumps([0, "send", [iface, method, args]]).encode())
            except OSError as e:
                raise self._died(f"cannot write to the ur_rtde driver process ({e})") from e

    def _died(self, detail: str) -> DriverDied:
        try:
            self.proc.wait(0.5)
        except subprocess.TimeoutExpired:
            pass
        self._dead = self.why_dead() or detail or "the ur_rtde driver process closed its pipe"
        return DriverDied(self._dead)

    def close(self, timeout: float = 2.0) -> None:
        """Ask the child to disconnect cleanly; kill it if it has not ended within ``timeout``."""
        if self.alive():
            try:
                self.call("close", timeout=timeout)
            except (DriverTimeout, DriverDied, DriverError):
                pass
        self.kill()

    def kill(self) -> None:
        """End the child at once (the OS closes its sockets) and reap it."""
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a process that ignores SIGKILL
            pass
        self._dead = self._dead or "closed"
        self._conn.close()


# --- the child's side -------------------------------------------------------------------------
class _Child:
    """The ur_rtde interfaces and the request loop of the driver process."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.write_lock = threading.Lock()
        self.ifaces: dict[str, Any] = {}
        self.t_start: Any = None
        self.failed: list[list[str]] = []
        self.blocking: queue.Queue[tuple[int, str, str, list[Any]] | None] = queue.Queue()
        threading.Thread(target=self._blocking_loop, name="ur-driver-block", daemon=True).start()

    def reply(self, rid: int, *body: Any) -> None:
        data = json.dumps([rid, *body]).encode()
        with self.write_lock:
            self.conn.send_bytes(data)

    def run(self) -> None:
        while True:
            try:
                rid, op, args = json.loads(self.conn.recv_bytes())
            except (EOFError, OSError):
                os._exit(0)  # the caller has gone: no destructors (they may abort)
            if op == "block":
                self.blocking.put((rid, *args))
                continue
            if op == "send":
                self.send(*args)
                continue
            try:
                value = self.dispatch(op, args)
            except _Refused as e:
                self.reply(rid, "err", "refused", str(e))
                continue
            except Exception as e:  # ur_rtde raises RuntimeError; anything else is reported too
                self.reply(rid, "err", type(e).__name__, str(e))
                continue
            self.reply(rid, "ok", value)
            if op == "close":
                os._exit(0)

    def send(self, iface: str, method: str, args: list[Any]) -> None:
        """A streaming command: no reply; a refusal or an error is reported with the next state."""
        try:
            ok = self.invoke(iface, method, args)
        except Exception as e:
            self.failed.append([method, f"{type(e).__name__}: {e}"])
        else:
            if ok is False:
                self.failed.append([method, "rejected by the controller"])

    def _blocking_loop(self) -> None:
        while True:
            item = self.blocking.get()
            if item is None:
                return
            rid, iface, method, args = item
            try:
                value = self.invoke(iface, method, args)
            except Exception as e:
                self.reply(rid, "err", type(e).__name__, str(e))
            else:
                self.reply(rid, "ok", value)

    def invoke(self, iface: str, method: str, args: list[Any]) -> Any:
        if method not in ALLOWED.get(iface, ()):
            raise _Refused(f"{iface}.{method} is not a driver call")
        obj = self.ifaces.get(iface)
        if obj is None:
            raise RuntimeError(f"not connected ({iface} interface)")
        return getattr(obj, method)(*args)

    def dispatch(self, op: str, args: list[Any]) -> Any:
        if op == "rt":
            return self.invoke(*args)
        if op == "sync":
            c = self.ifaces["c"]
            if self.t_start is not None:
                c.waitPeriod(self.t_start)
            self.t_start = c.initPeriod()
            return self.state()
        if op == "state":
            return self.state()
        if op == "connect":
            return self.connect(**args[0])
        if op == "ping":
            return args
        if op == "close":
            self.close()
            return None
        raise _Refused(f"unknown driver operation {op!r}")

    def state(self) -> list[Any]:
        r = self.ifaces["r"]
        return [
            r.getTimestamp(),
            r.isConnected(),
            r.isEmergencyStopped(),
            r.isProtectiveStopped(),
            r.getSafetyMode(),
            r.getRuntimeState(),
            r.getActualDigitalOutputBits(),
            r.getActualDigitalInputBits(),
            list(r.getActualQ()),
            list(r.getActualQd()),
            list(r.getActualTCPPose()),
            list(r.getActualTCPForce()),
            self.take_failed(),
        ]

    def take_failed(self) -> list[list[str]]:
        failed, self.failed = self.failed, []
        return failed

    def connect(
        self, host: str, frequency_hz: float, variables: list[str], rt_priority: int = 0
    ) -> str:
        """Receive first; refuse a stopped robot before uploading the control script. With
        ``rt_priority`` the request thread runs SCHED_FIFO first, so ur_rtde's receive threads,
        made from it, inherit the class. Returns a warning ('' when none)."""
        import rtde_control
        import rtde_io
        import rtde_receive

        warning = ""
        if rt_priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            except (OSError, AttributeError) as e:
                warning = f"the driver stays time-shared: no real-time priority {rt_priority} ({e})"
        r = rtde_receive.RTDEReceiveInterface(host, frequency_hz, variables)
        self.ifaces["r"] = r
        t_end = time.monotonic() + 1.0
        while r.getTimestamp() == 0.0 and time.monotonic() < t_end:
            time.sleep(0.005)
        if r.isEmergencyStopped():
            raise _Refused("emergency stop is active: release it and power the robot on")
        if r.isProtectiveStopped():
            raise _Refused(
                "protective stop is active: clear its cause, unlock it on the teach pendant, "
                "then reconnect()"
            )
        self.ifaces["c"] = rtde_control.RTDEControlInterface(host, frequency_hz)
        self.ifaces["io"] = rtde_io.RTDEIOInterface(host)
        return warning

    def close(self) -> None:
        for name in ("io", "c", "r"):
            iface = self.ifaces.pop(name, None)
            if iface is not None:
                try:
                    iface.disconnect()
                except RuntimeError:
                    pass


class _Refused(Exception):
    """A request the child will not carry out (with the reason for the person)."""


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        sys.exit("usage: python -m tendtree.skills.ur.driver FD (started by URRobot, not by hand)")
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle
    _Child(Connection(int(args[0]))).run()


if __name__ == "__main__":
    main()
