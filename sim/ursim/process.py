"""Start and stop the simulated controller as a subprocess (for tests, benches and examples).

ur_rtde hard-codes ports 30004 (RTDE) and 30003 (script) and its constructors hold the GIL, so
the controller always runs in its own process on UR's default ports, one at a time per host.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

UR_PORTS = (30004, 29999, 30003)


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
    """

    def __init__(
        self,
        args: Sequence[str] = (),
        startup_timeout: float = 60.0,
        env: dict[str, str] | None = None,
    ) -> None:
        self.args = list(args)
        self.startup_timeout = startup_timeout
        self.env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **(env or {})}
        self.proc: subprocess.Popen[str] | None = None
        self.info: dict[str, Any] = {}

    def start(self) -> UrsimProcess:
        busy = [p for p in UR_PORTS if not port_free(p)]
        if busy:
            raise RuntimeError(
                f"UR ports {busy} are in use on 127.0.0.1 (another controller running?)"
            )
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
        return self._kill()

    def __enter__(self) -> UrsimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
