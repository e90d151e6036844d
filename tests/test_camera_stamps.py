"""Frames stamped with the controller's clock: the simulated controller's MJPEG parts carry the
cell time of the state they show, the backend's reader keeps it (``cv2.VideoCapture`` drops
part headers) and ``URRobot.camera_frame_age`` turns it into each frame's true age."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from _ursim_helpers import small_cell, ur_config
from _view_helpers import free_port

from tendtree.sim.ursim.camera_stream import CameraStream
from tendtree.sim.ursim.process import UrsimProcess
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.ur.config import CameraConfig
from tendtree.skills.ur.mjpeg import StampedMjpegReader
from tendtree.skills.ur.robot import URRobot


class _Gradient:
    """A renderer of a test picture: a grey ramp whose level encodes the snapshot's qpos[0]."""

    def render(self, qpos: np.ndarray, mocap_pos: np.ndarray, mocap_quat: np.ndarray):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:] = int(qpos[0])
        img[:, :32, 1] = 200
        return img

    def close(self) -> None:
        pass


def _stream(port: int) -> CameraStream:
    s = CameraStream(_Gradient, "127.0.0.1", port, rate_hz=50.0)  # type: ignore[arg-type]
    s.start()
    return s


def test_the_reader_gives_each_frame_with_the_cell_time_of_its_state() -> None:
    port = free_port()
    stream = _stream(port)
    try:
        stream.offer(np.array([90.0]), np.zeros((0, 3)), np.zeros((0, 4)), cell_time=12.346)
        reader = StampedMjpegReader(f"http://127.0.0.1:{port}/stream.mjpg")
        try:
            ok, bgr, stamp = reader.read()
            assert ok and bgr is not None and bgr.shape == (48, 64, 3)
            assert stamp == pytest.approx(12.346, abs=1e-6)
            assert abs(int(bgr[:, 40:, 2].mean()) - 90) <= 3  # red channel = the grey level
            stream.offer(np.array([150.0]), np.zeros((0, 3)), np.zeros((0, 4)), cell_time=12.5)
            for _ in range(20):  # the next frames show the new state, with its time
                ok, bgr, stamp = reader.read()
                if stamp == pytest.approx(12.5):
                    break
            assert ok and stamp == pytest.approx(12.5, abs=1e-6)
            assert abs(int(bgr[:, 40:, 2].mean()) - 150) <= 3
            # a state offered without its time: parts without the header, NaN
            stream.offer(np.array([60.0]), np.zeros((0, 3)), np.zeros((0, 4)))
            for _ in range(20):
                ok, bgr, stamp = reader.read()
                if math.isnan(stamp):
                    break
            assert ok and math.isnan(stamp)
        finally:
            reader.close()
    finally:
        stream.stop()


def test_a_stream_that_is_not_multipart_is_a_clear_error() -> None:
    port = free_port()
    stream = _stream(port)
    try:
        stream.offer(np.array([90.0]), np.zeros((0, 3)), np.zeros((0, 4)), cell_time=1.0)
        with pytest.raises(SensorError, match="not multipart"):
            StampedMjpegReader(f"http://127.0.0.1:{port}/frame.jpg")
        with pytest.raises(SensorError, match="404"):
            StampedMjpegReader(f"http://127.0.0.1:{port}/nothing")
    finally:
        stream.stop()
    with pytest.raises(SensorError, match="cannot open"):
        StampedMjpegReader(f"http://127.0.0.1:{free_port()}/stream.mjpg", timeout_s=1.0)
    with pytest.raises(ConfigError, match="stamped"):
        CameraConfig(source="0", stamped=True)


def test_the_backend_reports_each_frames_age_on_the_controllers_clock(tmp_path) -> None:
    cell, path = small_cell(tmp_path)
    with UrsimProcess(["--cell", str(path), "--camera-port", str(free_port())]) as sim:
        assert sim.proc is not None
        try:  # as the episodes' session does: the controller (its camera 10 levels below) ahead
            os.setpriority(os.PRIO_PGRP, os.getpgid(sim.proc.pid), -10)
        except PermissionError:
            pass
        base = ur_config(cell, sim.info)
        stamped = base.replace(camera=base.camera.replace(stamped=True))
        with URRobot(stamped) as robot:
            q = robot.joint_positions()
            ages = []
            for i in range(600):  # 1.2 s: the last 1 s, about 30 frames at 30 Hz
                robot.servo_joints(q)
                robot.sync()
                # (the first frames may show the state of the controller's start: a stream
                # begins with the newest frame, and the renderer's start-up takes seconds on a
                # busy host)
                if i % 10 == 0 and i >= 100:
                    img = robot.camera_image()
                    assert img.shape == (120, 160, 3)
                    age = robot.camera_frame_age()
                    assert age is not None
                    ages.append(age)
        # a frame is at most a frame period old when rendered, plus rendering, encoding and
        # decoding; the age grows while a frame is held and drops when a new one arrives
        assert 0.0 <= min(ages) and max(ages) < 0.5
        assert np.any(np.diff(ages) < 0) and np.any(np.diff(ages) > 0)
        with URRobot(base) as robot:
            robot.sync()
            robot.camera_image()
            assert robot.camera_frame_age() is None  # VideoCapture: the age is unknown
