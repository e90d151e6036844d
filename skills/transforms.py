"""Homogeneous transforms as 4x4 arrays, named by frames (``base_T_tcp``), and UR pose vectors.

UR's ``[x, y, z, rx, ry, rz]`` (axis-angle) appears only at the ur_rtde boundary; everything else
uses 4x4 float arrays in SI units.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

Array = np.ndarray


#: The identity transform, copied by make_T (a copy costs a third of ``np.eye(4)``).
_IDENTITY = np.eye(4)
_IDENTITY.flags.writeable = False


def make_T(R: Array | None = None, p: Array | None = None) -> Array:
    """Build a 4x4 transform from a rotation (3, 3) and a translation (3,) [m]."""
    T = _IDENTITY.copy()
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inv_T(T: Array) -> Array:
    """Inverse of a rigid transform."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rotvec_to_R(rv: Array) -> Array:
    """Axis-angle vector [rad] to rotation matrix."""
    return np.asarray(pin.exp3(np.asarray(rv, dtype=float)))


def R_to_rotvec(R: Array) -> Array:
    """Rotation matrix to axis-angle vector [rad] (angle in [0, pi])."""
    return np.asarray(pin.log3(np.asarray(R, dtype=float)))


def pose_to_T(pose: Array) -> Array:
    """UR pose ``[x, y, z, rx, ry, rz]`` to a 4x4 transform."""
    pose = np.asarray(pose, dtype=float)
    return make_T(rotvec_to_R(pose[3:]), pose[:3])


def T_to_pose(T: Array) -> Array:
    """4x4 transform to UR pose ``[x, y, z, rx, ry, rz]``."""
    return np.concatenate([T[:3, 3], R_to_rotvec(T[:3, :3])])


def log6(T: Array) -> Array:
    """Twist [v; w] (6,) that maps identity to T in unit time (body frame of the identity)."""
    return np.asarray(pin.log6(pin.SE3(T[:3, :3], T[:3, 3])).vector)


def exp6(xi: Array) -> Array:
    """Transform reached by the twist [v; w] (6,) in unit time."""
    return pin.exp6(pin.Motion(np.asarray(xi, dtype=float))).homogeneous


def pose_error(T_a: Array, T_b: Array) -> tuple[float, float]:
    """Distance between two poses: position [m] and rotation angle [rad]."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    ang = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
    return dp, ang


def adjoint(T: Array) -> Array:
    """Adjoint (6, 6) mapping twists [v; w] in frame b to frame a, for T = a_T_b."""
    R, p = T[:3, :3], T[:3, 3]
    px = skew(p)
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = px @ R
    Ad[3:, 3:] = R
    return Ad


def wrench_transform(T: Array, wrench_b: Array) -> Array:
    """Express a wrench [f; m] given at frame b's origin in frame a, at a's origin (T = a_T_b)."""
    R, p = T[:3, :3], T[:3, 3]
    f = R @ wrench_b[:3]
    m = R @ wrench_b[3:] + cross3(p, f)
    return np.concatenate([f, m])


def wrench_matrix(T: Array) -> Array:
    """The (6, 6) matrix of :func:`wrench_transform` for T = a_T_b: [[R, 0], [p× R, R]] (for a
    fixed T, one product instead of the steps)."""
    R, p = T[:3, :3], T[:3, 3]
    W = np.zeros((6, 6))
    W[:3, :3] = R
    W[3:, 3:] = R
    W[3:, :3] = skew(p) @ R
    return W


def cross3(a: Array, b: Array) -> Array:
    """Cross product of two 3-vectors (tens of times faster than np.cross for single vectors:
    the arithmetic runs on Python floats, the same IEEE operations as numpy's elementwise ones)."""
    a0, a1, a2 = np.asarray(a, dtype=float).tolist()
    b0, b1, b2 = np.asarray(b, dtype=float).tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(v: Array) -> Array:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def is_rigid(T: Array, tol: float = 1e-6) -> bool:
    """True when T is a finite 4x4 rigid transform."""
    T = np.asarray(T)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
    )
