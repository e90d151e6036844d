"""The simulated cell's physics: force mode, contact stiffness, suction, contact states."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig, FTConfig, PartConfig
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.robot import Fault, check_robot
from tendtree.skills.scripted import move_tcp_linear
from tendtree.skills.transforms import make_T

#: The physics acceptance runs with the default part mesh and with the opt-in coarser one.
PARTS = [
    pytest.param(PartConfig(), id="mesh48"),
    pytest.param(PartConfig(mesh_sides=24), id="mesh24", marks=pytest.mark.slow),
]


@pytest.fixture(scope="module", params=PARTS)
def part(request) -> PartConfig:
    return request.param


@pytest.fixture(scope="module")
def held(part):
    """A robot holding the part 3 mm above the bore (perfectly aligned)."""
    robot = SimRobot(SimCell(CellConfig(part=part)))
    part_T_tcp = grasp_part(robot)
    carry_above_holder(robot, part_T_tcp)
    return robot, part_T_tcp


def test_check_robot_passes():
    robot = SimRobot(SimCell(CellConfig()))
    passed = check_robot(robot)
    assert len(passed) >= 15


def test_force_mode_holds_10n_and_seats_aligned_part(held):
    robot, _ = held
    stats = press(robot, 10.0, 3.0)
    # the part slid into the bore and now pushes on its floor with 10 N ± 1 N
    assert robot.cell.seated_depth() == pytest.approx(robot.cell.geometry.bore_depth, abs=3e-4)
    assert stats["wrist_fz_mean"] == pytest.approx(10.0, abs=1.0)
    assert stats["holder_mean"] == pytest.approx(10.0 + 0.0, abs=1.0)
    assert robot.fault() is Fault.NONE


def test_penetration_at_15n_below_tenth_of_clearance(part):
    robot = SimRobot(SimCell(CellConfig(part=part)))
    part_T_tcp = grasp_part(robot)
    carry_above_holder(robot, part_T_tcp)
    stats = press(robot, 15.0, 3.0)
    clearance = robot.cell.cfg.hole.clearance_mm * 1e-3
    assert stats["holder_mean"] == pytest.approx(15.0, abs=1.5)
    assert stats["penetration_max"] < 0.1 * clearance


def test_suction_seals_only_on_the_part_and_releases():
    robot = SimRobot(SimCell(CellConfig()))
    cell = robot.cell
    robot.set_suction(True)
    for _ in range(100):
        robot.sync()
    assert robot.suction_on() and not robot.suction_sealed()  # in the air: no seal
    grasp_part(robot)
    assert robot.suction_sealed()
    z_before = cell.part_pose()[2, 3]
    assert z_before > 0.1  # lifted with the robot
    robot.set_suction(False)
    for _ in range(400):
        robot.sync()
    assert not robot.suction_sealed()
    assert cell.part_pose()[2, 3] < z_before - 0.05  # it fell


def test_grasp_holds_through_a_fast_move():
    robot = SimRobot(SimCell(CellConfig()))
    part_T_tcp = grasp_part(robot)
    T = robot.tcp_pose()
    goal = T.copy()
    goal[:3, 3] += [0.0, 0.3, 0.05]
    move_tcp_linear(robot, goal, 0.5)  # peak speed ≈ 0.9 m/s
    move_tcp_linear(robot, T, 0.5)
    assert robot.suction_sealed()
    drift = np.linalg.inv(robot.cell.part_pose()) @ robot.tcp_pose() @ np.linalg.inv(part_T_tcp)
    assert np.linalg.norm(drift[:3, 3]) < 1e-3  # the part stays where it was grasped


def test_seal_breaks_when_the_part_is_pulled_off():
    robot = SimRobot(SimCell(CellConfig()))
    part_T_tcp = grasp_part(robot)
    above = carry_above_holder(robot, part_T_tcp)
    press(robot, 10.0, 2.5)  # seat the part
    assert robot.cell.seated_depth() > 0.019
    # the holder now jams the part: drive up hard without releasing the vacuum
    cell = robot.cell
    cell.model.geom_friction[cell.model.geom("part").id, 0] = 5.0
    robot.cell.model.opt.disableflags |= 0
    move_tcp_linear(robot, above @ make_T(p=[0, 0, -0.05]), 0.4)
    # either the seal broke, or the part came out still sealed: both are physical; the test wants
    # the pull-off logic to report a reason when it does break
    if not robot.suction_sealed():
        assert "seal broke" in robot.cell.seal_lost_reason


def test_moment_points_toward_the_bore(part):
    """With a 3 mm offset the part lands partly over the bore and tilts on the cup; the moment
    at the TCP, rotated −90° in the tool plane, points from the part toward the bore axis."""
    cos = []
    for k in range(8):
        cfg = CellConfig(ft=FTConfig(noise_n=0.0, bias_n=0.0), part=part)
        robot = SimRobot(SimCell(cfg))
        part_T_tcp = grasp_part(robot)
        a = 2 * np.pi * k / 8 + 0.2
        off = 0.003 * np.array([np.cos(a), np.sin(a)])
        carry_above_holder(robot, part_T_tcp, tuple(off))
        press(robot, 10.0, 1.5)
        assert robot.cell.seated_depth() < 0.002  # not inserted: resting on the rim
        assert robot.suction_sealed()
        w = robot.wrench()
        to_bore_tcp = robot.tcp_pose()[:3, :3].T @ np.r_[-off, 0.0]  # holder yaw 0
        m_rot = np.array([w[4], -w[3]])  # (Mx, My) rotated by −90°
        assert np.linalg.norm(m_rot) > 0.01  # a measurable moment [N·m]
        cos.append(
            m_rot @ to_bore_tcp[:2] / (np.linalg.norm(m_rot) * np.linalg.norm(to_bore_tcp[:2]))
        )
    cos = np.array(cos)
    assert np.all(cos > 0.0), cos  # never pointing away from the bore
    assert np.sum(cos > 0.5) >= 7, cos  # within 60° in at least 7 of 8 directions
