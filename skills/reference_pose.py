"""The two pose equations of teaching (Shi et al. 2021, eqs. (2) and (3)).

Frames: ``base`` the robot base (paper b), ``tcp`` the tool centre point (paper e, end effector),
``cam`` the eye-in-hand camera (paper c, OpenCV axes), ``obj`` the object frame (paper o). The
object frame is defined by the grasp: it is the TCP frame at the desired grasping pose, rigidly
carried by the object. So ``base_T_dgp`` is the TCP pose at the DGP, ``base_T_dvsp`` the TCP pose
at the desired visual-servoing pose (where RF1 is taken), and ``base_T_dfp`` the TCP pose that
places the object at its final place.

- eq. (2): ``c_x_o = c_x_e · (b_x_DVSP)^-1 · b_x_DGP``, i.e.
  ``cam_T_obj = inv(tcp_T_cam) · inv(base_T_dvsp) · base_T_dgp``, the grasp seen from the camera
  at the DVSP. IBVS keeps the camera at this relative pose while the user carries the object.
- eq. (3): ``DFP = b_x_e · e_x_c · c_x_o``, i.e.
  ``base_T_dfp = base_T_tcp · tcp_T_cam · cam_T_obj`` with ``base_T_tcp`` the TCP pose when the
  servoing ends (RF2).
"""

from __future__ import annotations

import numpy as np

from tendtree.skills.errors import KinematicsError
from tendtree.skills.transforms import inv_T, is_rigid

#: The DVSP is this far back along the tool from the DGP (where RF1 is taken): far enough for
#: the marker to fill a good part of the image, near enough to keep it sharp [m].
DVSP_LIFT_M = 0.06


def _rigid(name: str, T: np.ndarray) -> np.ndarray:
    A = np.asarray(T, dtype=float)
    if not is_rigid(A):
        raise KinematicsError(f"{name} must be a finite rigid 4x4 transform, got {A.tolist()}")
    return A


def relative_pose(
    tcp_T_cam: np.ndarray, base_T_dvsp: np.ndarray, base_T_dgp: np.ndarray
) -> np.ndarray:
    """Eq. (2): the object (grasp) frame seen from the camera at the DVSP.

    Args:
        tcp_T_cam: hand-eye transform, camera in the TCP frame (4, 4) (paper ``e_x_c``).
        base_T_dvsp: TCP pose at the desired visual-servoing pose (4, 4).
        base_T_dgp: TCP pose at the desired grasping pose (4, 4).

    Returns:
        cam_T_obj (4, 4) (paper ``c_x_o``).

    Raises:
        KinematicsError: an input is not a rigid transform.
    """
    cam_T_tcp = inv_T(_rigid("tcp_T_cam", tcp_T_cam))
    dvsp_T_dgp = inv_T(_rigid("base_T_dvsp", base_T_dvsp)) @ _rigid("base_T_dgp", base_T_dgp)
    return cam_T_tcp @ dvsp_T_dgp


def desired_final_pose(
    base_T_tcp: np.ndarray, tcp_T_cam: np.ndarray, cam_T_obj: np.ndarray
) -> np.ndarray:
    """Eq. (3): the TCP pose that puts the object where the camera sees it at the end (RF2).

    Args:
        base_T_tcp: TCP pose at the end of servoing (4, 4) (paper ``b_x_e``).
        tcp_T_cam: hand-eye transform (4, 4) (paper ``e_x_c``).
        cam_T_obj: relative pose from :func:`relative_pose` (4, 4) (paper ``c_x_o``).

    Returns:
        base_T_dfp (4, 4).

    Raises:
        KinematicsError: an input is not a rigid transform.
    """
    return (
        _rigid("base_T_tcp", base_T_tcp)
        @ _rigid("tcp_T_cam", tcp_T_cam)
        @ _rigid("cam_T_obj", cam_T_obj)
    )
