"""ArUco fiducials (dictionary 4X4_50): the texture the cell renders, detection and marker pose.

Pixel convention (used by every function here and by :func:`project_points`): the centre of pixel
``(row r, column c)`` is at image coordinates ``(u, v) = (c, r)``, the convention of OpenCV's
detectors. A camera matrix ``K`` is given in that convention, so ``u = fx·X/Z + cx``. A renderer
whose pixel ``c`` spans ``[c, c + 1)`` (OpenGL, MuJoCo) has its principal point half a pixel
further: a centred principal point is ``cx = (width − 1)/2``, ``cy = (height − 1)/2`` here, not
``width/2``, ``height/2``.

Marker frame (:func:`marker_object_points`, :func:`marker_pose`): origin at the centre of the
black square, x towards the marker's right edge, y towards its top edge (row 0 of
:func:`marker_texture`), z out of the printed face towards the viewer. The corners come in
OpenCV's order: top-left, top-right, bottom-right, bottom-left, i.e. ``(−s/2, s/2)``,
``(s/2, s/2)``, ``(s/2, −s/2)``, ``(−s/2, −s/2)`` for side ``s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tendtree.skills.errors import SensorError
from tendtree.skills.transforms import make_T, rotvec_to_R

#: The one dictionary tendtree uses.
DICTIONARY_ID = cv2.aruco.DICT_4X4_50
#: Number of ids in the dictionary.
DICTIONARY_SIZE = 50
#: Modules (cells) across a 4x4 marker including its one-module black border.
MARKER_MODULES = 6


def _dictionary() -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(DICTIONARY_ID)


def _check_id(marker_id: int) -> None:
    if isinstance(marker_id, bool) or not isinstance(marker_id, (int, np.integer)):
        raise SensorError(f"marker_id must be an integer, got {marker_id!r}")
    if not 0 <= int(marker_id) < DICTIONARY_SIZE:
        raise SensorError(f"marker_id {marker_id} is not in 4X4_50 (0..{DICTIONARY_SIZE - 1})")


def marker_texture(marker_id: int, size_px: int = 200, quiet_px: int | None = None) -> np.ndarray:
    """Image of a 4X4_50 marker surrounded by a white quiet zone, for use as a texture.

    Rows are in the order OpenCV produces (row 0 is the marker's top edge); a renderer must not
    flip them, a mirrored marker does not decode.

    Args:
        marker_id: id in 4X4_50, 0..49.
        size_px: side of the black square (border included) [px]; at least 2 px per module.
        quiet_px: width of the white margin on each side [px]; None for one module
            (``size_px // 6``), the minimum the detector needs to find the border.

    Returns:
        (size_px + 2·quiet_px, size_px + 2·quiet_px, 3) uint8 RGB image. The black square
        covers the fraction ``size_px / (size_px + 2·quiet_px)`` of the texture's side.

    Raises:
        SensorError: an id outside the dictionary, or sizes too small.
    """
    _check_id(marker_id)
    if size_px < 2 * MARKER_MODULES:
        raise SensorError(f"size_px must be at least {2 * MARKER_MODULES}, got {size_px}")
    q = size_px // MARKER_MODULES if quiet_px is None else int(quiet_px)
    if q < 0:
        raise SensorError(f"quiet_px must be >= 0, got {quiet_px}")
    grey = cv2.aruco.generateImageMarker(_dictionary(), int(marker_id), int(size_px), borderBits=1)
    grey = cv2.copyMakeBorder(grey, q, q, q, q, cv2.BORDER_CONSTANT, value=255)
    return np.ascontiguousarray(np.repeat(grey[:, :, None], 3, axis=2))


@dataclass(frozen=True)
class MarkerDetection:
    """One detected marker.

    Attributes:
        marker_id: its id in 4X4_50.
        corners: (4, 2) image coordinates [px] (pixel centres at integers), OpenCV's order:
            top-left, top-right, bottom-right, bottom-left of the printed marker.
    """

    marker_id: int
    corners: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        """Mean of the corners (2,) [px]."""
        return self.corners.mean(axis=0)

    @property
    def side_px(self) -> float:
        """Mean side length [px]."""
        d = self.corners - np.roll(self.corners, -1, axis=0)
        return float(np.mean(np.linalg.norm(d, axis=1)))


def _detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # A tighter stop than the default 0.1 px: the teaching accuracy is limited by these corners.
    params.cornerRefinementMinAccuracy = 0.01
    params.cornerRefinementMaxIterations = 50
    return cv2.aruco.ArucoDetector(_dictionary(), params)


def _check_image(image_rgb: np.ndarray) -> None:
    if not isinstance(image_rgb, np.ndarray):
        raise SensorError(f"camera image must be a numpy array, got {type(image_rgb).__name__}")
    if image_rgb.dtype != np.uint8:
        raise SensorError(f"camera image must be uint8, got {image_rgb.dtype}")
    if image_rgb.ndim != 3 or image_rgb.shape[2] != 3:
        raise SensorError(f"camera image must be (H, W, 3) RGB, got shape {image_rgb.shape}")
    if image_rgb.shape[0] == 0 or image_rgb.shape[1] == 0:
        raise SensorError(f"camera image is empty, shape {image_rgb.shape}")


def detect_marker(image_rgb: np.ndarray, marker_id: int) -> MarkerDetection | None:
    """Find marker ``marker_id`` and refine its corners to sub-pixel accuracy.

    Args:
        image_rgb: (H, W, 3) uint8 RGB image.
        marker_id: id to look for in 4X4_50.

    Returns:
        The detection, or None when the marker is not in the image. When the id is seen more
        than once, the largest instance (the nearest) is returned.

    Raises:
        SensorError: the image is not a non-empty (H, W, 3) uint8 array, or the id is invalid.
    """
    _check_image(image_rgb)
    _check_id(marker_id)
    grey = cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _ = _detector().detectMarkers(grey)
    if ids is None:
        return None
    best: np.ndarray | None = None
    best_area = -1.0
    for c, i in zip(corners, ids.ravel(), strict=True):
        if int(i) != int(marker_id):
            continue
        pts = np.asarray(c, dtype=float).reshape(4, 2)
        area = abs(float(cv2.contourArea(pts.astype(np.float32))))
        if area > best_area:
            best, best_area = pts, area
    if best is None:
        return None
    return MarkerDetection(int(marker_id), best)


def marker_object_points(side_m: float) -> np.ndarray:
    """Corners of the black square in the marker frame (see module doc), OpenCV's order.

    Args:
        side_m: side of the black square [m].

    Returns:
        (4, 3) corner positions [m], z = 0.
    """
    if not np.isfinite(side_m) or side_m <= 0:
        raise SensorError(f"marker side must be a positive length [m], got {side_m}")
    h = side_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def project_points(K: np.ndarray, cam_pts: np.ndarray) -> np.ndarray:
    """Pinhole projection of points given in the camera frame (module's pixel convention).

    Args:
        K: camera matrix (3, 3) [px].
        cam_pts: (n, 3) points in the camera frame (x right, y down, z forward) [m].

    Returns:
        (n, 2) image coordinates [px], pixel centres at integers.

    Raises:
        SensorError: a point is on or behind the image plane (Z <= 0).
    """
    P = np.atleast_2d(np.asarray(cam_pts, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3:
        raise SensorError(f"cam_pts must be (n, 3), got shape {P.shape}")
    Z = P[:, 2]
    if np.any(~np.isfinite(Z)) or np.any(Z <= 0.0):
        raise SensorError(f"cannot project points with depth Z <= 0 or non-finite: Z = {Z}")
    uvw = P @ np.asarray(K, dtype=float).T
    return uvw[:, :2] / uvw[:, 2:3]


def marker_pose(
    corners: np.ndarray, side_m: float, K: np.ndarray, dist: np.ndarray | None = None
) -> np.ndarray:
    """Pose of the marker in the camera frame from its four corners (IPPE for squares).

    Args:
        corners: (4, 2) image coordinates [px] in OpenCV's corner order.
        side_m: side of the black square [m].
        K: camera matrix (3, 3) [px].
        dist: distortion coefficients, None for an undistorted image.

    Returns:
        cam_T_marker (4, 4); marker frame as in the module doc.

    Raises:
        SensorError: malformed corners or no solution.
    """
    c = np.asarray(corners, dtype=float)
    if c.shape != (4, 2) or not np.all(np.isfinite(c)):
        raise SensorError(f"corners must be a finite (4, 2) array, got shape {c.shape}")
    obj = marker_object_points(side_m)
    ok, rvec, tvec = cv2.solvePnP(
        obj,
        c.reshape(4, 1, 2),
        np.asarray(K, dtype=float),
        None if dist is None else np.asarray(dist, dtype=float),
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    if not ok or not np.all(np.isfinite(rvec)) or not np.all(np.isfinite(tvec)):
        raise SensorError("solvePnP found no marker pose for these corners")
    return make_T(rotvec_to_R(rvec.ravel()), tvec.ravel())
