"""Builds the MuJoCo model of the tending cell in code: UR5e, tool, part, holder, box, demonstrator.

Everything is made from primitives (no downloaded assets). Frames: the world frame is the robot's
base frame; the table top is z = 0. The holder's bore is a ring of boxes whose inscribed radius is
the bore radius (a mesh would collide as its convex hull and be solid).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tendtree.sim.config import HOLDER_WALL_MM, CellConfig
from tendtree.sim.layout import Station, part_start_pose, stations, tray_frame
from tendtree.skills import ur5e
from tendtree.skills.kinematics import BoxObstacle, Capsule
from tendtree.skills.markers import marker_texture
from tendtree.skills.reference_pose import DVSP_LIFT_M
from tendtree.skills.transforms import make_T, rot_z

# Collision groups (contype/conaffinity bits): environment, robot, part, table. A bore piece
# that the part cannot reach this period is moved from ENV to FAR_FROM_PART
# (:mod:`tendtree.sim.bore_contacts`): the robot still collides with it, the part does not.
ENV, ROBOT, PART, TABLE, FAR_FROM_PART = 1, 2, 4, 8, 16
#: Name prefixes of the holder's boxes that bound the bore (the ring, the mouth, the chamfer).
BORE_PIECES = ("bore", "mouth", "chamfer")

#: Tool geometry in the flange frame [m]: adapter (camera bracket) then the cup bellows.
ADAPTER_LEN = 0.015
CAMERA_OFFSET = (0.0, 0.05, 0.02)  # camera optical centre in the flange frame [m]
TOOL_MASS = 0.25  # adapter + camera [kg]
CUP_MASS = 0.03  # [kg]

# Position-servo gains of the arm joints [N·m/rad, N·m·s/rad]: a stiff servo like UR's.
SERVO_KP = (30000.0, 30000.0, 20000.0, 4000.0, 4000.0, 4000.0)
SERVO_KV = (600.0, 600.0, 400.0, 40.0, 40.0, 40.0)

_DEFAULTS = """
<default>
  <geom condim="4" friction="0.4 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.0001 0.5 2"
        margin="0" contype="1" conaffinity="6" density="1000"/>
  <default class="robot"><geom contype="2" conaffinity="5" group="1"/></default>
  <default class="visual"><geom contype="0" conaffinity="0" group="2" mass="0"/></default>
</default>
"""


@dataclass(frozen=True)
class CellGeometry:
    """Derived dimensions and frames of a built cell (all in the base frame, SI units)."""

    part_radius: float
    part_height: float
    bore_radius: float
    bore_depth: float
    holder_top_z: float
    flange_T_tcp: np.ndarray
    flange_T_cam_mj: np.ndarray  # MuJoCo camera frame (looks along -z, y up)
    tcp_T_cam: np.ndarray  # OpenCV camera frame (z forward, y down)
    base_T_holder_believed: np.ndarray
    base_T_holder_true: np.ndarray
    base_T_part_pick: np.ndarray
    tool_capsules: tuple[Capsule, ...]
    obstacles: tuple[BoxObstacle, ...]  # where the robot believes them (holder's believed pose)
    part_rims: tuple[tuple[float, float], ...]  # (height [m], radius [m]): see part_rims()
    stations: tuple[Station, ...] = ()  # every holder, the first is the one above


def _f(v: Any) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


def holder_frames(cfg: CellConfig) -> tuple[np.ndarray, np.ndarray]:
    """(believed, true) base_T_holder: origin on the bore axis at the table, z up."""
    R = rot_z(np.radians(cfg.holder.yaw_deg))
    believed = make_T(R, np.asarray(cfg.holder.position_m, float))
    true = believed.copy()
    true[:2, 3] += np.asarray(cfg.base_error.offset_mm, float) * 1e-3
    return believed, true


def _camera_frames(cfg: CellConfig, tcp_len: float) -> tuple[np.ndarray, np.ndarray]:
    """flange_T_cam in the OpenCV convention and MuJoCo's, aimed at the DVSP look-at point."""
    c = np.asarray(CAMERA_OFFSET, float)
    aim = np.array([0.0, 0.0, tcp_len + DVSP_LIFT_M])
    z = aim - c
    z /= np.linalg.norm(z)
    x = np.array([1.0, 0.0, 0.0])
    x -= z * (x @ z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T_cv = make_T(np.column_stack([x, y, z]), c)
    T_mj = make_T(np.column_stack([x, -y, -z]), c)
    return T_cv, T_mj


def _ring(
    name: str,
    n: int,
    r_in: float,
    thick: float,
    z0: float,
    z1: float,
    extra_r: float = 0.0,
    rgba: str = "0.55 0.55 0.6 1",
    contact: str = "",
) -> list[str]:
    """n boxes whose inner faces are tangent to a circle of radius r_in, from z0 to z1.

    Like every bore piece, each box's x axis points away from the bore and its −x face is the
    face the part may touch (:mod:`tendtree.sim.bore_contacts` relies on it)."""
    out = []
    half_w = (r_in + thick + extra_r) * np.tan(np.pi / n) * 1.02
    for k in range(n):
        a = 2 * np.pi * k / n
        rc = r_in + thick / 2
        pos = (rc * np.cos(a), rc * np.sin(a), (z0 + z1) / 2)
        out.append(
            f'<geom name="{name}{k}" type="box" size="{thick / 2:.9g} {half_w:.9g} {(z1 - z0) / 2:.9g}" '
            f'pos="{_f(pos)}" euler="0 0 {a:.9g}" rgba="{rgba}"{contact}/>'
        )
    return out


def _chamfer(
    n: int,
    r_in: float,
    c: float,
    top: float,
    thick: float = 0.004,
    contact: str = "",
    prefix: str = "",
) -> list[str]:
    """n boxes tilted 45° whose inner faces form the cone from (r_in, top - c) to (r_in + c, top)
    (box x along the face normal into the solid, as for :func:`_ring`)."""
    out = []
    slant = c * np.sqrt(2.0)
    half_w = (r_in + c + thick) * np.tan(np.pi / n) * 1.02
    # face centre and the outward-down normal (into the solid) in the radial (r, z) plane
    face_r, face_z = r_in + c / 2, top - c / 2
    nr, nz = 1 / np.sqrt(2.0), -1 / np.sqrt(2.0)
    rc, zc = face_r + nr * thick / 2, face_z + nz * thick / 2
    for k in range(n):
        a = 2 * np.pi * k / n
        # box x along the in-plane normal, z along the slant: rotate about the tangential axis
        # columns: box x = normal into the solid, box y = tangent, box z = slant (outward-up)
        R = rot_z(a) @ np.column_stack([[nr, 0, nz], [0, 1, 0], [-nz, 0, nr]])
        out.append(
            f'<geom name="{prefix}chamfer{k}" type="box" size="{thick / 2:.9g} {half_w:.9g} {slant / 2:.9g}" '
            f'pos="{_f((rc * np.cos(a), rc * np.sin(a), zc))}" quat="{_f(_quat(R))}" '
            f'rgba="0.5 0.5 0.55 1"{contact}/>'
        )
    return out


def contact_friction(mu: float) -> str:
    """Geom attributes that make ``mu`` the sliding friction of every contact of the geom.

    MuJoCo takes the larger friction of two geoms of equal priority; a geom of higher priority
    sets the contact's parameters alone. The other coefficients are the scene default's.
    """
    return f' friction="{mu:.9g} 0.005 0.0001" priority="1"'


def part_rims(radius: float, height: float, chamfer: float) -> tuple[tuple[float, float], ...]:
    """The circles (height above the bottom [m], radius [m]) whose convex hull is the part: a
    cylinder whose bottom edge has a 45° chamfer. The part frame is its bottom centre, z up."""
    if chamfer > 0:
        return ((0.0, radius - chamfer), (chamfer, radius), (height, radius))
    return ((0.0, radius), (height, radius))


def part_mesh_vertices(radius: float, height: float, chamfer: float, n: int = 48) -> np.ndarray:
    """Vertices (k, 3) of the part: n points on each of its rims (convex, so MuJoCo's convex-hull
    collision is exact; the hull lies inside the rims' hull)."""
    a = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(a), np.sin(a)])
    rows = [
        np.column_stack([ring * r, np.full(n, z)]) for z, r in part_rims(radius, height, chamfer)
    ]
    return np.vstack(rows)


def _holder_geoms(st: Station, contact: str = "") -> list[str]:
    """The geoms of a station's holder in its body frame: the floor block, the bore's ring, and
    with a chamfer the mouth ring and the chamfer cone (names prefixed by the station's;
    ``contact``: their friction attribute)."""
    R_bore, H, chamfer, n = st.bore_radius, st.top_z, st.chamfer, st.segments
    floor_z = H - st.bore_depth
    wall = HOLDER_WALL_MM / 1e3
    p = st.prefix
    geoms = [
        f'<geom name="{p}bore_floor" type="cylinder" size="{R_bore + wall} {floor_z / 2}" '
        f'pos="0 0 {floor_z / 2}" rgba="0.5 0.5 0.55 1"{contact}/>'
    ]
    geoms += _ring(f"{p}bore", n, R_bore, 0.010, floor_z, H - chamfer, contact=contact)
    if chamfer > 0:
        # the top face: a full-height ring widened by the chamfer (thin boxes collide badly)
        geoms += _ring(
            f"{p}mouth", n, R_bore + chamfer, 0.010 - chamfer, floor_z, H, contact=contact
        )
        geoms += _chamfer(n, R_bore, chamfer, H, contact=contact, prefix=p)
    return geoms


def build(cfg: CellConfig) -> tuple[mujoco.MjModel, CellGeometry]:
    """Compile the cell for ``cfg``; returns the model and its derived geometry."""
    rp = cfg.part.diameter_mm / 2e3
    hp = cfg.part.height_mm / 1e3
    R_bore = (cfg.part.diameter_mm + cfg.hole.clearance_mm) / 2e3
    depth = cfg.hole.depth_mm / 1e3
    H = cfg.holder.height_mm / 1e3
    cup_len = cfg.cup.length_mm / 1e3
    r_cup = cfg.cup.diameter_mm / 2e3
    tcp_len = ADAPTER_LEN + cup_len
    flange_T_tcp = make_T(p=[0.0, 0.0, tcp_len])
    T_cv, T_mj = _camera_frames(cfg, tcp_len)
    believed, true = holder_frames(cfg)

    # --- tool on the flange -------------------------------------------------------------
    cam_pos = T_mj[:3, 3]
    cam_xy = np.concatenate([T_mj[:3, 0], T_mj[:3, 1]])
    fovy = cfg.camera.fovy_deg
    tool = f"""
<body name="tool" gravcomp="1">
  <inertial pos="0 0.02 0.008" mass="{TOOL_MASS}" diaginertia="2e-4 2e-4 2e-4"/>
  <site name="ft_site" pos="0 0 0" size="0.004" group="4"/>
  <geom class="robot" name="adapter" type="cylinder" size="0.032 {ADAPTER_LEN / 2}" pos="0 0 {ADAPTER_LEN / 2}"
        rgba="0.2 0.2 0.22 1" mass="0"/>
  <geom class="robot" name="cam_housing" type="box" size="0.045 0.0125 0.0125" pos="{_f(cam_pos)}"
        quat="{_f(_quat(T_mj[:3, :3]))}" rgba="0.15 0.15 0.15 1" mass="0"/>
  <camera name="wrist_cam" pos="{_f(cam_pos)}" xyaxes="{_f(cam_xy)}" fovy="{fovy}"/>
  <site name="tcp" pos="0 0 {tcp_len}" size="0.003" rgba="0 1 0 1" group="4"/>
  <body name="cup" pos="0 0 {ADAPTER_LEN}" gravcomp="1">
    <joint name="cup_bend" type="ball" stiffness="{cfg.cup.bending_stiffness}" damping="{cfg.cup.bending_damping}" armature="1e-3"/>
    <joint name="cup_axial" type="slide" axis="0 0 1" stiffness="{cfg.cup.axial_stiffness}" damping="{cfg.cup.axial_damping}"
           range="-0.012 0.012" armature="1e-3"/>
    <inertial pos="0 0 {cup_len / 2}" mass="{CUP_MASS}" diaginertia="1e-5 1e-5 2e-6"/>
    <geom class="robot" name="bellows" type="cylinder" size="{r_cup * 0.85} {cup_len / 2 - 0.002}"
          pos="0 0 {cup_len / 2 - 0.002}" rgba="0.1 0.3 0.8 1" mass="0"/>
    <geom class="robot" name="cup_lip" type="cylinder" size="{r_cup} 0.002" pos="0 0 {cup_len - 0.002}"
          rgba="0.1 0.2 0.6 1" mass="0"{contact_friction(cfg.cup.friction)}/>
    <site name="cup_lip" pos="0 0 {cup_len}" size="0.003" group="4"/>
  </body>
</body>"""
    arm = ur5e.arm_bodies_xml(flange_children=tool)
    arm = arm.replace('rgba="0.6 0.65 0.7 1" group="1"/>', 'rgba="0.6 0.65 0.7 1" class="robot"/>')
    arm = arm.replace('rgba="0.3 0.3 0.35 1" group="1"/>', 'rgba="0.3 0.3 0.35 1" class="robot"/>')
    arm = arm.replace('<body name="link', '<body gravcomp="1" name="link')

    # --- holder (true pose) in its box ---------------------------------------------------
    wall = HOLDER_WALL_MM / 1e3
    bore_mu = contact_friction(cfg.hole.friction)
    all_stations = stations(cfg)
    holder_geoms = _holder_geoms(all_stations[0], bore_mu)
    box_geoms = []
    obstacles: list[BoxObstacle] = []
    if cfg.holder.box:
        inner = cfg.holder.box_inner_mm / 1e3
        bh = cfg.holder.box_height_mm / 1e3
        t = 0.01
        for k, (dx, dy, sx, sy) in enumerate(
            [
                (1, 0, t / 2, inner / 2 + t),
                (-1, 0, t / 2, inner / 2 + t),
                (0, 1, inner / 2 + t, t / 2),
                (0, -1, inner / 2 + t, t / 2),
            ]
        ):
            c = np.array([dx * (inner / 2 + t / 2), dy * (inner / 2 + t / 2), bh / 2])
            box_geoms.append(
                f'<geom name="box_wall{k}" type="box" size="{sx} {sy} {bh / 2}" pos="{_f(c)}" '
                'rgba="0.85 0.75 0.55 1"/>'
            )
            obstacles.append(BoxObstacle(f"box_wall{k}", believed @ make_T(p=c), (sx, sy, bh / 2)))
    obstacles.append(
        BoxObstacle(
            "holder", believed @ make_T(p=[0, 0, H / 2]), (R_bore + wall, R_bore + wall, H / 2)
        )
    )
    hpos, hquat = true[:3, 3], _quat(true[:3, :3])
    extra_stations = []
    for st in all_stations[1:]:
        extra_stations.append(
            f'<body name="{st.body}" pos="{_f(st.base_T_true[:3, 3])}" '
            f'quat="{_f(_quat(st.base_T_true[:3, :3]))}">'
            f'<site name="{st.prefix}holder_ft" pos="0 0 0" size="0.004" group="4"/>'
            + "".join(_holder_geoms(st, bore_mu))
            + "</body>"
        )
        r_out = st.outer_radius
        obstacles.append(
            BoxObstacle(
                st.body,
                st.base_T_believed @ make_T(p=[0, 0, st.top_z / 2]),
                (r_out, r_out, st.top_z / 2),
            )
        )
    tray_geoms = []
    for tname, tray in (("input_tray", cfg.input_tray), ("output_tray", cfg.output_tray)):
        if not tray.enabled:
            continue
        T = tray_frame(tray)
        half = (tray.size_mm[0] / 2e3, tray.size_mm[1] / 2e3, tray.height_mm / 2e3)
        c = T @ make_T(p=[0.0, 0.0, -half[2]])
        tray_geoms.append(
            f'<geom name="{tname}" type="box" size="{_f(half)}" pos="{_f(c[:3, 3])}" '
            f'quat="{_f(_quat(c[:3, :3]))}" rgba="0.35 0.45 0.35 1"/>'
        )
        obstacles.append(BoxObstacle(tname, c, half))

    # --- part at the pick place -----------------------------------------------------------
    pick = part_start_pose(cfg)
    side = cfg.part.marker_mm / 1e3
    plate = side * (1 + 2 * 0.6 / 6)  # black square + a 0.6-module quiet zone on each side
    ppos, pquat = pick[:3, 3] + np.array([0, 0, 0.0]), _quat(pick[:3, :3])
    w, h = cfg.camera.width, cfg.camera.height
    xml = f"""
<mujoco model="tendtree_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="1" solver="Newton"
          iterations="60" ls_iterations="20" tolerance="1e-8">
    <!-- Newton warm-started from the previous step sometimes stops at iteration 0 with a wrong
         solution in this contact-rich scene (parts thrown at metres per second); cold starts
         converge in a few iterations -->
    <flag warmstart="disable"/>
  </option>
  <size memory="64M"/>
  <visual><global offwidth="{max(w, 1280)}" offheight="{max(h, 960)}"/>
          <quality shadowsize="0"/><headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>
  {_DEFAULTS}
  <asset>
    <material name="marker" texture="marker"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.74 0.74 0.72" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0.3 0.1 1.5" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <camera name="overview" pos="1.35 -0.55 0.85" xyaxes="0.38 0.92 0 -0.45 0.19 0.87" fovy="45"/>
    <camera name="side" pos="{_f(true[:3, 3] + np.array([0.0, -0.35, 0.12]))}" xyaxes="1 0 0 0 0.3 0.95" fovy="30"/>
    <geom name="table" type="plane" size="1.5 1.5 0.01" material="table" contype="8" conaffinity="4"/>
    <body name="world_mount">{arm}</body>
    <body name="holder" pos="{_f(hpos)}" quat="{_f(hquat)}">
      <site name="holder_ft" pos="0 0 0" size="0.004" group="4"/>
      {"".join(holder_geoms)}
      {"".join(box_geoms)}
    </body>
    {"".join(extra_stations)}
    {"".join(tray_geoms)}
    <body name="part" pos="{_f(ppos)}" quat="{_f(pquat)}">
      <freejoint name="part_free"/>
      <inertial pos="0 0 {hp / 2}" mass="{cfg.part.mass_kg}"
                diaginertia="{cfg.part.mass_kg * (3 * rp**2 + hp**2) / 12:.6g} {cfg.part.mass_kg * (3 * rp**2 + hp**2) / 12:.6g} {cfg.part.mass_kg * rp**2 / 2:.6g}"/>
      <geom name="part" type="mesh" mesh="part" rgba="0.93 0.93 0.9 1" contype="4" conaffinity="11" mass="0"/>
      <geom name="marker" class="visual" type="box" size="{plate / 2} {plate / 2} 0.00005"
            pos="0 0 {hp + 0.00005}" material="marker"/>
      <site name="part_top" pos="0 0 {hp}" size="0.002" group="4"/>
    </body>
    <body name="hand" mocap="true" pos="{_f(ppos)}">
      <geom name="hand" class="visual" type="capsule" fromto="{-rp - 0.004} -0.012 {hp * 0.45} {-rp - 0.004} 0.012 {hp * 0.45}"
            size="0.006" rgba="0.9 0.7 0.6 0"/>
    </body>
  </worldbody>
  <equality>
    <weld name="suction" body1="cup" body2="part" active="false" solref="0.004 1" solimp="0.95 0.99 0.0001"/>
    <weld name="hand_grip" body1="hand" body2="part" active="false" solref="0.03 1" solimp="0.9 0.95 0.001"/>
  </equality>
  <actuator>
    {"".join(f'<general name="servo_{n}" joint="{n}" gaintype="fixed" biastype="affine" gainprm="{kp}" biasprm="0 {-kp} {-kv}" forcerange="{-t} {t}"/>' for n, kp, kv, t in zip(ur5e.JOINT_NAMES, SERVO_KP, SERVO_KV, ur5e.TAU_MAX, strict=True))}
  </actuator>
  <sensor>
    <force name="wrist_force" site="ft_site"/>
    <torque name="wrist_torque" site="ft_site"/>
    <force name="holder_force" site="holder_ft"/>
    <torque name="holder_torque" site="holder_ft"/>
    {"".join(f'<force name="{st.prefix}holder_force" site="{st.prefix}holder_ft"/><torque name="{st.prefix}holder_torque" site="{st.prefix}holder_ft"/>' for st in all_stations[1:])}
  </sensor>
</mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    part_verts = part_mesh_vertices(rp, hp, cfg.part.chamfer_mm / 1e3, cfg.part.mesh_sides)
    spec.add_mesh(name="part", uservert=part_verts.reshape(-1))
    tex_img = marker_texture(cfg.part.marker_id, size_px=240, quiet_px=24)
    tex = spec.add_texture(
        name="marker",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=tex_img.shape[1],
        height=tex_img.shape[0],
        nchannel=3,
    )
    tex.data = np.ascontiguousarray(tex_img).tobytes()
    model = spec.compile()

    tool_caps = (
        Capsule("adapter", (0, 0, 0), (0, 0, ADAPTER_LEN), 0.032),
        Capsule(
            "cam_housing",
            tuple(cam_pos - 0.035 * T_mj[:3, 0]),
            tuple(cam_pos + 0.035 * T_mj[:3, 0]),
            0.0125,
        ),
        Capsule("cup", (0, 0, ADAPTER_LEN), (0, 0, tcp_len - r_cup), r_cup),
    )
    geom = CellGeometry(
        part_radius=rp,
        part_height=hp,
        bore_radius=R_bore,
        bore_depth=depth,
        holder_top_z=H,
        flange_T_tcp=flange_T_tcp,
        flange_T_cam_mj=T_mj,
        tcp_T_cam=np.linalg.inv(flange_T_tcp) @ T_cv,
        base_T_holder_believed=believed,
        base_T_holder_true=true,
        base_T_part_pick=pick,
        tool_capsules=tool_caps,
        obstacles=tuple(obstacles),
        part_rims=part_rims(rp, hp, cfg.part.chamfer_mm / 1e3),
        stations=all_stations,
    )
    return model, geom
