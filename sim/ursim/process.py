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
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

UR_PORTS = (30004, 29999, 30003)
#: Host-wide lock file: one controller started by :class:`UrsimProcess` at a time per host.
#: How long a start waits for UR ports held by a controller that took no lock [s].
PORT_WAIT_S = 60.0
HOST_LOCK = Path(tempfile.gettempdir()) / f"tendtree-ursim-{os.getuid()}.lock"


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

    def _acquire_host_lock(self) -> None:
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
                return

    def _release_host_lock(self) -> None:
        if self._lock is not None:
            self._lock.close()  # closing the file releases the lock
            self._lock = None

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
        deadline = time.monotonic() + self.startup_timeout
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                line = self.proc.stdout.readline()
                if line.startswith("URSIM READY "):
                    self.info = json.loads(line[len("URSIM READY ") :])
                    return self
                if not line and self.proc.poll() is not None:
                    break
            elif self.proc.poll() is not None:
                break
        err = self._kill()
        raise RuntimeError(f"ursim did not start: {err[-2000:]}")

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
        try:
            _, err = p.communicate(timeout=5.0)
        except (subprocess.TimeoutExpired, ValueError):
            err = ""
        self.proc = None
        return err or ""

    def stop(self) -> str:
        """Terminate (then kill) the process group; returns its stderr."""
        try:
            return self._kill()
        finally:
            self._release_host_lock()

    def __enter__(self) -> UrsimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
