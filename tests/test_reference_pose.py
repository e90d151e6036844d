"""Eqs. (2) and (3): relative pose at the DVSP and the desired final pose."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import KinematicsError
from tendtree.skills.reference_pose import desired_final_pose, relative_pose
from tendtree.skills.transforms import exp6, inv_T, make_T, rot_x


def test_golden_pure_translations() -> None:
    # camera = TCP, DVSP 0.2 m above the grasp: the grasp is 0.2 m behind the camera's origin
    base_T_dgp = make_T(p=np.array([0.4, 0.0, 0.1]))
    base_T_dvsp = make_T(p=np.array([0.4, 0.0, 0.3]))
    cam_T_obj = relative_pose(np.eye(4), base_T_dvsp, base_T_dgp)
    np.testing.assert_allclose(cam_T_obj, make_T(p=np.array([0.0, 0.0, -0.2])), atol=1e-15)
    dfp = desired_final_pose(make_T(p=np.array([0.5, 0.1, 0.35])), np.eye(4), cam_T_obj)
    np.testing.assert_allclose(dfp, make_T(p=np.array([0.5, 0.1, 0.15])), atol=1e-15)


def test_golden_with_hand_eye_and_rotation() -> None:
    # TCP pointing down (rot_x(pi)), camera 5 cm along the TCP's x axis, looking along the TCP z
    tcp_T_cam = make_T(p=np.array([0.05, 0.0, 0.0]))
    base_T_dvsp = make_T(rot_x(np.pi), np.array([0.3, 0.2, 0.4]))
    base_T_dgp = make_T(rot_x(np.pi), np.array([0.3, 0.2, 0.1]))
    cam_T_obj = relative_pose(tcp_T_cam, base_T_dvsp, base_T_dgp)
    # from the camera: the grasp is 0.3 m ahead along its z and 5 cm back along its x
    np.testing.assert_allclose(cam_T_obj, make_T(p=np.array([-0.05, 0.0, 0.3])), atol=1e-15)


def random_pose(rng: np.random.Generator, lin: float, ang: float) -> np.ndarray:
    return exp6(np.concatenate([rng.normal(scale=lin, size=3), rng.normal(scale=ang, size=3)]))


def test_round_trip_recovers_the_moved_grasp_exactly() -> None:
    """A world with a part carrying a marker. The user moves the part; the camera ends where it
    sees the marker as at the DVSP (IBVS converged). Eq. (3) must give the grasp on the moved
    part."""
    rng = np.random.default_rng(2021)
    for _ in range(20):
        tcp_T_cam = random_pose(rng, 0.05, 0.3)
        part_T_marker = random_pose(rng, 0.02, 0.5)
        part_T_grasp = random_pose(rng, 0.02, 0.5)
        base_T_part0 = random_pose(rng, 0.4, 1.0)
        base_T_dgp = base_T_part0 @ part_T_grasp
        base_T_dvsp = random_pose(rng, 0.4, 1.0)
        cam_T_marker = inv_T(base_T_dvsp @ tcp_T_cam) @ base_T_part0 @ part_T_marker  # RF1
        cam_T_obj = relative_pose(tcp_T_cam, base_T_dvsp, base_T_dgp)

        base_T_part1 = random_pose(rng, 0.4, 1.0)  # the part at its final place
        base_T_cam1 = base_T_part1 @ part_T_marker @ inv_T(cam_T_marker)  # sees RF1 again
        base_T_tcp1 = base_T_cam1 @ inv_T(tcp_T_cam)
        dfp = desired_final_pose(base_T_tcp1, tcp_T_cam, cam_T_obj)
        np.testing.assert_allclose(dfp, base_T_part1 @ part_T_grasp, atol=1e-12)
        # without motion the DFP is the DGP
        np.testing.assert_allclose(
            desired_final_pose(base_T_dvsp, tcp_T_cam, cam_T_obj), base_T_dgp, atol=1e-12
        )


def test_frames_are_not_interchangeable() -> None:
    """Passing cam_T_tcp where tcp_T_cam is expected gives a different pose: the name matters."""
    rng = np.random.default_rng(4)
    tcp_T_cam = random_pose(rng, 0.05, 0.3)
    base_T_dvsp, base_T_dgp = random_pose(rng, 0.4, 1.0), random_pose(rng, 0.4, 1.0)
    right = relative_pose(tcp_T_cam, base_T_dvsp, base_T_dgp)
    wrong = relative_pose(inv_T(tcp_T_cam), base_T_dvsp, base_T_dgp)
    assert np.linalg.norm(right[:3, 3] - wrong[:3, 3]) > 1e-3


def test_non_rigid_inputs_are_named() -> None:
    bad = np.eye(4)
    bad[0, 0] = 1.1
    with pytest.raises(KinematicsError, match="base_T_dgp"):
        relative_pose(np.eye(4), np.eye(4), bad)
    nan = np.eye(4)
    nan[1, 3] = np.nan
    with pytest.raises(KinematicsError, match="cam_T_obj"):
        desired_final_pose(np.eye(4), np.eye(4), nan)
