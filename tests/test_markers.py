"""Marker texture, detection accuracy on synthetic perspective images, and marker pose."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tendtree.skills.errors import SensorError
from tendtree.skills.markers import (
    MarkerDetection,
    detect_marker,
    marker_object_points,
    marker_pose,
    marker_texture,
    project_points,
)
from tendtree.skills.transforms import exp6, make_T, pose_error, rot_x

MARKER_ID = 7
SIZE_PX = 200
QUIET_PX = 40
SIDE_M = 0.013
WIDTH, HEIGHT = 640, 480
SUPERSAMPLE = 4
# fovy 42 deg, principal point centred in the pixel-centres-at-integers convention
FY = (HEIGHT / 2) / np.tan(np.radians(21.0))
K = np.array([[FY, 0.0, (WIDTH - 1) / 2], [0.0, FY, (HEIGHT - 1) / 2], [0.0, 0.0, 1.0]])


def texture_corners() -> np.ndarray:
    """Outer corners of the black square in texture coordinates (pixel centres at integers)."""
    a, b = QUIET_PX - 0.5, QUIET_PX + SIZE_PX - 0.5
    return np.array([[a, a], [b, a], [b, b], [a, b]])


def texture_to_image(cam_T_marker: np.ndarray) -> np.ndarray:
    """Homography (3, 3) from texture coordinates to image coordinates for a marker pose."""
    c = QUIET_PX + (SIZE_PX - 1) / 2.0
    pitch = SIDE_M / SIZE_PX
    # texture (u, v) -> marker plane (X, Y): x to the right, y up (row 0 is the top edge)
    A = np.array([[pitch, 0.0, -pitch * c], [0.0, -pitch, pitch * c], [0.0, 0.0, 1.0]])
    R, t = cam_T_marker[:3, :3], cam_T_marker[:3, 3]
    return K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A


def render(cam_T_marker: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Box-filtered rendering: warp at 4x resolution, average 4x4 blocks, add grey noise."""
    tex = marker_texture(MARKER_ID, SIZE_PX, QUIET_PX)
    s = SUPERSAMPLE
    # small pixel centre x maps to big pixel coordinate s*x + (s-1)/2
    S = np.array([[s, 0.0, (s - 1) / 2], [0.0, s, (s - 1) / 2], [0.0, 0.0, 1.0]])
    big = cv2.warpPerspective(
        tex,
        S @ texture_to_image(cam_T_marker),
        (WIDTH * s, HEIGHT * s),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(150, 150, 150),
    )
    img = cv2.resize(big, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA).astype(float)
    img += rng.normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def random_marker_pose(rng: np.random.Generator) -> np.ndarray:
    """Marker facing the camera from 0.10-0.18 m, tilted up to ~30 deg, anywhere near the centre."""
    facing = make_T(rot_x(np.pi))  # marker z towards the camera
    tilt = exp6(np.concatenate([np.zeros(3), rng.uniform(-0.5, 0.5, 3) * [1.0, 1.0, 2.0]]))
    z = rng.uniform(0.10, 0.18)
    p = np.array([rng.uniform(-0.2, 0.2) * z, rng.uniform(-0.15, 0.15) * z, z])
    return make_T(p=p) @ facing @ tilt


def test_texture_layout_and_bits() -> None:
    tex = marker_texture(MARKER_ID, SIZE_PX, QUIET_PX)
    side = SIZE_PX + 2 * QUIET_PX
    assert tex.shape == (side, side, 3) and tex.dtype == np.uint8
    assert np.all(tex[:QUIET_PX] == 255) and np.all(tex[:, -QUIET_PX:] == 255)
    module = SIZE_PX // 6
    assert np.all(tex[QUIET_PX : QUIET_PX + module, QUIET_PX : QUIET_PX + SIZE_PX] == 0)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    bits = cv2.aruco.generateImageMarker(d, MARKER_ID, SIZE_PX, borderBits=1)
    inner = tex[QUIET_PX : QUIET_PX + SIZE_PX, QUIET_PX : QUIET_PX + SIZE_PX, 1]
    np.testing.assert_array_equal(inner, bits)
    assert marker_texture(MARKER_ID).shape == (200 + 2 * 33, 200 + 2 * 33, 3)


def test_texture_rejects_bad_ids() -> None:
    with pytest.raises(SensorError, match="not in 4X4_50"):
        marker_texture(50)
    with pytest.raises(SensorError, match="integer"):
        marker_texture(True)  # type: ignore[arg-type]


def test_detection_on_the_flat_texture_follows_opencv_order() -> None:
    tex = marker_texture(MARKER_ID, SIZE_PX, QUIET_PX)
    det = detect_marker(tex, MARKER_ID)
    assert isinstance(det, MarkerDetection)
    # top-left, top-right, bottom-right, bottom-left of the printed marker
    np.testing.assert_allclose(det.corners, texture_corners(), atol=0.25)
    assert det.side_px == pytest.approx(SIZE_PX, abs=0.5)
    # a mirrored texture must not be taken for this marker (textures must not be flipped)
    assert detect_marker(np.ascontiguousarray(tex[::-1]), MARKER_ID) is None


def test_detected_corners_within_half_a_pixel_of_the_warped_truth() -> None:
    rng = np.random.default_rng(20210927)
    errors = []
    for _ in range(8):
        cam_T_marker = random_marker_pose(rng)
        img = render(cam_T_marker, rng, noise=3.0)
        det = detect_marker(img, MARKER_ID)
        assert det is not None
        H = texture_to_image(cam_T_marker)
        truth = cv2.perspectiveTransform(texture_corners().reshape(1, 4, 2), H).reshape(4, 2)
        # the homography and the pinhole projection of the object points agree
        obj = marker_object_points(SIDE_M)
        proj = project_points(K, (cam_T_marker[:3, :3] @ obj.T).T + cam_T_marker[:3, 3])
        np.testing.assert_allclose(proj, truth, atol=1e-9)
        assert det.side_px > 40.0
        errors.append(np.linalg.norm(det.corners - truth, axis=1))
    err = np.concatenate(errors)
    assert float(err.max()) < 0.5, f"corner errors {np.round(err, 3)}"


def test_marker_pose_from_exact_and_detected_corners() -> None:
    rng = np.random.default_rng(7)
    obj = marker_object_points(SIDE_M)
    for _ in range(5):
        cam_T_marker = random_marker_pose(rng)
        exact = project_points(K, (cam_T_marker[:3, :3] @ obj.T).T + cam_T_marker[:3, 3])
        dp, ang = pose_error(marker_pose(exact, SIDE_M, K), cam_T_marker)
        assert dp < 1e-9 and ang < 1e-7
        det = detect_marker(render(cam_T_marker, rng, noise=3.0), MARKER_ID)
        assert det is not None
        est = marker_pose(det.corners, SIDE_M, K)
        dp, ang = pose_error(est, cam_T_marker)
        assert dp < 2e-3, f"position error {dp * 1e3:.2f} mm"
        assert abs(est[2, 3] - cam_T_marker[2, 3]) < 1.5e-3
        # the marker z axis points back at the camera
        assert est[2, 2] < 0.0


def test_object_points_frame() -> None:
    obj = marker_object_points(0.02)
    np.testing.assert_allclose(obj[0], [-0.01, 0.01, 0.0])
    np.testing.assert_allclose(obj[2], [0.01, -0.01, 0.0])
    # counter-clockwise seen from +z is the reverse of OpenCV's order: signed area < 0
    x, y = obj[:, 0], obj[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(-(0.02**2))
    # seen by a camera in front of the marker, the first corner is top-left in the image
    cam_T_marker = make_T(rot_x(np.pi), np.array([0.0, 0.0, 0.2]))
    uv = project_points(K, (cam_T_marker[:3, :3] @ obj.T).T + cam_T_marker[:3, 3])
    assert uv[0, 0] < uv[1, 0] and uv[0, 1] < uv[3, 1]
    with pytest.raises(SensorError):
        marker_object_points(0.0)


def test_project_points_golden_and_behind_camera() -> None:
    Kg = np.array([[500.0, 0.0, 319.5], [0.0, 400.0, 239.5], [0.0, 0.0, 1.0]])
    uv = project_points(Kg, np.array([[0.1, -0.05, 1.0], [0.0, 0.0, 2.0]]))
    np.testing.assert_allclose(uv, [[369.5, 219.5], [319.5, 239.5]], atol=1e-12)
    with pytest.raises(SensorError, match="Z <= 0"):
        project_points(Kg, np.array([[0.0, 0.0, -1.0]]))


def test_absent_marker_gives_none() -> None:
    rng = np.random.default_rng(3)
    blank = np.clip(200 + rng.normal(0, 3, (HEIGHT, WIDTH, 3)), 0, 255).astype(np.uint8)
    assert detect_marker(blank, MARKER_ID) is None
    other = np.full((400, 400, 3), 255, np.uint8)
    tex = marker_texture(3, SIZE_PX, QUIET_PX)
    other[50 : 50 + tex.shape[0], 50 : 50 + tex.shape[1]] = tex
    assert detect_marker(other, 3) is not None
    assert detect_marker(other, MARKER_ID) is None


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((48, 64, 3), np.float32), "uint8"),
        (np.zeros((48, 64), np.uint8), r"\(H, W, 3\)"),
        (np.zeros((48, 64, 4), np.uint8), r"\(H, W, 3\)"),
        (np.zeros((0, 64, 3), np.uint8), "empty"),
        ([[0, 0, 0]], "numpy array"),
    ],
)
def test_malformed_images_raise(image: object, message: str) -> None:
    with pytest.raises(SensorError, match=message):
        detect_marker(image, MARKER_ID)  # type: ignore[arg-type]


def test_marker_pose_rejects_bad_corners() -> None:
    with pytest.raises(SensorError, match=r"\(4, 2\)"):
        marker_pose(np.zeros((3, 2)), SIDE_M, K)
    with pytest.raises(SensorError, match=r"\(4, 2\)"):
        marker_pose(np.full((4, 2), np.nan), SIDE_M, K)
