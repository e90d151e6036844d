"""Start and stop the simulated controller as a subprocess (for tests, benches and examples).

ur_rtde hard-codes ports 30004 (RTDE) and 30003 (script) and its constructors hold the GIL, so
the controller always runs in its own process on UR's default ports, one at a time per host.
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

UR_PORTS = (30004, 29999, 30003)
#: Host-wide lock file: one controller started by :class:`UrsimProcess` at a time per host.
#: How long a start waits for UR ports held by a controller that took no lock [s].
PORT_WAIT_S = 60.0
HOST_LOCK = Path(tempfile.gettempdir()) / f"tendtree-ursim-{os.getuid()}.lock"
#: The UrsimProcess objects of this process holding the host lock (at most one), by the thread
#: that started them.
_RUNNING: dict[int, int] = {}
#: Lines of the controller's output kept for :meth:`UrsimProcess.stop` (the newest ones).
OUTPUT_LINES = 2000


def port_free(port: int, host: str = "127.0.0.1") -> bool:
    """True when nothing listens on ``host:port``."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class UrsimProcess:
    """``python -m tendtree.sim.ursim`` in a subprocess; a context manager that always kills it.

    Args:
        args: extra command-line options (``--cell``, ``--kinematic``, ...).
        startup_timeout: seconds to wait for the ``URSIM READY`` line.
        env: extra environment variables.
        lock_timeout: seconds to wait for another controller started by this class (in any
            process of this host: parallel test runs, several checkouts) to stop. UR's ports
            admit one controller per host, so starts queue on a host-wide lock file instead of
            racing for the ports.
    """

    def __init__(
        self,
        args: Sequence[str] = (),
        startup_timeout: float = 60.0,
        env: dict[str, str] | None = None,
        lock_timeout: float = 1800.0,
    ) -> None:
        self.args = list(args)
        self.lock_timeout = lock_timeout
        self._lock: IO[bytes] | None = None
        self.startup_timeout = startup_timeout
        self.env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **(env or {})}
        self.proc: subprocess.Popen[str] | None = None
        self.info: dict[str, Any] = {}
        # the controller's stderr (and stdout after the ready line), read as it comes: a pipe
        # nobody reads fills at 64 kB and then blocks every log call in the controller, its
        # 500 Hz loop included
        self.output: deque[str] = deque(maxlen=OUTPUT_LINES)
        self._readers: list[threading.Thread] = []

    def _acquire_host_lock(self) -> None:
        if threading.get_ident() in _RUNNING.values():  # waiting for ourselves: for ever
            raise RuntimeError(
                "a simulated controller started by this thread is still running (UR's ports "
                "admit one per host): stop it before starting another"
            )
        f = open(HOST_LOCK, "ab")  # noqa: SIM115 - held until stop()
        deadline = time.monotonic() + self.lock_timeout
        while True:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if time.monotonic() > deadline:
                    f.close()
                    raise RuntimeError(
                        f"another simulated controller held {HOST_LOCK} for more than "
                        f"{self.lock_timeout:.0f} s"
                    ) from None
                time.sleep(0.2)
            else:
                self._lock = f
                _RUNNING[id(self)] = threading.get_ident()
                return

    def _release_host_lock(self) -> None:
        if self._lock is not None:
            self._lock.close()  # closing the file releases the lock
            self._lock = None
            _RUNNING.pop(id(self), None)

    def start(self) -> UrsimProcess:
        self._acquire_host_lock()
        try:
            return self._start()
        except BaseException:
            self._release_host_lock()
            raise

    def _start(self) -> UrsimProcess:
        # a controller not started by this class (``tendtree ursim`` by hand, a real robot's
        # tunnel) holds no lock: give it a short while, then say what is in the way
        deadline = time.monotonic() + min(self.lock_timeout, PORT_WAIT_S)
        while busy := [p for p in UR_PORTS if not port_free(p)]:
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"UR ports {busy} are in use on 127.0.0.1 (another controller running?)"
                )
            time.sleep(0.2)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tendtree.sim.ursim", "--exit-with-parent", *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=self.env,
            start_new_session=True,
        )
        self.output.clear()
        self._readers = []
        assert self.proc.stdout is not None and self.proc.stderr is not None
        self._read_in_background(self.proc.stderr)
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                line = self.proc.stdout.readline()
                if line.startswith("URSIM READY "):
                    self.info = json.loads(line[len("URSIM READY ") :])
                    self._read_in_background(self.proc.stdout)
                    return self
                if line:
                    self.output.append(line)
                if not line and self.proc.poll() is not None:
                    break
            elif self.proc.poll() is not None:
                break
        err = self._kill()
        raise RuntimeError(f"ursim did not start: {err[-2000:]}")

    def _read_in_background(self, pipe: IO[str]) -> None:
        def read() -> None:
            try:
                for line in pipe:
                    self.output.append(line)
            except (OSError, ValueError):
                pass  # closed

        t = threading.Thread(target=read, name="ursim-output", daemon=True)
        t.start()
        self._readers.append(t)

    def dashboard(self, request: str, timeout: float = 2.0) -> str:
        """Send one dashboard request and return the reply line."""
        with socket.create_connection(
            ("127.0.0.1", int(self.info.get("dashboard_port", 29999))), timeout=timeout
        ) as s:
            f = s.makefile("rwb")
            f.readline()  # welcome
            f.write((request + "\n").encode())
            f.flush()
            return f.readline().decode().strip()

    @property
    def calibration(self) -> Path:
        return Path(self.info["calibration"])

    def _kill(self) -> str:
        p = self.proc
        if p is None:
            return ""
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                p.wait(10.0)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5.0)
        for t in self._readers:  # they end at the pipes' end of file
            t.join(5.0)
        self._readers = []
        for pipe in (p.stdout, p.stderr):
            if pipe is not None:
                pipe.close()
        self.proc = None
        return "".join(self.output)

    def stop(self) -> str:
        """Terminate (then kill) the process group; returns its output (the newest
        ``OUTPUT_LINES`` lines of its stderr, and of stdout after the ready line)."""
        try:
            return self._kill()
        finally:
            self._release_host_lock()

    def __enter__(self) -> UrsimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
