"""The UR5e, from Universal Robots' published DH table: the one source of truth for its model.

Both the MuJoCo cell and the pinocchio kinematics are built from :func:`arm_mjcf`. The base frame
is the controller's base frame (the one ``getActualTCPPose`` reports), not ROS's ``base_link``.
"""

from __future__ import annotations

import numpy as np

from tendtree.skills.transforms import make_T, rot_x

#: Standard DH parameters [m, rad]: d, a, alpha per joint (theta offsets are zero).
DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
DH_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
#: Link masses [kg] and centres of mass in the DH frame of each link [m] (UR's published table).
LINK_MASS = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
LINK_COM = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)
JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
#: Joint position limits [rad] (elbow kept within ±pi), speed limit [rad/s], torque limits [N·m].
Q_MIN = np.array([-2 * np.pi, -2 * np.pi, -np.pi, -2 * np.pi, -2 * np.pi, -2 * np.pi])
Q_MAX = -Q_MIN
QD_MAX = np.full(6, np.pi)
TAU_MAX = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
#: Default joint acceleration and jerk limits used for smoothed motions [rad/s², rad/s³].
QDD_MAX = np.full(6, 4.0)
QDDD_MAX = np.full(6, 40.0)
HOME_Q = np.array([-np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
#: Rotor inertia reflected at each joint [kg·m²].
ARMATURE = 0.1

# Collision capsules per link, in the body frame of the link (origin on the joint axis, before the
# link's DH transform): (from (3,), to (3,), radius) [m].
# Links 2 and 3 (upper arm, forearm) are built from the DH lengths in _link_geoms.
_CAPSULES: dict[int, tuple[tuple[float, ...], tuple[float, ...], float]] = {
    0: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.12), 0.06),
    3: ((0.0, 0.0, 0.08), (0.0, 0.0, 0.14), 0.045),
    4: ((0.0, 0.0, 0.055), (0.0, 0.0, 0.105), 0.045),
    5: ((0.0, 0.0, 0.055), (0.0, 0.0, 0.085), 0.042),
}


def dh_transform(i: int) -> np.ndarray:
    """Static part of DH row i (0-based): Tz(d) · Tx(a) · Rx(alpha)."""
    return make_T(rot_x(DH_ALPHA[i]), np.array([DH_A[i], 0.0, DH_D[i]]))


def dh_fk(q: np.ndarray) -> np.ndarray:
    """Flange pose base_T_flange (4, 4) from the standard DH product (golden reference)."""
    T = np.eye(4)
    for i in range(6):
        c, s = np.cos(q[i]), np.sin(q[i])
        Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        T = T @ Rz @ dh_transform(i)
    return T


def _fmt(v: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to MuJoCo quaternion (w, x, y, z)."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _link_geoms(i: int) -> list[str]:
    """Collision/visual capsules of link i (body frame = joint frame of link i)."""
    out: list[tuple[tuple[float, ...], tuple[float, ...], float]] = []
    if i == 1:  # upper arm: shoulder to elbow, offset along the joint axis
        T = dh_transform(1)
        out.append(((0.0, 0.0, 0.135), (T[0, 3], 0.0, 0.135), 0.056))
        out.append(((0.0, 0.0, 0.06), (0.0, 0.0, 0.17), 0.06))
    elif i == 2:  # forearm: elbow to wrist 1
        T = dh_transform(2)
        out.append(((0.0, 0.0, 0.02), (T[0, 3], 0.0, 0.02), 0.042))
        out.append(((0.0, 0.0, -0.01), (0.0, 0.0, 0.12), 0.05))
    else:
        out.append(_CAPSULES[i])
    rows = []
    for k, (a, b, r) in enumerate(out):
        rows.append(
            f'<geom name="link{i + 1}_c{k}" type="capsule" fromto="{_fmt(a)} {_fmt(b)}" '
            f'size="{r}" rgba="0.6 0.65 0.7 1" group="1"/>'
        )
    return rows


def _inertial(i: int) -> str:
    com_dh = np.array([*LINK_COM[i], 1.0])
    com_body = (dh_transform(i) @ com_dh)[:3]
    m = LINK_MASS[i]
    # inertia of a solid cylinder of radius 0.05 m and length of the link (approximation)
    length = max(abs(DH_A[i]), 0.12)
    r = 0.05
    ixx = m * (3 * r * r + length * length) / 12.0
    izz = m * r * r / 2.0
    return (
        f'<inertial pos="{_fmt(com_body)}" mass="{m}" diaginertia="{ixx:.6g} {ixx:.6g} {izz:.6g}"/>'
    )


def arm_bodies_xml(flange_children: str = "") -> str:
    """The UR5e kinematic chain as nested MJCF bodies, rooted at ``base``.

    ``flange_children`` is inserted into the flange body (site ``flange``, z along the tool).
    Joint names are :data:`JOINT_NAMES`; the flange frame equals the DH frame 6.
    """
    inner = (
        f'<body name="flange" pos="{_fmt(dh_transform(5)[:3, 3])}">'
        f'<site name="flange" size="0.005" rgba="1 0 0 1" group="4"/>{flange_children}</body>'
    )
    for i in reversed(range(6)):
        geoms = "".join(_link_geoms(i))
        joint = (
            f'<joint name="{JOINT_NAMES[i]}" type="hinge" axis="0 0 1" '
            f'range="{Q_MIN[i]:.9g} {Q_MAX[i]:.9g}" armature="{ARMATURE}" damping="0"/>'
        )
        body_open = f'<body name="link{i + 1}"'
        if i > 0:
            T = dh_transform(i - 1)
            body_open += f' pos="{_fmt(T[:3, 3])}" quat="{_fmt(_quat(T[:3, :3]))}"'
        body_open += ">"
        inner = f"{body_open}{_inertial(i)}{joint}{geoms}{inner}</body>"
    base = (
        '<body name="base"><geom name="base_c0" type="cylinder" size="0.075 0.045" pos="0 0 0.045" '
        f'rgba="0.3 0.3 0.35 1" group="1"/>{inner}</body>'
    )
    return base


def arm_mjcf(flange_children: str = "") -> str:
    """A complete MJCF document holding only the arm, wrapped in an identity body ``world_mount``
    (pinocchio 4.1 drops the pose of a jointless root body; the wrapper keeps the base frame)."""
    return (
        '<mujoco model="ur5e"><compiler angle="radian" autolimits="true"/>'
        f'<worldbody><body name="world_mount">{arm_bodies_xml(flange_children)}</body></worldbody>'
        "</mujoco>"
    )
