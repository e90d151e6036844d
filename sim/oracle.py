"""A ground-truth taught skill: a test and training fixture, never a teaching result.

:func:`oracle_skill` builds the :class:`~tendtree.skills.taught_skill.TaughtSkill` that a perfect
teaching would produce in a cell, from the cell's ground truth, without images or IBVS:

- DGP: the user's grasp definition ``cell.grasp_pose_taught()`` (with its human error);
- DVSP: ``DVSP_LIFT_M`` back along the tool from the DGP; the relative pose by eq. (2);
- trajectory: the cell's demonstrator path (lift, over the box, above the bore, into the bore,
  with tremor), with the TCP exactly at the DVSP-relative pose over the part at every sample,
  as an ideal IBVS would keep it, recorded at ``rate_hz``; joints by IK along the path;
- DFP: the true seated part pose composed with the grasp, so a part picked at the DGP is
  seated exactly (eq. (3) of the ideal follower, without its 0.2 mm stop above the floor);
- RF1/RF2 features: the marker's corners projected into the ideal camera (no rendering).

Tests of tending leaves and trees use it so that they do not depend on the teaching tree; the
bench's default path teaches with the teaching tree (or loads ``--skill DIR``).
"""

from __future__ import annotations

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.sim.cell_identity import skill_metadata
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.reference_pose import DVSP_LIFT_M, relative_pose
from tendtree.skills.robot import CameraIntrinsics
from tendtree.skills.taught_skill import TaughtSkill, Trajectory
from tendtree.skills.transforms import inv_T, make_T


def _project(base_T_cam: np.ndarray, K: CameraIntrinsics, pts: np.ndarray) -> np.ndarray:
    """Pinhole projection of base-frame points (n, 3) into pixels (n, 2)."""
    p = (inv_T(base_T_cam) @ np.c_[pts, np.ones(len(pts))].T)[:3].T
    return np.c_[K.fx * p[:, 0] / p[:, 2] + K.cx, K.fy * p[:, 1] / p[:, 2] + K.cy]


def oracle_skill(cell: SimCell, rate_hz: float = 100.0, station: str | None = None) -> TaughtSkill:
    """The ideal taught skill of ``cell`` (see the module docstring) at one of its stations.

    The cell is not touched: the demonstration runs on a scratch cell of the same configuration.

    Args:
        cell: the cell whose configuration (seed included) defines the skill.
        rate_hz: sampling rate of the recorded trajectory [Hz].
        station: the station whose bore the part is carried into (default: the first).

    Returns:
        A valid TaughtSkill with ``metadata["teaching_method"] == "oracle"``.
    """
    scratch = SimCell(cell.cfg)
    robot = SimRobot(scratch)
    kin = robot.kinematics
    g = scratch.geometry
    dgp = scratch.grasp_pose_taught()
    part_T_dgp = inv_T(scratch.part_pose()) @ dgp
    dgp_T_dvsp = make_T(p=[0.0, 0.0, -DVSP_LIFT_M])
    dvsp = dgp @ dgp_T_dvsp
    tcp_T_cam = g.tcp_T_cam
    cam_T_obj = relative_pose(tcp_T_cam, dvsp, dgp)
    st = scratch.station(station)
    demo = scratch.start_demonstration(st.seated_part_pose())
    t = np.arange(demo.segments[0].t0, demo.t_end, 1.0 / rate_hz)
    T_tcp = np.array([demo.pose(ti) @ part_T_dgp @ dgp_T_dvsp for ti in t])  # (N, 4, 4)
    qs = [kin.ik(T_tcp[0], scratch.joint_positions())]
    for T in T_tcp[1:]:
        qs.append(kin.ik(T, qs[-1]))
    K = robot.camera_intrinsics()
    s = cell.cfg.part.marker_mm / 2e3
    corners_part = np.array(
        [
            [-s, -s, g.part_height],
            [s, -s, g.part_height],
            [s, s, g.part_height],
            [-s, s, g.part_height],
        ]
    )
    T_pick = demo.pose(t[0])
    T_end = demo.pose(t[-1])
    rf1 = _project(dvsp @ tcp_T_cam, K, (T_pick @ np.c_[corners_part, np.ones(4)].T)[:3].T)
    rf2 = _project(T_tcp[-1] @ tcp_T_cam, K, (T_end @ np.c_[corners_part, np.ones(4)].T)[:3].T)
    robot.close()
    return TaughtSkill(
        base_T_dgp=dgp,
        base_T_dvsp=dvsp,
        cam_T_obj=cam_T_obj,
        base_T_dfp=st.seated_part_pose() @ part_T_dgp,
        tcp_T_cam=tcp_T_cam,
        intrinsics=K,
        marker_id=cell.cfg.part.marker_id,
        marker_side_m=cell.cfg.part.marker_mm / 1e3,
        rf1_corners=rf1,
        rf2_corners=rf2,
        trajectory=Trajectory(t - t[0], np.array(qs), T_tcp),
        metadata={
            "robot": "UR5e",
            "tool": "suction cup + eye-in-hand camera",
            **skill_metadata(cell.cfg, st.name),
            "bore_depth_m": st.bore_depth,
            "teaching_method": "oracle",
        },
        timestamps={"servo_start": 0.0, "servo_end": float(t[-1] - t[0])},
    )
