"""The part's ArUco marker in images rendered by the cell's wrist camera: decoded from several
views at 640×480 and 320×240, corners within a bound of the projection of the true corners."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.experiments.doctor import true_marker_pixels
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.markers import detect_marker, project_points
from tendtree.skills.scripted import move_tcp_linear
from tendtree.skills.transforms import exp6, inv_T, make_T


def _views(n: int, seed: int = 0) -> list[np.ndarray]:
    """n seeded camera poses as part_T_tcp: 4.5–8.5 cm above the top face, ±12 mm sideways,
    tilted up to 0.15 rad, turned up to ±1.5 rad about the tool axis."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        lift = rng.uniform(0.045, 0.085)
        dx, dy = rng.uniform(-0.012, 0.012, 2)
        rv = np.r_[rng.uniform(-0.15, 0.15, 2), rng.uniform(-1.5, 1.5)]
        out.append(make_T(p=[dx, dy, -lift]) @ exp6(np.r_[0.0, 0.0, 0.0, rv]))
    return out


def _true_corners_px(robot: SimRobot) -> np.ndarray:
    """Projection (4, 2) of the black square's corners, computed from the part's pose and the
    configuration (the marker plate lies on the top face, 0.1 mm thick, x right, y up)."""
    cfg = robot.cell.cfg
    h, s = cfg.part.height_mm / 1e3, cfg.part.marker_mm / 1e3
    corners_part = np.array(
        [
            [-s / 2, s / 2, h + 1e-4],
            [s / 2, s / 2, h + 1e-4],
            [s / 2, -s / 2, h + 1e-4],
            [-s / 2, -s / 2, h + 1e-4],
        ]
    )
    base_T_cam = robot.tcp_pose() @ robot.tcp_T_cam()
    cam_T_part = inv_T(base_T_cam) @ robot.cell.part_pose()
    pts = (cam_T_part @ np.c_[corners_part, np.ones(4)].T).T[:, :3]
    return project_points(robot.camera_intrinsics().K, pts)


# (width, height, max bound [px], mean bound [px]); measured on 8 views: max 0.35 / mean 0.18
# at 640×480, max 0.83 / mean 0.35 at 320×240 (camera noise 0.5 grey levels)
CASES = [(640, 480, 0.5, 0.3), (320, 240, 1.0, 0.5)]


@pytest.mark.parametrize(
    ("width", "height", "max_px", "mean_px"), CASES, ids=[f"{w}x{h}" for w, h, _, _ in CASES]
)
def test_marker_corners_match_projected_truth(width, height, max_px, mean_px):
    cfg = CellConfig(camera=CameraConfig(width=width, height=height))
    errors, sides = [], []
    with SimRobot(SimCell(cfg)) as robot:
        grasp = robot.cell.grasp_pose_true()
        for part_T_tcp in _views(8):
            move_tcp_linear(robot, grasp @ part_T_tcp, 0.3, settle=0.05)
            det = detect_marker(robot.camera_image(), cfg.part.marker_id)
            assert det is not None, f"marker not found from part_T_tcp\n{part_T_tcp}"
            truth = _true_corners_px(robot)
            # the doctor's truth (from the marker geom's pose) is the same projection
            np.testing.assert_allclose(true_marker_pixels(robot), truth, atol=1e-6)
            errors.append(np.linalg.norm(det.corners - truth, axis=1))
            sides.append(det.side_px)
    errors_arr = np.concatenate(errors)
    # at least ~24 px across, the size below which a 4x4 marker stops decoding
    assert min(sides) > 24.0 * width / 320
    assert errors_arr.max() <= max_px, errors_arr.round(3)
    assert errors_arr.mean() <= mean_px, errors_arr.round(3)


def test_hidden_marker_is_not_found():
    cfg = CellConfig(camera=CameraConfig(width=320, height=240))
    with SimRobot(SimCell(cfg)) as robot:
        move_tcp_linear(robot, robot.cell.grasp_pose_true() @ _views(1)[0], 0.3, settle=0.05)
        assert detect_marker(robot.camera_image(), cfg.part.marker_id) is not None
        robot.cell.set_marker_visible(False)
        move_tcp_linear(robot, robot.tcp_pose(), 0.05, settle=0.0)  # a new frame period
        assert detect_marker(robot.camera_image(), cfg.part.marker_id) is None
