"""The part is collided only with the bore pieces it can reach, and that leaves the contacts
exactly as they are with every piece: checked period by period while the part lands on the
rim, slides down the chamfer and is pressed onto the floor; the robot still collides with every
piece."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from tendtree.sim.bore_contacts import KEEP_M, REACH_M
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press
from tendtree.sim.scene import ENV, FAR_FROM_PART, PART, ROBOT
from tendtree.sim.sim_robot import SimRobot


def _contacts(model: mujoco.MjModel, data: mujoco.MjData) -> list[tuple]:
    """Every contact of a position pass at ``data.qpos``: geoms, distance, point, frame."""
    mujoco.mj_fwdPosition(model, data)
    return [
        (c.geom1, c.geom2, c.dist, tuple(c.pos), tuple(c.frame))
        for c in (data.contact[i] for i in range(data.ncon))
    ]


def _collides(ct1: int, ca1: int, ct2: int, ca2: int) -> bool:
    """MuJoCo's contype/conaffinity rule."""
    return bool((ct1 & ca2) or (ct2 & ca1))


@pytest.mark.parametrize("offset_mm", [(0.0, 0.0), (0.6, 0.8), (-2.1, 2.1)])
def test_contacts_equal_those_with_every_piece(offset_mm):
    """Carried in from the pick place, then aligned (straight in), 1 mm off (down the
    chamfer), 3 mm off (on the rim, tilting): every period's contacts, made with the pieces
    the cell left in, are those of the same state with every piece in."""
    robot = SimRobot(SimCell(CellConfig()))
    cell = robot.cell
    bore = cell.bore_contacts
    pieces = bore._ids
    part_T_tcp = grasp_part(robot)
    every_piece = copy.copy(cell.model)
    holder = cell.model.body("holder").id
    sync = robot.sync
    checked, touching, left_out, retested = 0, 0, 0, 0

    def checking_sync() -> None:
        nonlocal checked, touching, left_out, retested
        before = copy.copy(cell.data)
        last_test = bore._tested
        every_piece.geom_contype[:] = cell.model.geom_contype  # the cup's state
        every_piece.geom_conaffinity[:] = cell.model.geom_conaffinity
        every_piece.geom_contype[pieces] = ENV
        every_piece.geom_conaffinity[pieces] = ROBOT | PART
        sync()  # the step collides as the cell narrowed it
        made = [
            (c.geom1, c.geom2, c.dist, tuple(c.pos), tuple(c.frame))
            for c in (cell.data.contact[i] for i in range(cell.data.ncon))
        ]
        assert made == _contacts(every_piece, before)
        checked += 1
        if any(holder in cell.model.geom_bodyid[[c[0], c[1]]] for c in made):
            touching += 1
            left_out += int(np.sum(~bore.reachable()))
            retested += bore._tested is not last_test

    robot.sync = checking_sync
    carry_above_holder(robot, part_T_tcp, tuple(1e-3 * np.array(offset_mm)))
    press(robot, 10.0, 1.5)
    del robot.sync
    assert checked > 2500 and touching > 150  # carried in from afar, then on the holder
    assert left_out / touching > 0.6 * len(pieces)  # most pieces were left out on the holder
    # the band of pieces kept colliding spares the test while the part slides (without it the
    # test was repeated at 412 of 569 such periods 1 mm off)
    assert retested <= 0.25 * touching


def test_the_robot_collides_with_every_piece_reachable_or_not():
    cell = SimCell(CellConfig())
    m = cell.model
    cup = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("cup").id]
    part = m.geom("part").id
    robot_states = [(int(m.geom_contype[g]), int(m.geom_conaffinity[g])) for g in cup]
    cell._cup_touches_part(False)  # sealed: the cup meets the environment only
    robot_states += [(int(m.geom_contype[g]), int(m.geom_conaffinity[g])) for g in cup]
    cell._cup_touches_part(True)
    link = m.geom("link6_c0").id
    robot_states.append((int(m.geom_contype[link]), int(m.geom_conaffinity[link])))
    part_state = (int(m.geom_contype[part]), int(m.geom_conaffinity[part]))
    for reachable, piece in ((True, (ENV, ROBOT | PART)), (False, (FAR_FROM_PART, ROBOT))):
        for state in robot_states:
            assert _collides(*state, *piece)
        assert _collides(*part_state, *piece) is reachable


def _array_form(bc, qpos: np.ndarray) -> tuple[np.ndarray, float]:
    """The separation test as array expressions (the reachable pieces, the smallest gap left)."""
    x0, y0, z0, w, x, y, z = qpos.tolist()
    s = 1.0 / (w * w + x * x + y * y + z * z)
    axis = [2 * (x * z + w * y) * s, 2 * (y * z - w * x) * s, 1 - 2 * (x * x + y * y) * s]
    p = (np.array([x0, y0, z0]) - bc._holder_p) @ bc._holder_R
    a = np.array(axis) @ bc._holder_R
    ua = bc._axes @ a
    lateral = np.sqrt(np.maximum(1.0 - ua * ua, 0.0))
    rz, rr = bc._rims[:, :1], bc._rims[:, 1:]
    support = bc._axes @ p + (rz * ua + rr * lateral).max(axis=0)
    gap_axes = (bc._low - support).reshape(-1, 2).max(axis=1)
    az = float(a[2])
    lowest = p[2] + float((rz[:, 0] * az - rr[:, 0] * np.sqrt(max(1.0 - az * az, 0.0))).min())
    gap = np.maximum(gap_axes, lowest - bc._top)
    reachable = gap <= KEEP_M
    return reachable, (float(gap[~reachable].min()) - REACH_M if not reachable.all() else 0.0)


def test_the_separation_test_gives_the_array_forms_pieces_and_gap_bit_for_bit():
    cell = SimCell(CellConfig(seed=0))
    bc, d = cell.bore_contacts, cell.data
    adr = bc._part_qpos
    rng = np.random.default_rng(3)
    reached = set()
    for i in range(600):  # in and over the bore, and just above its pieces; tilted a little
        q = np.zeros(7)
        if i % 2:
            p_h = [*rng.normal(0.0, 0.002, 2), rng.uniform(-0.02, 0.03)]
        else:
            r, phi = rng.uniform(0.0, 0.012), rng.uniform(0.0, 2 * np.pi)
            p_h = [r * np.cos(phi), r * np.sin(phi), bc._pieces_top + rng.uniform(-5e-4, 2e-3)]
        q[:3] = bc._holder_p + bc._holder_R @ p_h
        rv = rng.normal(0.0, 0.03, 3)
        angle = float(np.linalg.norm(rv))
        q[3], q[4:] = np.cos(angle / 2), np.sin(angle / 2) * rv / angle
        d.qpos[adr : adr + 7] = q
        bc._tested = ()  # test afresh at every pose
        bc.update(d)
        reachable, gap = _array_form(bc, q)
        assert np.array_equal(bc.reachable(), reachable) and bc._gap == gap
        reached.add(int(reachable.sum()))
    assert len(reached) > 10  # poses with few and with many pieces in reach
