"""Hand-eye calibration: Tsai on exact synthetic data, and in the simulated cell with the part's
ArUco marker (id 7, 13 mm), where the true tcp_T_cam is known."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import SensorError
from tendtree.skills.transforms import exp6, inv_T, make_T, pose_error, rot_x
from tendtree.skills.ur.calibration import (
    _move_to,
    calibrate_hand_eye,
    solve_hand_eye,
    viewing_poses,
)


def test_tsai_recovers_an_exact_transform() -> None:
    rng = np.random.default_rng(3)
    X = make_T(rot_x(0.45), [0.01, 0.05, -0.045])  # tcp_T_cam
    base_T_marker = make_T(p=[0.45, -0.15, 0.04])
    view = make_T(np.diag([1.0, -1.0, -1.0]), [0.45, -0.15, 0.2])
    tcps = [
        view @ exp6(np.r_[rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.3, 0.3, 3)])
        for _ in range(10)
    ]
    obs = [inv_T(T @ X) @ base_T_marker for T in tcps]
    res = solve_hand_eye(tcps, obs)
    dp, da = pose_error(res.tcp_T_cam, X)
    assert dp < 1e-6 and da < 1e-6
    assert res.residual_mm < 1e-3
    with pytest.raises(SensorError, match="at least 3"):
        solve_hand_eye(tcps[:2], obs[:2])


def test_viewing_poses_spread() -> None:
    view = make_T(np.diag([1.0, -1.0, -1.0]), [0.45, -0.15, 0.2])
    poses = viewing_poses(view, 16, tilt_deg=12.0, shift=0.015, turn_deg=40.0)
    assert len(poses) == 16
    angles = [np.degrees(pose_error(view, T)[1]) for T in poses]
    shifts = [np.max(np.abs((inv_T(view) @ T)[:3, 3])) for T in poses]
    assert max(angles) < 12.0 * np.sqrt(2) + 40.0 and min(angles) > 1.0
    assert max(shifts) <= 0.015 + 1e-12
    steps = [np.degrees(pose_error(a, b)[1]) for a, b in zip(poses, poses[1:], strict=False)]
    assert np.median(steps) > 10.0  # consecutive motions rotate a lot (Tsai needs it)


def test_hand_eye_in_the_simulated_cell() -> None:
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CellConfig
    from tendtree.sim.sim_robot import SimRobot

    cfg = CellConfig()
    cell = SimCell(cfg)
    robot = SimRobot(cell)
    # scene set-up for calibration: the demonstrator's hand out of view, and the model's sites
    # (drawn as small spheres, one on the marker's centre) hidden from the camera
    cell.data.mocap_pos[cell._hand_mocap] += np.array([0.3, 0.0, 0.3])
    cell.model.site_rgba[:, 3] = 0.0
    try:
        view = robot.tcp_pose() @ make_T(p=[0.0, 0.0, 0.11])  # cup 4 cm above the marker
        _move_to(robot, view, 2.0)
        res = calibrate_hand_eye(
            robot,
            viewing_poses(view, 24, tilt_deg=12.0, shift=0.015, turn_deg=40.0),
            cfg.part.marker_id,
            cfg.part.marker_mm / 1000.0,
        )
        dp, da = pose_error(res.tcp_T_cam, robot.tcp_T_cam())
        print(
            f"hand-eye: {res.poses_used} poses, error {dp * 1e3:.3f} mm {np.degrees(da):.3f} deg, "
            f"residual {res.residual_mm:.3f} mm {res.residual_deg:.3f} deg"
        )
        assert res.poses_used >= 20
        assert dp < 1e-3 and np.degrees(da) < 0.2
    finally:
        robot.close()
