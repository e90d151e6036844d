"""The taught-skill artefact: what teaching produces and tending reads back.

A skill is a directory::

    skill.json       schema and version, poses (DGP, DVSP, relative pose, DFP, hand-eye) as
                     nested 4x4 lists, camera intrinsics, marker, reference features of RF1 and
                     RF2, metadata, robot-clock time stamps
    trajectory.npz   t (N,) [s], q (N, 6) [rad], base_T_tcp (N, 4, 4); plain arrays, no pickle
    rf1.png          reference photo at the DVSP (RGB)
    rf2.png          reference photo at the end of servoing (RGB)

:func:`save` writes all four into a temporary directory beside the target and renames it into
place, so a reader finds the old complete artefact or the new complete one, never a partial one.
:func:`load` checks everything and raises :class:`ArtefactError` naming the file and the field.
Frames follow :mod:`tendtree.skills.reference_pose`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tendtree.skills import atomic_dir, ur5e
from tendtree.skills.errors import ArtefactError
from tendtree.skills.robot import CameraIntrinsics
from tendtree.skills.transforms import inv_T, is_rigid, pose_error

#: Identifies the file format in ``skill.json``.
SCHEMA_NAME = "tendtree.taught_skill"
#: Version of the layout written by :func:`save`; :func:`load` reads only this version.
SCHEMA_VERSION = 1
SKILL_JSON = "skill.json"
TRAJECTORY_NPZ = "trajectory.npz"
RF1_PNG = "rf1.png"
RF2_PNG = "rf2.png"
#: Keys every ``metadata`` dict must have.
REQUIRED_METADATA = ("robot", "tool", "cell", "teaching_method")
#: Pose names in ``skill.json`` ``poses``, in the order of the dataclass fields.
POSE_FIELDS = ("base_T_dgp", "base_T_dvsp", "cam_T_obj", "base_T_dfp", "tcp_T_cam")
_RIGID_TOL = 1e-6

# --- physical bounds (a file that breaks them is refused before anything is allocated) ---------
#: Farthest a TCP pose can be from the base axis origin: the UR5e's 0.85 m reach plus a tool [m].
MAX_REACH_M = 1.3
#: Longest hand-eye and camera-to-object translations [m].
MAX_TCP_T_CAM_M = 0.5
MAX_CAM_T_OBJ_M = 2.0
#: Image size [px] and focal length [px] a camera of this cell can have.
IMAGE_SIZE_PX = (16, 8192)
FOCAL_PX = (1.0, 1.0e5)
#: Side of the marker's black square [m].
MARKER_SIDE_M = (0.002, 0.5)
#: A demonstration: at most 10 minutes, sampled at most at 2 kHz (the robot records 500 Hz).
MAX_DURATION_S = 600.0
MIN_SAMPLE_STEP_S = 0.5e-3
MAX_SAMPLES = 300_000
#: Robot-clock time stamps lie in [0, this] [s] (about four months of uptime).
MAX_TIME_S = 1.0e7
MAX_TIMESTAMPS = 100
#: The TCP offset implied by q and base_T_tcp must be one rigid tool: the samples may differ by
#: calibration (a real UR's kinematics are not the nominal DH table), not by more [m, deg].
FK_CONSISTENCY = (0.005, 2.0)
#: Files larger than this are refused unread [bytes].
MAX_FILE_BYTES = {
    "skill.json": 16 * 2**20,
    "trajectory.npz": 256 * 2**20,
    "rf1.png": 64 * 2**20,
    "rf2.png": 64 * 2**20,
}


# --- validation helpers ------------------------------------------------------------------------
def _pose(name: str, value: Any) -> np.ndarray:
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArtefactError(f"{name} must be a 4x4 array of numbers, got {value!r}") from None
    if T.shape != (4, 4):
        raise ArtefactError(f"{name} must be 4x4, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ArtefactError(f"{name} contains NaN or inf")
    if not is_rigid(T, _RIGID_TOL):
        raise ArtefactError(
            f"{name} is not a rigid transform (rotation not orthonormal or last "
            f"row not [0, 0, 0, 1])"
        )
    return T


def _within(name: str, T: np.ndarray, max_m: float, what: str) -> np.ndarray:
    p = T[:3, 3]
    d = float(np.abs(p).max())  # a coordinate first: the norm of 1e300 overflows
    if d <= max_m:
        d = float(np.linalg.norm(p))
    if d > max_m:
        raise ArtefactError(f"{name} is {d:.4g} m from {what}, more than {max_m} m")
    return T


def _array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Float copy of ``value`` with the given shape (None: any length), all finite."""
    try:
        a = np.asarray(value)
    except ValueError:
        raise ArtefactError(f"{name} must be a regular array of numbers") from None
    if a.dtype.kind not in "fiu":
        raise ArtefactError(f"{name} must hold numbers, got dtype {a.dtype}")
    a = np.array(a, dtype=float)
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    if a.ndim != len(shape) or any(
        s is not None and s != d for s, d in zip(shape, a.shape, strict=False)
    ):
        raise ArtefactError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ArtefactError(f"{name} contains NaN or inf")
    return a


def _intrinsics(name: str, K: Any) -> CameraIntrinsics:
    if not isinstance(K, CameraIntrinsics):
        raise ArtefactError(f"{name} must be a CameraIntrinsics, got {type(K).__name__}")
    for key in ("width", "height"):
        v = getattr(K, key)
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise ArtefactError(f"{name}.{key} must be a positive integer [px], got {v!r}")
    for key in ("fx", "fy", "cx", "cy"):
        v = getattr(K, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ArtefactError(f"{name}.{key} must be a finite number [px], got {v!r}")
    if K.fx <= 0 or K.fy <= 0:
        raise ArtefactError(f"{name}: focal lengths must be > 0 [px], got fx={K.fx}, fy={K.fy}")
    lo, hi = IMAGE_SIZE_PX
    for key in ("width", "height"):
        if not lo <= getattr(K, key) <= hi:
            raise ArtefactError(f"{name}.{key} = {getattr(K, key)} is outside [{lo}, {hi}] px")
    lo_f, hi_f = FOCAL_PX
    for key in ("fx", "fy"):
        if not lo_f <= getattr(K, key) <= hi_f:
            raise ArtefactError(
                f"{name}.{key} = {getattr(K, key)!r} is outside [{lo_f:g}, {hi_f:g}] px"
            )
    for key, size in (("cx", K.width), ("cy", K.height)):
        if not -size <= getattr(K, key) <= 2 * size:
            raise ArtefactError(
                f"{name}.{key} = {getattr(K, key)!r} is far outside the {size} px image"
            )
    return K


def _image(name: str, img: Any, K: CameraIntrinsics) -> np.ndarray:
    if (
        not isinstance(img, np.ndarray)
        or img.dtype != np.uint8
        or img.ndim != 3
        or img.shape[2] != 3
    ):
        desc = f"{img.dtype} {img.shape}" if isinstance(img, np.ndarray) else type(img).__name__
        raise ArtefactError(f"{name} must be an (H, W, 3) uint8 RGB image, got {desc}")
    if img.shape[:2] != (K.height, K.width):
        raise ArtefactError(
            f"{name} is {img.shape[1]}x{img.shape[0]} px but the intrinsics are "
            f"{K.width}x{K.height} px"
        )
    return img


def _rigid_stack(T: np.ndarray) -> np.ndarray:
    """Which of the (N, 4, 4) transforms are rigid (N,) — :func:`is_rigid`, vectorised."""
    R = T[:, :3, :3]
    ortho = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2)) < 1e-6
    det = np.abs(np.linalg.det(R) - 1.0) < 1e-6
    row = np.abs(T[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1) < _RIGID_TOL
    return ortho & det & row


def _check_fk_consistency(q: np.ndarray, base_T_tcp: np.ndarray, samples: int = 256) -> None:
    """The joints and the TCP poses must describe one arm with one rigid tool: the TCP offset
    ``flange_T_tcp = FK(q)^-1 · base_T_tcp`` (nominal DH) may vary by calibration only."""
    idx = np.unique(np.linspace(0, len(q) - 1, min(samples, len(q))).astype(int))
    offsets = [inv_T(ur5e.dh_fk(q[k])) @ base_T_tcp[k] for k in idx]
    ref = offsets[0]
    tol_m, tol_deg = FK_CONSISTENCY
    for k, off in zip(idx, offsets, strict=True):
        dp, da_rad = pose_error(ref, off)
        da = math.degrees(da_rad)
        if dp > tol_m or da > tol_deg:
            raise ArtefactError(
                f"trajectory.q[{k}] contradicts trajectory.base_T_tcp[{k}]: the tool offset "
                f"they imply differs from sample {idx[0]}'s by {dp * 1e3:.1f} mm / {da:.1f} deg "
                f"(at most {tol_m * 1e3:g} mm / {tol_deg:g} deg)"
            )
    if float(np.linalg.norm(ref[:3, 3])) > MAX_TCP_T_CAM_M:
        raise ArtefactError(
            f"trajectory: the tool offset implied by q and base_T_tcp is "
            f"{np.linalg.norm(ref[:3, 3]):.3g} m long, more than {MAX_TCP_T_CAM_M} m"
        )


# --- the artefact ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Trajectory:
    """Joint trajectory recorded while servoing from the DVSP to the DFP.

    Attributes:
        t: robot clock (N,) [s], strictly increasing.
        q: joint positions (N, 6) [rad].
        base_T_tcp: TCP poses (N, 4, 4), rigid.
    """

    t: np.ndarray
    q: np.ndarray
    base_T_tcp: np.ndarray

    def __post_init__(self) -> None:
        t = _array("trajectory.t", self.t, (None,))
        n = t.shape[0]
        if n < 1:
            raise ArtefactError("trajectory is empty (t has no samples)")
        q = _array("trajectory.q", self.q, (n, 6))
        T = _array("trajectory.base_T_tcp", self.base_T_tcp, (n, 4, 4))
        if n > MAX_SAMPLES:
            raise ArtefactError(f"trajectory has {n} samples, more than {MAX_SAMPLES}")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise ArtefactError(
                f"trajectory.t is not strictly increasing: t[{k}] = {t[k]!r}, "
                f"t[{k + 1}] = {t[k + 1]!r}"
            )
        if not 0.0 <= t[0] <= MAX_TIME_S:
            raise ArtefactError(f"trajectory.t[0] = {t[0]!r} is outside [0, {MAX_TIME_S:g}] s")
        if t[-1] - t[0] > MAX_DURATION_S:
            raise ArtefactError(
                f"trajectory spans {t[-1] - t[0]:.4g} s, more than {MAX_DURATION_S:g} s"
            )
        if n > 1 and float(steps.min()) < MIN_SAMPLE_STEP_S:
            k = int(np.argmin(steps))
            raise ArtefactError(
                f"trajectory.t[{k + 1}] - t[{k}] = {steps[k]:.3g} s is shorter than "
                f"{MIN_SAMPLE_STEP_S:g} s (sampling above {1 / MIN_SAMPLE_STEP_S:g} Hz)"
            )
        bad = ~_rigid_stack(T)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ArtefactError(f"trajectory.base_T_tcp[{k}] is not a rigid transform")
        far = np.linalg.norm(T[:, :3, 3], axis=1) > MAX_REACH_M
        if far.any():
            k = int(np.flatnonzero(far)[0])
            raise ArtefactError(
                f"trajectory.base_T_tcp[{k}] is {np.linalg.norm(T[k, :3, 3]):.4g} m from the "
                f"robot base, beyond its reach ({MAX_REACH_M} m with the tool)"
            )
        out = (q < ur5e.Q_MIN) | (q > ur5e.Q_MAX)
        if out.any():
            k, j = (int(x[0]) for x in np.nonzero(out))
            raise ArtefactError(
                f"trajectory.q[{k}][{j}] = {float(q[k, j])!r} rad is outside the joint's range "
                f"[{ur5e.Q_MIN[j]:.4g}, {ur5e.Q_MAX[j]:.4g}]"
            )
        _check_fk_consistency(q, T)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "base_T_tcp", T)

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True, eq=False)
class TaughtSkill:
    """Everything teaching found out about one task.

    Attributes:
        base_T_dgp: TCP pose at the desired grasping pose (4, 4).
        base_T_dvsp: TCP pose at the desired visual-servoing pose, where RF1 was taken (4, 4).
        cam_T_obj: relative pose of eq. (2), the grasp frame seen from the camera (4, 4).
        base_T_dfp: desired final pose of eq. (3), TCP pose at the final place (4, 4).
        tcp_T_cam: hand-eye transform used (4, 4).
        intrinsics: camera intrinsics used [px] (pixel centres at integer coordinates).
        marker_id: ArUco id (4X4_50) of the marker that gave the features.
        marker_side_m: side of the marker's black square [m].
        rf1_corners: features in RF1 (n, 2) [px], the IBVS reference.
        rf2_corners: the same features in RF2 (n, 2) [px].
        trajectory: the recorded trajectory.
        metadata: JSON-native values (tuples come back as lists) with at least
            :data:`REQUIRED_METADATA`: robot, tool, cell (a summary), teaching_method.
        timestamps: robot-clock times of teaching events [s], e.g. ``dgp``, ``dvsp``, ``rf1``,
            ``servo_start``, ``rf2``.
    """

    base_T_dgp: np.ndarray
    base_T_dvsp: np.ndarray
    cam_T_obj: np.ndarray
    base_T_dfp: np.ndarray
    tcp_T_cam: np.ndarray
    intrinsics: CameraIntrinsics
    marker_id: int
    marker_side_m: float
    rf1_corners: np.ndarray
    rf2_corners: np.ndarray
    trajectory: Trajectory
    metadata: dict[str, Any]
    timestamps: dict[str, float]

    def __post_init__(self) -> None:
        for name in POSE_FIELDS:
            object.__setattr__(self, name, _pose(name, getattr(self, name)))
        for name in ("base_T_dgp", "base_T_dvsp", "base_T_dfp"):
            _within(name, getattr(self, name), MAX_REACH_M, "the robot base, beyond its reach")
        _within("tcp_T_cam", self.tcp_T_cam, MAX_TCP_T_CAM_M, "the TCP")
        _within("cam_T_obj", self.cam_T_obj, MAX_CAM_T_OBJ_M, "the camera")
        K = _intrinsics("intrinsics", self.intrinsics)
        mid = self.marker_id
        if isinstance(mid, bool) or not isinstance(mid, (int, np.integer)) or not 0 <= mid < 50:
            raise ArtefactError(f"marker_id must be an integer in 0..49 (4X4_50), got {mid!r}")
        object.__setattr__(self, "marker_id", int(mid))
        side = self.marker_side_m
        if (
            isinstance(side, bool)
            or not isinstance(side, (int, float))
            or not (math.isfinite(side) and side > 0)
        ):
            raise ArtefactError(f"marker_side_m must be a positive length [m], got {side!r}")
        lo, hi = MARKER_SIDE_M
        if not lo <= side <= hi:
            raise ArtefactError(f"marker_side_m = {side!r} is outside [{lo}, {hi}] m")
        object.__setattr__(self, "marker_side_m", float(side))
        rf1 = _array("rf1_corners", self.rf1_corners, (None, 2))
        rf2 = _array("rf2_corners", self.rf2_corners, (rf1.shape[0], 2))
        if not 1 <= rf1.shape[0] <= 64:
            raise ArtefactError(f"rf1_corners holds {rf1.shape[0]} features (1 to 64 expected)")
        for name, pts in (("rf1_corners", rf1), ("rf2_corners", rf2)):
            inside = (
                (pts[:, 0] >= -1.0)
                & (pts[:, 0] <= K.width)
                & (pts[:, 1] >= -1.0)
                & (pts[:, 1] <= K.height)
            )
            if not inside.all():
                i = int(np.flatnonzero(~inside)[0])
                raise ArtefactError(
                    f"{name}[{i}] = {pts[i].tolist()} px lies outside the "
                    f"{K.width}x{K.height} image"
                )
        object.__setattr__(self, "rf1_corners", rf1)
        object.__setattr__(self, "rf2_corners", rf2)
        if not isinstance(self.trajectory, Trajectory):
            raise ArtefactError(
                f"trajectory must be a Trajectory, got {type(self.trajectory).__name__}"
            )
        if not isinstance(self.metadata, dict):
            raise ArtefactError(f"metadata must be a dict, got {type(self.metadata).__name__}")
        missing = [k for k in REQUIRED_METADATA if k not in self.metadata]
        if missing:
            raise ArtefactError(
                f"metadata lacks {', '.join(missing)} (required: {', '.join(REQUIRED_METADATA)})"
            )
        if not isinstance(self.timestamps, dict):
            raise ArtefactError(f"timestamps must be a dict, got {type(self.timestamps).__name__}")
        if len(self.timestamps) > MAX_TIMESTAMPS:
            raise ArtefactError(
                f"timestamps holds {len(self.timestamps)} entries, more than {MAX_TIMESTAMPS}"
            )
        stamps: dict[str, float] = {}
        for k, v in self.timestamps.items():
            if not isinstance(k, str):
                raise ArtefactError(f"timestamps keys must be strings, got {k!r}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ArtefactError(f"timestamps.{k} must be a finite time [s], got {v!r}")
            if not 0.0 <= v <= MAX_TIME_S:
                raise ArtefactError(f"timestamps.{k} = {v!r} is outside [0, {MAX_TIME_S:g}] s")
            stamps[k] = float(v)
        object.__setattr__(self, "timestamps", stamps)


# --- JSON --------------------------------------------------------------------------------------
def _to_json(skill: TaughtSkill) -> dict[str, Any]:
    return {
        "schema": SCHEMA_NAME,
        "schema_version": SCHEMA_VERSION,
        "poses": {name: getattr(skill, name).tolist() for name in POSE_FIELDS},
        "camera": skill.intrinsics.to_dict(),
        "marker": {"id": skill.marker_id, "side_m": skill.marker_side_m},
        "reference_features": {
            "rf1": skill.rf1_corners.tolist(),
            "rf2": skill.rf2_corners.tolist(),
        },
        "metadata": skill.metadata,
        "timestamps": skill.timestamps,
        "files": {"trajectory": TRAJECTORY_NPZ, "rf1": RF1_PNG, "rf2": RF2_PNG},
    }


def _get(d: Any, dotted: str) -> Any:
    """Value at ``a.b.c`` in nested dicts, or ArtefactError naming the first missing key."""
    cur = d
    done: list[str] = []
    for key in dotted.split("."):
        if not isinstance(cur, dict):
            where = ".".join(done) or "the top level"
            raise ArtefactError(
                f"{SKILL_JSON}: {where} must be an object, got {type(cur).__name__}"
            )
        if key not in cur:
            raise ArtefactError(f"{SKILL_JSON}: missing key '{'.'.join([*done, key])}'")
        cur = cur[key]
        done.append(key)
    return cur


def _from_json(doc: Any, trajectory: Trajectory) -> TaughtSkill:
    if not isinstance(doc, dict):
        raise ArtefactError(f"{SKILL_JSON}: top level must be an object, got {type(doc).__name__}")
    if doc.get("schema") != SCHEMA_NAME:
        raise ArtefactError(
            f"{SKILL_JSON}: schema is {doc.get('schema')!r}, expected {SCHEMA_NAME!r}"
            " (not a taught-skill artefact)"
        )
    if "schema_version" not in doc:
        raise ArtefactError(f"{SKILL_JSON}: missing key 'schema_version'")
    version = doc["schema_version"]
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise ArtefactError(
            f"{SKILL_JSON}: schema_version is {version!r}, this tendtree reads "
            f"version {SCHEMA_VERSION} only"
        )
    poses = {name: _get(doc, f"poses.{name}") for name in POSE_FIELDS}
    cam = {k: _get(doc, f"camera.{k}") for k in ("width", "height", "fx", "fy", "cx", "cy")}
    try:
        intr = CameraIntrinsics(**cam)
    except TypeError as e:  # pragma: no cover - keys are given explicitly above
        raise ArtefactError(f"{SKILL_JSON}: camera: {e}") from e
    try:
        return TaughtSkill(
            **{name: _pose(f"poses.{name}", v) for name, v in poses.items()},
            intrinsics=_intrinsics("camera", intr),
            marker_id=_get(doc, "marker.id"),
            marker_side_m=_get(doc, "marker.side_m"),
            rf1_corners=_get(doc, "reference_features.rf1"),
            rf2_corners=_get(doc, "reference_features.rf2"),
            trajectory=trajectory,
            metadata=_get(doc, "metadata"),
            timestamps=_get(doc, "timestamps"),
        )
    except ArtefactError as e:
        msg = str(e)
        raise ArtefactError(msg if msg.startswith(SKILL_JSON) else f"{SKILL_JSON}: {msg}") from None


def to_data(skill: TaughtSkill) -> dict[str, Any]:
    """The skill as plain JSON data: ``skill.json``'s document with the trajectory's arrays as
    nested lists under ``trajectory`` (no photos). :func:`from_data` reads it back, validated;
    floats survive the round trip exactly. A trial on another process or machine receives a
    skill this way, never as a pickle."""
    doc = _to_json(skill)
    traj = skill.trajectory
    doc["trajectory"] = {
        "t": traj.t.tolist(),
        "q": traj.q.tolist(),
        "base_T_tcp": traj.base_T_tcp.tolist(),
    }
    return doc


def from_data(doc: Any) -> TaughtSkill:
    """The skill of :func:`to_data`'s document, checked like :func:`load` checks the files.

    Raises:
        ArtefactError: not a skill document, a missing key, or any check of :func:`load`.
    """
    traj = _get(doc, "trajectory")
    if not isinstance(traj, dict):
        raise ArtefactError(f"{SKILL_JSON}: trajectory must be an object")
    arrays = {k: _get(doc, f"trajectory.{k}") for k in ("t", "q", "base_T_tcp")}
    try:
        trajectory = Trajectory(**arrays)
    except ArtefactError as e:
        raise ArtefactError(f"{SKILL_JSON}: trajectory: {e}") from None
    return _from_json(doc, trajectory)


# --- writing -----------------------------------------------------------------------------------
def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _png(name: str, img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ArtefactError(f"could not encode {name} as PNG")
    return buf.tobytes()


def _json_scalar(obj: Any) -> Any:
    # numpy scalars slip into metadata easily (np.float64 from a config); they read back as the
    # equal Python number
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


def _write_contents(skill: TaughtSkill, tmp: Path, rf1: np.ndarray, rf2: np.ndarray) -> None:
    # skill.json is written last: it is the manifest, so an interrupted write never has one.
    traj = skill.trajectory
    with open(tmp / TRAJECTORY_NPZ, "wb") as f:
        np.savez(f, t=traj.t, q=traj.q, base_T_tcp=traj.base_T_tcp)
        f.flush()
        os.fsync(f.fileno())
    _write_bytes(tmp / RF1_PNG, _png(RF1_PNG, rf1))
    _write_bytes(tmp / RF2_PNG, _png(RF2_PNG, rf2))
    try:
        text = json.dumps(_to_json(skill), indent=2, allow_nan=False, default=_json_scalar)
    except (TypeError, ValueError) as e:
        raise ArtefactError(
            f"cannot write {SKILL_JSON}: {e} (metadata and timestamps must be "
            "JSON-serialisable and finite)"
        ) from e
    _write_bytes(tmp / SKILL_JSON, (text + "\n").encode("utf-8"))
    atomic_dir.fsync_dir(tmp)


def save(
    skill: TaughtSkill, directory: str | Path, rf1_image: np.ndarray, rf2_image: np.ndarray
) -> Path:
    """Write ``skill`` and its reference photos as an artefact directory, atomically.

    The files go to a hidden temporary directory beside ``directory``, which is swapped into
    place once complete (:mod:`tendtree.skills.atomic_dir`: an existing artefact is replaced in
    one atomic exchange, or restored on any exception, a signal included). If the write fails,
    the existing artefact is left untouched and the temporary directory is removed; what a
    killed save left behind is cleaned up (and a lost artefact restored) by the next save.

    Args:
        skill: the taught skill.
        directory: target directory; its parent is created if missing.
        rf1_image: RF1, (H, W, 3) uint8 RGB with the skill's image size.
        rf2_image: RF2, same format.

    Returns:
        The artefact's path.

    Raises:
        ArtefactError: bad images, an unserialisable field, a target that exists but is not an
            artefact (refused, so no unrelated directory is ever replaced), or an I/O failure.
    """
    target = Path(directory).absolute()
    rf1 = _image("rf1_image", rf1_image, skill.intrinsics)
    rf2 = _image("rf2_image", rf2_image, skill.intrinsics)
    if target.exists():
        if not target.is_dir():
            raise ArtefactError(f"{target} exists and is not a directory")
        if any(target.iterdir()) and not (target / SKILL_JSON).is_file():
            raise ArtefactError(
                f"refusing to replace {target}: it is not empty and holds no "
                f"{SKILL_JSON}; choose another directory"
            )
    try:
        tmp = atomic_dir.new_temporary(target)
    except OSError as e:
        raise ArtefactError(f"cannot create a directory beside {target}: {e}") from e
    try:
        _write_contents(skill, tmp, rf1, rf2)
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, OSError):
            raise ArtefactError(f"writing the artefact {target} failed: {e}") from e
        raise
    try:
        atomic_dir.replace_dir(tmp, target, _is_artefact)
    except OSError as e:
        raise ArtefactError(f"cannot move the new artefact into {target}: {e}") from e
    return target


def _is_artefact(path: Path) -> bool:
    return all((path / n).is_file() for n in (SKILL_JSON, TRAJECTORY_NPZ, RF1_PNG, RF2_PNG))


# --- reading -----------------------------------------------------------------------------------
#: Arrays of trajectory.npz and the shape of one sample of each.
_TRAJECTORY_ARRAYS = {"t": (), "q": (6,), "base_T_tcp": (4, 4)}


def _check_npz_headers(path: Path) -> None:
    """Shapes and dtypes from the .npy headers, before any array is read: a file that declares
    millions of samples (or objects) is refused without allocating them."""
    try:
        with zipfile.ZipFile(path) as z:
            for name, sample in _TRAJECTORY_ARRAYS.items():
                if f"{name}.npy" not in z.namelist():
                    continue  # reported below, with the other missing arrays
                with z.open(f"{name}.npy") as f:
                    version = np.lib.format.read_magic(f)
                    read = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read(f)
                if dtype.kind not in "fiu" or dtype.hasobject:
                    raise ArtefactError(
                        f"{TRAJECTORY_NPZ} is not a readable npz archive of numbers: {name} "
                        f"holds {dtype} (pickled objects are refused)"
                    )
                if len(shape) != 1 + len(sample) or tuple(shape[1:]) != sample:
                    want = ", ".join(["N", *map(str, sample)])
                    raise ArtefactError(
                        f"{TRAJECTORY_NPZ}: trajectory.{name} must have shape ({want}), got {shape}"
                    )
                if shape[0] > MAX_SAMPLES:
                    raise ArtefactError(
                        f"{TRAJECTORY_NPZ}: {name} declares {shape[0]} samples, more than "
                        f"{MAX_SAMPLES}"
                    )
    except ArtefactError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise ArtefactError(f"{TRAJECTORY_NPZ} is not a readable npz archive: {e}") from e


def _load_trajectory(path: Path) -> Trajectory:
    _check_npz_headers(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in ("t", "q", "base_T_tcp") if k not in npz.files]
            if missing:
                raise ArtefactError(
                    f"{TRAJECTORY_NPZ}: missing array(s) {', '.join(missing)} "
                    f"(has {', '.join(npz.files) or 'none'})"
                )
            arrays = {k: npz[k] for k in ("t", "q", "base_T_tcp")}
    except ArtefactError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise ArtefactError(
            f"{TRAJECTORY_NPZ} is not a readable npz archive (truncated or "
            f"holding pickled objects?): {e}"
        ) from e
    try:
        return Trajectory(**arrays)
    except ArtefactError as e:
        raise ArtefactError(f"{TRAJECTORY_NPZ}: {e}") from None


def _load_png(path: Path, K: CameraIntrinsics) -> np.ndarray:
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise ArtefactError(f"{path.name} is not a readable PNG image")
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ArtefactError(f"{path.name} must be an 8-bit RGB image, got {img.dtype} {img.shape}")
    return _image(path.name, cv2.cvtColor(img, cv2.COLOR_BGR2RGB), K)


def load(directory: str | Path) -> tuple[TaughtSkill, np.ndarray, np.ndarray]:
    """Read and check an artefact written by :func:`save`.

    Args:
        directory: the artefact directory.

    Returns:
        (skill, RF1, RF2), the photos as (H, W, 3) uint8 RGB.

    Raises:
        ArtefactError: missing directory or files, invalid or truncated JSON, another schema
            version, missing keys, non-rigid or NaN poses, bad trajectory arrays, unreadable
            photos. The message names the file and the field.
    """
    root = Path(directory)
    if not root.exists() and atomic_dir.hidden(root.absolute(), "old"):
        # a save killed between its two renames: the previous skill is complete beside it
        atomic_dir.recover(root.absolute(), _is_artefact)
    if not root.is_dir():
        raise ArtefactError(f"no taught-skill directory at {root}")
    missing = [
        n for n in (SKILL_JSON, TRAJECTORY_NPZ, RF1_PNG, RF2_PNG) if not (root / n).is_file()
    ]
    if missing:
        raise ArtefactError(f"{root} is incomplete: missing {', '.join(missing)}")
    for name, limit in MAX_FILE_BYTES.items():
        size = (root / name).stat().st_size
        if size > limit:
            raise ArtefactError(f"{name} is {size} bytes, more than a skill's {limit}")
    try:
        text = (root / SKILL_JSON).read_text(encoding="utf-8")
        doc = json.loads(text)
    except UnicodeDecodeError as e:
        raise ArtefactError(f"{SKILL_JSON} is not UTF-8 text: {e}") from e
    except RecursionError:
        raise ArtefactError(f"{SKILL_JSON} is nested too deeply to be a skill") from None
    except json.JSONDecodeError as e:
        raise ArtefactError(
            f"{SKILL_JSON} is not valid JSON (truncated?): {e.msg} at line "
            f"{e.lineno} column {e.colno}"
        ) from e
    trajectory = _load_trajectory(root / TRAJECTORY_NPZ)
    skill = _from_json(doc, trajectory)
    rf1 = _load_png(root / RF1_PNG, skill.intrinsics)
    rf2 = _load_png(root / RF2_PNG, skill.intrinsics)
    return skill, rf1, rf2
