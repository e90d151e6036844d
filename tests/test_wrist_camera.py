"""The wrist camera renders without multisampling: the marker (a texture) comes out as in a
multisampled rendering, pixel for pixel but for a handful and with the same detected corners,
and the cell's other renderers keep the model's multisampling."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.sim_robot import WRIST_CAMERA_SAMPLES, SimRobot
from tendtree.skills.errors import ConfigError
from tendtree.skills.markers import detect_marker, project_points
from tendtree.skills.scripted import move_tcp_linear
from tendtree.skills.transforms import exp6, inv_T, make_T


def _marker_corners_px(robot: SimRobot) -> np.ndarray:
    """Projection (4, 2) of the marker's black square (on the part's top face)."""
    cfg = robot.cell.cfg
    h, s = cfg.part.height_mm / 1e3, cfg.part.marker_mm / 1e3
    corners = np.array([[-s, s], [s, s], [s, -s], [-s, -s]]) / 2
    pts_part = np.c_[corners, np.full(4, h + 1e-4), np.ones(4)]
    cam_T_part = inv_T(robot.tcp_pose() @ robot.tcp_T_cam()) @ robot.cell.part_pose()
    return project_points(robot.camera_intrinsics().K, (cam_T_part @ pts_part.T).T[:, :3])


def test_marker_pixels_and_corners_match_a_multisampled_rendering():
    cfg = CellConfig(camera=CameraConfig(width=640, height=480, noise_px=0.0))
    rng = np.random.default_rng(4)
    with SimRobot(SimCell(cfg)) as robot:
        m, d = robot.cell.model, robot.cell.data
        assert m.vis.quality.offsamples == 4 and WRIST_CAMERA_SAMPLES == 0
        reference = mujoco.Renderer(m, 480, 640)  # the model's multisampling
        grasp = robot.cell.grasp_pose_true()
        for _ in range(5):
            rv = np.r_[rng.uniform(-0.12, 0.12, 2), rng.uniform(-1.2, 1.2)]
            view = make_T(p=[*rng.uniform(-0.01, 0.01, 2), -rng.uniform(0.05, 0.08)])
            move_tcp_linear(robot, grasp @ view @ exp6(np.r_[0.0, 0.0, 0.0, rv]), 0.3, settle=0.05)
            ours = robot.camera_image()
            reference.update_scene(d, camera="wrist_cam")
            multisampled = reference.render()
            # the black square grown by 15 %: what corner refinement looks at
            truth = _marker_corners_px(robot)
            centre = truth.mean(axis=0)
            region = np.zeros(ours.shape[:2], np.uint8)
            grown = centre + 1.15 * (truth - centre)
            cv2.fillConvexPoly(region, np.round(grown).astype(np.int32), 1)
            differ = np.any(ours != multisampled, axis=2) & (region > 0)
            assert differ.sum() <= 0.002 * region.sum()
            a = detect_marker(ours, cfg.part.marker_id)
            b = detect_marker(multisampled, cfg.part.marker_id)
            assert a is not None and b is not None
            np.testing.assert_allclose(a.corners, b.corners, atol=0.02)
            # multisampling smooths geometry edges: the silhouettes are where images differ
            assert np.any(ours != multisampled)
        reference.close()
    assert m.vis.quality.offsamples == 4  # the model is left as it was


def test_a_late_camera_gives_the_frame_rendered_n_periods_earlier():
    # the same seeded cell, one camera 2 frames late: while the arm moves, its frame k is the
    # prompt camera's frame k - 2, pixel for pixel (noise included); at the start it gives the
    # oldest frame it has
    late = 2

    def frames(latency: int) -> list[np.ndarray]:
        cfg = CellConfig(camera=CameraConfig(width=160, height=120, latency_frames=latency))
        out = []
        with SimRobot(SimCell(cfg)) as robot:
            q0 = robot.joint_positions()
            period = 1.0 / cfg.camera.rate_hz
            n = round(period / robot.period)
            for k in range(6):
                out.append(robot.camera_image())
                for i in range(n):  # the wrist turns between frames: every frame differs
                    robot.servo_joints(q0 + [0, 0, 0, 0, 0, 0.02 * (k * n + i + 1) / n])
                    robot.sync()
        return out

    prompt, delayed = frames(0), frames(late)
    assert all(not np.array_equal(a, b) for a, b in zip(prompt, prompt[1:], strict=False))
    for k in range(late, 6):
        assert np.array_equal(delayed[k], prompt[k - late])
    assert all(np.array_equal(delayed[k], prompt[0]) for k in range(late))


def test_camera_latency_is_checked():
    with pytest.raises(ConfigError, match="latency_frames"):
        CameraConfig(latency_frames=-1)
