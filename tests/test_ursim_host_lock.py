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
    errors: list[BaseException] = []

    def start_second() -> None:
        try:
            UrsimProcess(["--kinematic"], lock_timeout=0.5).start().stop()
        except RuntimeError as e:
            errors.append(e)

    with UrsimProcess(["--kinematic", "--camera-port", "0"]):
        t0 = time.monotonic()
        t = threading.Thread(target=start_second)
        t.start()
        t.join(30.0)
        assert time.monotonic() - t0 < 5.0
    assert len(errors) == 1
    assert "another simulated controller held" in str(errors[0]) and "for more" in str(errors[0])


def test_a_second_start_from_the_same_thread_is_refused_at_once() -> None:
    """The thread that holds a controller would wait for itself: refused, not queued."""
    with UrsimProcess(["--kinematic", "--camera-port", "0"]):
        with pytest.raises(RuntimeError, match="started by this thread is still running"):
            UrsimProcess(["--kinematic"]).start()  # queued, it would wait 30 min for itself
    with UrsimProcess(["--kinematic", "--camera-port", "0"]) as again:  # stopped: starts again
        assert again.proc is not None and again.proc.poll() is None
