"""Q_c queries decide exactly as asking coal about every robot~obstacle pair does: on thousands
of seeded random configurations, on random walks (where ``in_collision`` answers from its last
proof) and on configurations with the tool among the holder and the box walls."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tendtree.sim.config import CellConfig
from tendtree.sim.scene import build
from tendtree.skills import ur5e
from tendtree.skills.errors import KinematicsError
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.transforms import make_T, rot_x, rot_z


@pytest.fixture(scope="module")
def geometry():
    return build(CellConfig())[1]


def _kin(geometry) -> Kinematics:
    return Kinematics(geometry.flange_T_tcp, geometry.tool_capsules, geometry.obstacles)


def _coal_all_pairs(kin: Kinematics, q: np.ndarray) -> tuple[float, str]:
    """The reference: coal's distance of every pair, the first least one (on its own model)."""
    pin.updateGeometryPlacements(kin.model, kin.data, kin._geom, kin._gdata, q)
    pin.computeDistances(kin._geom, kin._gdata)
    dists = [r.min_distance for r in kin._gdata.distanceResults]
    k = int(np.argmin(dists))
    return float(dists[k]), "~".join(kin._pair_names[k])


def _near_obstacles(kin: Kinematics, geometry, n: int, seed: int) -> list[np.ndarray]:
    """Configurations with the tool down among the holder and the box walls: TCP 0-12 cm above
    the holder's top, anywhere inside the box, yaw and tilt random."""
    rng = np.random.default_rng(seed)
    holder = geometry.base_T_holder_believed
    q_seed = kin.ik(holder @ make_T(rot_x(np.pi), [0.0, 0.0, 0.3]), ur5e.HOME_Q)
    out: list[np.ndarray] = []
    while len(out) < n:
        p = [*rng.uniform(-0.08, 0.08, 2), geometry.holder_top_z + rng.uniform(0.0, 0.12)]
        tilt = make_T(rot_x(np.pi + rng.normal(0.0, 0.3)))
        yaw = make_T(rot_z(rng.uniform(-np.pi, np.pi)))
        try:
            out.append(kin.ik(holder @ make_T(p=p) @ yaw @ tilt, q_seed, max_iter=100))
        except KinematicsError:
            continue
    return out


def test_lever_arms_bound_the_motion_of_every_robot_point(geometry):
    kin = _kin(geometry)
    rng = np.random.default_rng(5)
    robot = kin._robot_geoms
    for _ in range(300):
        q0 = rng.uniform(-np.pi, np.pi, 6)
        q1 = q0 + rng.normal(0.0, 0.2, 6)
        moved = 0.0
        ends = []
        for q in (q0, q1):
            pin.updateGeometryPlacements(kin.model, kin.data, kin._geom, kin._gdata, q)
            ends.append([kin._gdata.oMg[g].homogeneous for g in robot])
        for g, (T0, T1) in enumerate(zip(*ends, strict=True)):
            shape = kin._geom.geometryObjects[robot[g]].geometry
            r, h = shape.radius, shape.halfLength
            # the shape's farthest points: its rims (and a capsule's tips), in the shape frame
            a = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
            rims = [[r * np.cos(t), r * np.sin(t), z, 1.0] for t in a for z in (-h, h)]
            tips = (
                [[0.0, 0.0, z, 1.0] for z in (-h - r, h + r)]
                if shape.__class__.__name__ == "Capsule"
                else []
            )
            pts = np.array(rims + tips)
            moved = max(moved, float(np.max(np.linalg.norm((pts @ (T1 - T0).T)[:, :3], axis=1))))
        assert moved <= kin._lever @ np.abs(q1 - q0) + 1e-12


def test_min_distance_is_coal_over_every_pair(geometry):
    kin, ref = _kin(geometry), _kin(geometry)
    rng = np.random.default_rng(11)
    for q in [*rng.uniform(-np.pi, np.pi, (2000, 6)), *_near_obstacles(kin, geometry, 300, 12)]:
        d, pair = kin.min_distance(q)
        d_ref, pair_ref = _coal_all_pairs(ref, q)
        # coal warm-starts GJK from the previous call: the same pair's distance varies by ~1e-7
        assert d == pytest.approx(d_ref, abs=2e-6)
        if pair != pair_ref:  # only a tie can name another pair
            assert kin.min_distance(q)[0] == pytest.approx(_coal_all_pairs(ref, q)[0], abs=2e-6)


@pytest.mark.parametrize("walk", ["uniform", "random_walk", "near_obstacles"])
def test_in_collision_decides_as_coal_over_every_pair(geometry, walk):
    kin, ref = _kin(geometry), _kin(geometry)
    rng = np.random.default_rng({"uniform": 1, "random_walk": 2, "near_obstacles": 3}[walk])
    if walk == "uniform":
        qs = list(rng.uniform(-np.pi, np.pi, (4000, 6)))
    elif walk == "random_walk":
        # small steps, as streamed commands make them, restarted anywhere every 100 steps
        qs, q = [], rng.uniform(-np.pi, np.pi, 6)
        for i in range(8000):
            q = rng.uniform(-np.pi, np.pi, 6) if i % 100 == 0 else q + rng.normal(0.0, 0.01, 6)
            qs.append(q)
    else:
        qs = []
        for q0 in _near_obstacles(kin, geometry, 40, 4):
            q = q0
            for _ in range(100):
                q = q + rng.normal(0.0, 0.001, 6)
                qs.append(q)
    margin = kin.safety_margin
    disagreements, colliding, near, proven = 0, 0, 0, 0
    for q in qs:
        d_ref = _coal_all_pairs(ref, q)[0]
        expected = d_ref < margin
        last = kin._checked_q
        disagreements += kin.in_collision(q) != expected
        proven += kin._checked_q is last  # answered from the last proof, without coal
        colliding += expected
        near += abs(d_ref - margin) < 0.02
    assert disagreements == 0
    if walk != "uniform":
        assert proven > len(qs) // 10  # the shortcut was exercised
    # the sample reaches both sides of the margin, and its neighbourhood
    assert 0 < colliding < len(qs)
    if walk == "near_obstacles":
        assert near > len(qs) // 4
