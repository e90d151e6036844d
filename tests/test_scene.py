"""The cell's MuJoCo scene: every variant compiles and steps (grasp, carry, press) with zero
MuJoCo warnings, and the bore is hollow with exactly the configured radius."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.cell_identity import cell_hash
from tendtree.sim.config import (
    BaseErrorConfig,
    CameraConfig,
    CellConfig,
    CupConfig,
    HolderConfig,
    HoleConfig,
    PartConfig,
)
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press
from tendtree.sim.scene import build
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ConfigError

SMALL = CameraConfig(width=160, height=120)

VARIANTS = {
    "default": CellConfig(camera=SMALL),
    "clearance_0.2mm": CellConfig(camera=SMALL, hole=HoleConfig(clearance_mm=0.2)),
    "no_hole_chamfer": CellConfig(camera=SMALL, hole=HoleConfig(chamfer_mm=0.0)),
    "part_16mm": CellConfig(
        camera=SMALL,
        part=PartConfig(diameter_mm=16.0, marker_mm=11.0),
        cup=CupConfig(diameter_mm=14.0),
    ),
    "part_30mm": CellConfig(camera=SMALL, part=PartConfig(diameter_mm=30.0)),
    "holder_moved_rotated": CellConfig(
        camera=SMALL, holder=HolderConfig(position_m=(0.5, 0.1, 0.0), yaw_deg=35.0)
    ),
    "no_box": CellConfig(camera=SMALL, holder=HolderConfig(box=False)),
    "base_error": CellConfig(camera=SMALL, base_error=BaseErrorConfig(offset_mm=(3.0, -2.0))),
    "part_mesh_24_sides": CellConfig(camera=SMALL, part=PartConfig(mesh_sides=24)),
    "part_mesh_24_sides_clearance_0.2mm": CellConfig(
        camera=SMALL, part=PartConfig(mesh_sides=24), hole=HoleConfig(clearance_mm=0.2)
    ),
}


def warnings(data: mujoco.MjData) -> dict[str, int]:
    """Non-zero MuJoCo warning counters by name."""
    out = {}
    for i in range(len(data.warning)):
        n = int(data.warning[i].number)
        if n:
            out[mujoco.mjtWarning(i).name] = n
    return out


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variant_compiles_steps_and_seats_without_warnings(name):
    cfg = VARIANTS[name]
    robot = SimRobot(SimCell(cfg))
    cell = robot.cell
    assert warnings(cell.data) == {}  # compiled, reset and settled
    part_T_tcp = grasp_part(robot)
    assert robot.suction_sealed()
    carry_above_holder(robot, part_T_tcp)
    stats = press(robot, 10.0, 2.5)  # 23 mm at 20 mm/s, then 1 s of pushing
    assert warnings(cell.data) == {}
    # the part went all the way down the (true) bore and the push reached the holder
    assert cell.seated_depth() == pytest.approx(cell.geometry.bore_depth, abs=3e-4)
    assert cell.part_offset_from_bore() < cell.cfg.hole.clearance_mm * 1e-3
    assert stats["wrist_fz_mean"] == pytest.approx(10.0, abs=1.0)
    assert stats["holder_mean"] == pytest.approx(10.0, abs=1.5)
    assert stats["penetration_max"] < 5e-5  # stiff contacts: < 50 µm under the 10 N push


# --- bore geometry, from the compiled model's geoms ---------------------------------------------
def _holder_boxes(
    model: mujoco.MjModel, prefix: str
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(centre (3,), rotation (3, 3), half sizes (3,)) of the holder's box geoms named prefix<k>,
    in the holder's body frame."""
    body = model.body("holder").id
    out = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if model.geom_bodyid[g] != body or not name.startswith(prefix):
            continue
        if not name[len(prefix) :].isdigit():
            continue
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        out.append((model.geom_pos[g].copy(), R.reshape(3, 3), model.geom_size[g].copy()))
    return out


def _axis_distance(centre: np.ndarray, R: np.ndarray, half: np.ndarray) -> float:
    """Distance from the holder's axis (the z line through the origin) to an upright box."""
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-12)  # the ring's boxes stand upright
    local = -R[:2, :2].T @ centre[:2]  # the axis point in the box's plane frame
    d = np.maximum(np.abs(local) - half[:2], 0.0)
    return float(np.linalg.norm(d))


def _inside(p: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """(n,) whether each point p (n, 3) lies inside (or on) any of the boxes."""
    hit = np.zeros(len(p), bool)
    for c, R, h in boxes:
        local = (p - c) @ R  # rows: R^T (p - c)
        hit |= np.all(np.abs(local) <= h + 1e-12, axis=1)
    return hit


GEOMETRY_VARIANTS = {
    "default": CellConfig(),
    "no_chamfer": CellConfig(hole=HoleConfig(chamfer_mm=0.0)),
    "chamfer_2mm_12_segments": CellConfig(hole=HoleConfig(chamfer_mm=2.0, segments=12)),
    "part_30mm_clearance_0.2mm": CellConfig(
        part=PartConfig(diameter_mm=30.0), hole=HoleConfig(clearance_mm=0.2, segments=96)
    ),
}


@pytest.mark.parametrize("name", list(GEOMETRY_VARIANTS))
def test_bore_is_hollow_with_the_configured_radius(name):
    cfg = GEOMETRY_VARIANTS[name]
    model, geom = build(cfg)
    R_bore = (cfg.part.diameter_mm + cfg.hole.clearance_mm) / 2e3
    assert geom.bore_radius == pytest.approx(R_bore, abs=1e-12)
    H, depth, c = geom.holder_top_z, geom.bore_depth, cfg.hole.chamfer_mm / 1e3
    floor_z = H - depth

    ring = _holder_boxes(model, "bore")
    assert len(ring) == cfg.hole.segments
    dist = np.array([_axis_distance(*b) for b in ring])
    # the ring's inscribed radius is the bore radius: every box touches the circle, none enters it
    np.testing.assert_allclose(dist, R_bore, atol=1e-8)
    # the wall spans the bore's depth (up to the chamfer)
    z_lo = min(b[0][2] - b[2][2] for b in ring)
    z_hi = max(b[0][2] + b[2][2] for b in ring)
    assert z_lo == pytest.approx(floor_z, abs=1e-8)
    assert z_hi == pytest.approx(H - c, abs=1e-8)

    # the ring is closed: every direction meets wall 1 mm behind the bore surface
    a = np.linspace(0, 2 * np.pi, 1440, endpoint=False)
    p_wall = np.column_stack(
        [
            (R_bore + 1e-3) * np.cos(a),
            (R_bore + 1e-3) * np.sin(a),
            np.full_like(a, floor_z + depth / 2),
        ]
    )
    assert np.all(_inside(p_wall, ring))

    # the floor's top is at the bore's depth
    fl = model.geom("bore_floor").id
    assert 2 * model.geom_size[fl][1] == pytest.approx(floor_z, abs=1e-8)
    assert model.geom_size[fl][0] > R_bore  # the floor covers the whole bore

    # hollow: a cylinder 1 µm inside the bore surface (a cone in the chamfer) meets no holder geom
    solid = (
        _holder_boxes(model, "bore")
        + _holder_boxes(model, "mouth")
        + _holder_boxes(model, "chamfer")
    )
    assert len(solid) == cfg.hole.segments * (3 if c > 0 else 1)
    z = np.linspace(floor_z + 1e-5, H + 2e-3, 200)
    r = np.where(z > H - c, R_bore + np.minimum(z - (H - c), c), R_bore) - 1e-6
    A, Z = np.meshgrid(np.linspace(0, 2 * np.pi, 360, endpoint=False), z)
    Rr = np.broadcast_to(r[:, None], A.shape)
    p_in = np.column_stack([(Rr * np.cos(A)).ravel(), (Rr * np.sin(A)).ravel(), Z.ravel()])
    assert not np.any(_inside(p_in, solid))
    if c > 0:
        # the chamfer's cone is really there: halfway up the chamfer, 0.1 mm outside the polygon
        # circumscribing the cone's section is solid in every direction
        zc = H - c / 2
        r_out = (R_bore + c / 2) / np.cos(np.pi / cfg.hole.segments) + 1e-4
        p_out = np.column_stack([r_out * np.cos(a), r_out * np.sin(a), np.full_like(a, zc)])
        assert np.all(_inside(p_out, solid))


def test_part_mesh_sides_sets_the_collision_mesh_and_is_checked():
    for sides in (48, 24):
        model, _ = build(CellConfig(camera=SMALL, part=PartConfig(mesh_sides=sides)))
        mesh = model.mesh("part").id
        assert model.mesh_vertnum[mesh] == 3 * sides  # n points on each of the three rims
        verts = model.mesh_vert[model.mesh_vertadr[mesh] : model.mesh_vertadr[mesh] + 3 * sides]
        radius = np.hypot(verts[:, 0], verts[:, 1])
        assert radius.max() == pytest.approx(0.010, abs=1e-9)  # the vertices lie on the rims
    for bad in (8, 200, 24.5):
        with pytest.raises(ConfigError, match="mesh_sides"):
            PartConfig(mesh_sides=bad)  # type: ignore[arg-type]
    # a simulation detail, not geometry the robot knows: a taught skill's cell hash ignores it
    assert cell_hash(CellConfig(part=PartConfig(mesh_sides=24))) == cell_hash(CellConfig())
