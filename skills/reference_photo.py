"""Reference photos: an image, the marker features in it, and the poses at which it was taken."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendtree.skills.markers import detect_marker, marker_pose
from tendtree.skills.robot import Robot


@dataclass(frozen=True, eq=False)
class ReferencePhoto:
    """One photo of the marker (RF1 at the DVSP, RF2 at the end of the demonstration).

    Attributes:
        image: RGB image (H, W, 3) uint8.
        corners: marker corners (4, 2) [px], sub-pixel, OpenCV order.
        base_T_tcp: TCP pose when the photo was taken (4, 4).
        cam_T_marker: marker pose estimated from the corners and the marker's size (4, 4).
        time: robot clock [s].
    """

    image: np.ndarray
    corners: np.ndarray
    base_T_tcp: np.ndarray
    cam_T_marker: np.ndarray
    time: float


def take_reference_photo(robot: Robot, marker_id: int, side_m: float) -> ReferencePhoto | None:
    """Capture an image at the current pose and detect the marker; None when it is not seen."""
    image = robot.camera_image()
    det = detect_marker(image, marker_id)
    if det is None:
        return None
    K = robot.camera_intrinsics().K
    return ReferencePhoto(
        image, det.corners.copy(), robot.tcp_pose(), marker_pose(det.corners, side_m, K), robot.time
    )
