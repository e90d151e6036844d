"""Determinism and no aliasing (dm_control style): the same seed and commands give bit-identical
joints, wrenches and images; another seed gives other sensor noise; returned arrays are copies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.scenarios import grasp_part
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.robot import ForceModeCommand
from tendtree.skills.scripted import hold, move_tcp_linear
from tendtree.skills.transforms import make_T


@dataclass
class Trace:
    q: np.ndarray  # (n, 6) [rad], one row per control period
    wrench: np.ndarray  # (n, 6) [N, N·m]
    images: list[np.ndarray]  # (H, W, 3) uint8, one every 0.25 s of the scripted part
    part: np.ndarray  # (4, 4) final base_T_part


def _cfg(seed: int) -> CellConfig:
    return CellConfig(seed=seed, camera=CameraConfig(width=160, height=120, noise_px=2.0))


def _script(robot: SimRobot) -> Trace:
    """A fixed command sequence: a Cartesian move with images, a grasp (contacts, the seal),
    a force-mode push in the air, joint servo targets."""
    q, w, images = [], [], []
    sync = robot.sync

    def recording_sync() -> None:
        sync()
        q.append(robot.joint_positions())
        w.append(robot.wrench())

    robot.sync = recording_sync  # type: ignore[method-assign]
    try:
        robot.zero_ft()
        start = robot.tcp_pose()
        for k in range(4):
            move_tcp_linear(
                robot, start @ make_T(p=[0.01 * k, -0.01 * k, 0.02 * k]), 0.25, settle=0.0
            )
            images.append(robot.camera_image())
        move_tcp_linear(robot, start, 0.3, settle=0.0)
        grasp_part(robot)
        images.append(robot.camera_image())
        robot.force_mode(
            ForceModeCommand(
                task_frame=robot.tcp_pose(),
                selection=np.array([1, 0, 1, 0, 0, 0.0]),
                wrench=np.array([2.0, 0, 5.0, 0, 0, 0]),
                limits=np.array([0.01, 0.01, 0.01, 0.05, 0.05, 0.05]),
            )
        )
        for _ in range(100):
            robot.sync()
        robot.force_mode_stop()
        q_goal = robot.joint_positions() + np.array([0.05, -0.03, 0.02, 0.0, 0.04, -0.1])
        for _ in range(100):
            robot.servo_joints(q_goal)
            robot.sync()
        hold(robot, 0.05)
        images.append(robot.camera_image())
    finally:
        del robot.sync
    return Trace(np.array(q), np.array(w), images, robot.cell.part_pose())


@pytest.fixture(scope="module")
def traces() -> dict[str, Trace]:
    out = {}
    for name, seed in (("a", 3), ("b", 3), ("other", 4)):
        with SimRobot(SimCell(_cfg(seed))) as robot:
            out[name] = _script(robot)
    return out


def test_same_seed_is_bit_identical(traces):
    a, b = traces["a"], traces["b"]
    assert a.q.shape == b.q.shape and a.q.shape[0] > 1500  # the whole script was recorded
    assert np.array_equal(a.q, b.q)
    assert np.array_equal(a.wrench, b.wrench)
    assert np.array_equal(a.part, b.part)
    assert len(a.images) == len(b.images) == 6
    for ia, ib in zip(a.images, b.images, strict=True):
        assert ia.dtype == np.uint8 and ia.shape == (120, 160, 3)
        assert np.array_equal(ia, ib)
    # the script did something: the robot moved and the part was lifted in the cup
    assert np.ptp(a.q, axis=0).max() > 0.1
    assert a.part[2, 3] > 0.1


def test_other_seed_gives_other_sensor_noise(traces):
    a, o = traces["a"], traces["other"]
    dw = a.wrench[:, :3] - o.wrench[:, :3]
    # bias (1 N std) and noise differ: the force traces differ nearly everywhere ...
    assert np.mean(np.any(dw != 0.0, axis=1)) > 0.99
    # ... and the difference fluctuates like filtered noise, not only a constant bias
    assert np.std(np.diff(dw, axis=0)) > 1e-3
    # the images carry other pixel noise (2 grey levels): most pixels differ
    for ia, io in zip(a.images, o.images, strict=True):
        assert np.mean(ia != io) > 0.5
        assert abs(float(np.mean(ia.astype(float) - io.astype(float)))) < 1.0  # same scene


def test_returned_arrays_are_copies():
    """Mutating everything the robot returns changes nothing: a twin that does not mutate stays
    bit-identical, and no returned array shares memory with MjData."""
    cfg = _cfg(5)
    with SimRobot(SimCell(cfg)) as robot, SimRobot(SimCell(cfg)) as twin:
        d = robot.cell.data
        sim_arrays = [
            d.qpos,
            d.qvel,
            d.ctrl,
            d.sensordata,
            d.site_xpos,
            d.site_xmat,
            d.xpos,
            d.xmat,
            d.geom_xpos,
            d.mocap_pos,
        ]
        target = robot.tcp_pose() @ make_T(p=[0.01, 0.0, 0.01])
        for step in range(60):
            got = {
                "joint_positions": robot.joint_positions(),
                "joint_velocities": robot.joint_velocities(),
                "tcp_pose": robot.tcp_pose(),
                "wrench": robot.wrench(),
                "raw_tcp_wrench_base": robot.raw_tcp_wrench_base(),
                "tcp_T_cam": robot.tcp_T_cam(),
                "K": robot.camera_intrinsics().K,
                "servo_tcp": robot.servo_tcp(target),
                "part_pose": robot.cell.part_pose(),
            }
            twin.servo_tcp(target)
            if step % 20 == 0:
                # the twin reads its camera as often: frames draw from the noise generator
                got["image"] = robot.camera_image()
                again = robot.camera_image()  # the same cached frame, a fresh copy
                assert again is not got["image"] and np.array_equal(again, got["image"])
                twin.camera_image()
                twin.camera_image()
            for name, arr in got.items():
                assert isinstance(arr, np.ndarray), name
                for s in sim_arrays:
                    assert not np.shares_memory(arr, s), name
                arr[...] = 0 if arr.dtype == np.uint8 else 1e3  # vandalise it
            if step % 20 == 0:
                assert np.array_equal(robot.camera_image(), again)  # the cache is intact
                twin.camera_image()
            robot.sync()
            twin.sync()
        assert np.array_equal(robot.joint_positions(), twin.joint_positions())
        assert np.array_equal(robot.wrench(), twin.wrench())
        assert np.array_equal(robot.tcp_T_cam(), twin.tcp_T_cam())
        assert np.array_equal(robot.camera_image(), twin.camera_image())
        np.testing.assert_allclose(robot.tcp_pose()[:3, 3], target[:3, 3], atol=2e-3)


def test_reading_the_camera_does_not_change_the_physics():
    """An observation must not change the simulation: a robot whose camera is read every period
    follows the same force-mode trajectory as one whose camera is never read."""
    runs = []
    for read_camera in (False, True):
        with SimRobot(SimCell(_cfg(6))) as robot:
            robot.zero_ft()
            robot.force_mode(
                ForceModeCommand(
                    task_frame=robot.tcp_pose(),
                    selection=np.array([1, 1, 1, 0, 0, 0.0]),
                    wrench=np.zeros(6),
                    limits=np.array([0.01, 0.01, 0.01, 0.05, 0.05, 0.05]),
                )
            )
            for _ in range(100):
                if read_camera:
                    robot.camera_image()
                robot.sync()
            runs.append((robot.joint_positions(), robot.wrench()))
    assert np.array_equal(runs[0][1], runs[1][1])
    assert np.array_equal(runs[0][0], runs[1][0])
