"""Eye-in-hand camera calibration: the calibration file, and hand-eye calibration with a marker.

The file (TOML) holds the pinhole intrinsics, distortion and ``tcp_T_cam``::

    source = "0"                 # the VideoCapture source it belongs to
    method = "tsai, 14 poses"
    [intrinsics]
    width = 640 ...
    [distortion]
    coefficients = [k1, k2, p1, p2, k3]
    [hand_eye]
    tcp_T_cam = [[...], [...], [...], [0, 0, 0, 1]]

Hand-eye: the robot visits a set of safe poses around a viewing pose; at each it detects a fixed
marker of known size (``cv2.solvePnP`` with the intrinsics gives ``cam_T_marker``) and records
``base_T_tcp``; ``cv2.calibrateHandEye`` (Tsai) solves ``tcp_T_cam`` from the pairs.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.markers import detect_marker, marker_pose
from tendtree.skills.robot import CameraIntrinsics, Robot
from tendtree.skills.transforms import is_rigid, make_T, rot_x, rot_y, rot_z

# --- the calibration file ------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraCalibration:
    """Intrinsics, distortion and hand-eye transform of the eye-in-hand camera.

    Attributes:
        intrinsics: pinhole intrinsics [px].
        tcp_T_cam: camera frame (OpenCV axes) in the TCP frame (4, 4) [m].
        distortion: OpenCV distortion coefficients (k1, k2, p1, p2, k3).
        source: the VideoCapture source this calibration belongs to.
        method: how it was obtained (for the record).
    """

    intrinsics: CameraIntrinsics
    tcp_T_cam: np.ndarray
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    source: str = ""
    method: str = ""

    def __post_init__(self) -> None:
        if not is_rigid(np.asarray(self.tcp_T_cam, float), tol=1e-5):
            raise ConfigError("hand_eye.tcp_T_cam must be a rigid 4x4 transform")
        k = self.intrinsics
        if k.width <= 0 or k.height <= 0 or k.fx <= 0 or k.fy <= 0:
            raise ConfigError(f"intrinsics must have positive size and focal lengths, got {k}")

    def to_toml(self) -> str:
        k = self.intrinsics
        rows = ",\n  ".join(
            "[" + ", ".join(repr(float(v)) for v in r) + "]" for r in self.tcp_T_cam
        )
        esc = lambda s: s.replace("\\", "\\\\").replace('"', '\\"')  # noqa: E731
        return (
            f'source = "{esc(self.source)}"\nmethod = "{esc(self.method)}"\n\n'
            f"[intrinsics]  # pixels\nwidth = {int(k.width)}\nheight = {int(k.height)}\n"
            f"fx = {float(k.fx)!r}\nfy = {float(k.fy)!r}\n"
            f"cx = {float(k.cx)!r}\ncy = {float(k.cy)!r}\n\n"
            f"[distortion]  # OpenCV k1, k2, p1, p2, k3\n"
            f"coefficients = [{', '.join(repr(float(v)) for v in self.distortion)}]\n\n"
            f"[hand_eye]  # camera frame (x right, y down, z forward) in the TCP frame [m]\n"
            f"tcp_T_cam = [\n  {rows}\n]\n"
        )

    def save(self, path: str | Path) -> Path:
        """Write atomically (temp file, then rename)."""
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(self.to_toml())
        os.replace(tmp, p)
        return p

    @classmethod
    def load(cls, path: str | Path) -> CameraCalibration:
        """Read and validate a calibration file; errors name the bad key."""
        p = Path(path)
        try:
            data = tomllib.loads(p.read_text())
        except OSError as e:
            raise ConfigError(f"cannot read calibration {p}: {e.strerror}") from e
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{p} is not valid TOML: {e}") from e
        try:
            k = data["intrinsics"]
            intr = CameraIntrinsics(
                int(k["width"]),
                int(k["height"]),
                float(k["fx"]),
                float(k["fy"]),
                float(k["cx"]),
                float(k["cy"]),
            )
            T = np.array(data["hand_eye"]["tcp_T_cam"], dtype=float)
            dist = tuple(
                float(v) for v in data.get("distortion", {}).get("coefficients", [0.0] * 5)
            )
        except KeyError as e:
            raise ConfigError(
                f"{p}: missing key {e.args[0]!r} (need [intrinsics] width, height, fx, fy, "
                "cx, cy and [hand_eye] tcp_T_cam)"
            ) from e
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{p}: malformed value: {e}") from e
        if T.shape != (4, 4):
            raise ConfigError(f"{p}: hand_eye.tcp_T_cam must be 4x4, got shape {T.shape}")
        return cls(intr, T, dist, str(data.get("source", "")), str(data.get("method", "")))


# --- marker observation ------------------------------------------------------------------------


def detect_marker_pose(
    image_rgb: np.ndarray,
    intrinsics: CameraIntrinsics,
    marker_id: int,
    marker_size: float,
    distortion: Sequence[float] = (0.0,) * 5,
) -> np.ndarray | None:
    """cam_T_marker (4, 4) of one ArUco marker (4X4_50), or None when it is not seen.

    Args:
        image_rgb: (H, W, 3) uint8 image.
        intrinsics: camera intrinsics [px].
        marker_id: ArUco id to look for.
        marker_size: side of the marker's black square [m].
        distortion: OpenCV distortion coefficients.
    """
    det = detect_marker(image_rgb, marker_id)
    if det is None:
        return None
    return marker_pose(det.corners, marker_size, intrinsics.K, np.asarray(distortion, float))


# --- hand-eye ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HandEyeResult:
    """Outcome of a hand-eye calibration.

    Attributes:
        tcp_T_cam: solved camera pose in the TCP frame (4, 4).
        poses_used: number of views in which the marker was found.
        residual_mm / residual_deg: spread of the implied base_T_marker over the views
            (RMS translation [mm], RMS rotation [deg]); small values mean a consistent solution.
    """

    tcp_T_cam: np.ndarray
    poses_used: int
    residual_mm: float
    residual_deg: float
    base_T_marker: np.ndarray = field(repr=False, default_factory=lambda: np.eye(4))


def viewing_poses(
    base_T_view: np.ndarray,
    n: int = 16,
    tilt_deg: float = 12.0,
    shift: float = 0.02,
    turn_deg: float = 30.0,
    seed: int = 0,
) -> list[np.ndarray]:
    """Well-spread TCP poses around a viewing pose: tilts about x and y, turns about the viewing
    axis and small shifts, all keeping the marker in view (rotations about the TCP origin).

    Args:
        base_T_view: base_T_tcp from which the marker is seen (4, 4).
        n: number of poses.
        tilt_deg: largest tilt about the TCP's x/y axes [deg].
        shift: largest translation per axis [m].
        turn_deg: largest turn about the TCP's z axis [deg].
        seed: random seed of the spread.
    """
    rng = np.random.default_rng(seed)
    poses = []
    # alternate opposite sides of the circle: Tsai solves from consecutive motions, which should
    # rotate a lot (small relative rotations make the rotation axes, and so tcp_T_cam, noisy)
    order = [k // 2 + (n // 2) * (k % 2) for k in range(n)]
    for k in order:
        a = 2 * math.pi * k / n
        tx = math.radians(tilt_deg) * math.cos(a) * rng.uniform(0.6, 1.0)
        ty = math.radians(tilt_deg) * math.sin(a) * rng.uniform(0.6, 1.0)
        tz = math.radians(rng.uniform(-turn_deg, turn_deg))
        R = rot_z(tz) @ rot_y(ty) @ rot_x(tx)
        d = rng.uniform(-shift, shift, 3)
        poses.append(base_T_view @ make_T(R, d))
    return poses


def solve_hand_eye(
    base_T_tcp: Sequence[np.ndarray],
    cam_T_marker: Sequence[np.ndarray],
    method: int = cv2.CALIB_HAND_EYE_TSAI,
) -> HandEyeResult:
    """tcp_T_cam from pairs (base_T_tcp, cam_T_marker) of a marker fixed in the base frame.

    Raises:
        SensorError: fewer than 3 pairs.
    """
    if len(base_T_tcp) < 3 or len(base_T_tcp) != len(cam_T_marker):
        raise SensorError(
            f"hand-eye needs at least 3 views with the marker, got {len(cam_T_marker)}"
        )
    R_g2b = [T[:3, :3] for T in base_T_tcp]
    t_g2b = [T[:3, 3] for T in base_T_tcp]
    R_t2c = [T[:3, :3] for T in cam_T_marker]
    t_t2c = [T[:3, 3] for T in cam_T_marker]
    R, t = cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, method=method)
    X = make_T(R, t.ravel())
    marks = [bT @ X @ cT for bT, cT in zip(base_T_tcp, cam_T_marker, strict=True)]
    mean_p = np.mean([M[:3, 3] for M in marks], axis=0)
    U, _, Vt = np.linalg.svd(sum(M[:3, :3] for M in marks))
    R_mean = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    res_p = math.sqrt(float(np.mean([np.sum((M[:3, 3] - mean_p) ** 2) for M in marks])))
    angs = [
        float(np.arccos(np.clip((np.trace(R_mean.T @ M[:3, :3]) - 1) / 2, -1, 1))) for M in marks
    ]
    res_r = math.degrees(math.sqrt(float(np.mean(np.square(angs)))))
    return HandEyeResult(X, len(marks), res_p * 1e3, res_r, make_T(R_mean, mean_p))


def _move_to(robot: Robot, base_T_tcp: np.ndarray, max_time: float, tol: float = 2e-4) -> None:
    """Servo to a pose along a straight joint-space path at a safe speed, then settle."""
    kin = robot.kinematics
    q0 = robot.joint_positions()
    q1 = kin.ik(base_T_tcp, q0)
    dt = robot.period
    n = max(1, int(float(np.max(np.abs(q1 - q0))) / (0.3 * dt)))  # 0.3 rad/s
    for i in range(1, n + 1):
        robot.servo_joints(q0 + (q1 - q0) * i / n)
        robot.sync()
    t_end = robot.time + max_time
    while robot.time < t_end:
        robot.servo_joints(q1)
        robot.sync()
        if (
            float(np.max(np.abs(robot.joint_positions() - q1))) < tol
            and float(np.max(np.abs(robot.joint_velocities()))) < 1e-3
        ):
            break


def calibrate_hand_eye(
    robot: Robot,
    poses: Sequence[np.ndarray],
    marker_id: int,
    marker_size: float,
    *,
    settle_s: float = 0.25,
    frames_per_pose: int = 3,
    frame_interval_s: float = 0.04,
    distortion: Sequence[float] = (0.0,) * 5,
) -> HandEyeResult:
    """Visit ``poses``, observe the fixed marker at each and solve tcp_T_cam (Tsai).

    The robot must be free to move between the poses (they are visited in order by joint
    interpolation at 0.3 rad/s). At each pose, after ``settle_s`` of rest [s], the marker's
    corners are averaged over ``frames_per_pose`` images ``frame_interval_s`` apart [s] (pixel
    noise), then ``solvePnP`` (IPPE) gives cam_T_marker.

    Raises:
        SensorError: the marker was found in fewer than 3 poses.
    """
    K = robot.camera_intrinsics()
    tcps: list[np.ndarray] = []
    obs: list[np.ndarray] = []
    for T in poses:
        _move_to(robot, T, max_time=2.0)
        _hold(robot, settle_s)
        corners = []
        for k in range(frames_per_pose):
            if k:
                _hold(robot, frame_interval_s)
            det = detect_marker(robot.camera_image(), marker_id)
            if det is not None:
                corners.append(det.corners)
        if len(corners) == frames_per_pose:
            tcps.append(robot.tcp_pose())
            obs.append(
                marker_pose(
                    np.mean(corners, axis=0), marker_size, K.K, np.asarray(distortion, float)
                )
            )
    robot.stop()
    return solve_hand_eye(tcps, obs)


def _hold(robot: Robot, duration: float) -> None:
    """Servo at the current joints for ``duration`` [s] of robot time."""
    q = robot.joint_positions()
    t_end = robot.time + duration
    while robot.time < t_end:
        robot.servo_joints(q)
        robot.sync()


def calibrate_camera(
    cfg: Any,
    calib: CameraCalibration,
    *,
    marker_id: int = 7,
    marker_size_m: float = 0.013,
    poses: int = 16,
    tilt_deg: float = 12.0,
    shift_m: float = 0.02,
) -> tuple[CameraCalibration, HandEyeResult]:
    """Hand-eye calibration on a UR robot: visit ``poses`` safe viewing poses of the marker
    around the current TCP pose (within ``tilt_deg`` and ``shift_m``), solve the transform (Tsai)
    and come back.

    The robot must hold the TCP at a pose from which the marker is seen (move it there on the
    pendant first).

    Args:
        cfg: the backend configuration (:class:`tendtree.skills.ur.config.URConfig`).
        calib: the calibration whose intrinsics and distortion to use.
        marker_id: the ArUco marker's id.
        marker_size_m: the marker's side [m].
        poses: viewing poses to visit.
        tilt_deg: largest tilt from the start pose [deg].
        shift_m: largest shift from the start pose [m].

    Returns:
        The new calibration (``calib``'s intrinsics, the solved ``tcp_T_cam``) and the solver's
        result.
    """
    from tendtree.skills.ur.robot import URRobot

    with URRobot(cfg, calibration=calib) as robot:
        start = robot.tcp_pose()
        visits = viewing_poses(start, poses, tilt_deg, shift_m)
        res = calibrate_hand_eye(
            robot, visits, marker_id, marker_size_m, distortion=calib.distortion
        )
        _move_to(robot, start, max_time=3.0)
        robot.stop()
    out = CameraCalibration(
        calib.intrinsics,
        res.tcp_T_cam,
        calib.distortion,
        cfg.camera.source,
        f"tsai, {res.poses_used} poses, residual {res.residual_mm:.2f} mm / "
        f"{res.residual_deg:.3f} deg",
    )
    return out, res
