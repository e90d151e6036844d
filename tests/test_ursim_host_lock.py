"""UR's ports admit one simulated controller per host: starts queue on a host-wide lock instead
of racing for the ports (parallel test runs, several checkouts on one machine)."""

from __future__ import annotations

import threading
import time

import pytest

from tendtree.sim.ursim.process import UR_PORTS, UrsimProcess, port_free

pytest.importorskip("rtde_control")


def test_a_second_controller_waits_for_the_first_and_then_starts() -> None:
    first = UrsimProcess(["--kinematic", "--camera-port", "0"]).start()
    started: list[float] = []
    second = UrsimProcess(["--kinematic", "--camera-port", "0"], lock_timeout=120.0)

    def start_second() -> None:
        second.start()
        started.append(time.monotonic())

    t = threading.Thread(target=start_second)
    try:
        t.start()
        time.sleep(1.5)
        assert started == [] and t.is_alive()  # queued, not failed on busy ports
        stopped_at = time.monotonic()
        first.stop()
        t.join(60.0)
        assert len(started) == 1 and started[0] > stopped_at
        assert second.proc is not None and second.proc.poll() is None
    finally:
        first.stop()
        t.join(60.0)
        second.stop()
    assert all(port_free(p) for p in UR_PORTS)


def test_a_controller_held_too_long_is_a_clear_error() -> None:
    with UrsimProcess(["--kinematic", "--camera-port", "0"]):
        t0 = time.monotonic()
        with pytest.raises(RuntimeError, match="another simulated controller held .* for more"):
            UrsimProcess(["--kinematic"], lock_timeout=0.5).start()
        assert time.monotonic() - t0 < 5.0
