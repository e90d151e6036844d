"""The part is collided only with the bore pieces it can reach, and that leaves the contacts
exactly as they are with every piece: checked period by period while the part lands on the
rim, slides down the chamfer and is pressed onto the floor; the robot still collides with every
piece."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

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
    """Aligned (straight in), 1 mm (down the chamfer), 3 mm (on the rim, tilting)."""
    robot = SimRobot(SimCell(CellConfig()))
    cell = robot.cell
    bore = cell.bore_contacts
    part_T_tcp = grasp_part(robot)
    carry_above_holder(robot, part_T_tcp, tuple(1e-3 * np.array(offset_mm)))
    sync = robot.sync
    checked, narrowed, touched = [0], [0], [0]

    def checking_sync() -> None:
        sync()
        probe = copy.copy(cell.data)
        bore.update(probe)
        filtered = _contacts(cell.model, probe)
        reachable = bore.reachable()
        bore.reset()  # every piece collides with the part
        full = _contacts(cell.model, copy.copy(cell.data))
        assert filtered == full
        checked[0] += 1
        narrowed[0] += int(np.sum(~reachable))
        holder = cell.model.body("holder").id
        touched[0] += any(holder in cell.model.geom_bodyid[[c[0], c[1]]] for c in full)

    robot.sync = checking_sync
    press(robot, 10.0, 1.5)
    del robot.sync
    assert checked[0] > 700 and touched[0] > 150  # the part touched the holder
    assert narrowed[0] / checked[0] > 0.6 * len(bore.reachable())  # most pieces were left out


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
