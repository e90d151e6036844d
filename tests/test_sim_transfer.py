"""The cell parameters that matter for transfer: friction, damping, latencies, F/T drift."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig, ControlConfig, CupConfig, FTConfig, HoleConfig
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press
from tendtree.sim.sim_robot import SimRobot

QUIET = FTConfig(noise_n=0.0, bias_n=0.0, holder_noise_n=0.0)


def test_bore_and_cup_friction_are_the_contacts_friction():
    cfg = CellConfig(hole=HoleConfig(friction=0.9), cup=CupConfig(friction=0.7))
    robot = SimRobot(SimCell(cfg))
    m = robot.cell.model
    bore = [i for i in range(m.ngeom) if m.geom(i).name.startswith(("bore", "mouth", "chamfer"))]
    assert bore and all(m.geom_friction[i, 0] == pytest.approx(0.9) for i in bore)
    assert m.geom_friction[m.geom("cup_lip").id, 0] == pytest.approx(0.7)
    # pressed on the bore's floor, every part-holder contact carries the bore's friction,
    # not the larger of the two geoms' (the part's own is the scene default, 0.4)
    cfg = CellConfig(hole=HoleConfig(friction=0.2))
    robot = SimRobot(SimCell(cfg))
    carry_above_holder(robot, grasp_part(robot))
    press(robot, 10.0, 3.0)
    d, m = robot.cell.data, robot.cell.model
    part = m.geom("part").id
    holder = m.body("holder").id
    mu = [
        d.contact[i].friction[0]
        for i in range(d.ncon)
        if part in (d.contact[i].geom1, d.contact[i].geom2)
        and holder in (m.geom_bodyid[d.contact[i].geom1], m.geom_bodyid[d.contact[i].geom2])
    ]
    assert mu and np.allclose(mu, 0.2)
    assert robot.cell.seated_depth() > 0.9 * robot.cell.geometry.bore_depth


def test_cup_damping_reaches_the_bellows_joints():
    robot = SimRobot(SimCell(CellConfig(cup=CupConfig(axial_damping=25.0, bending_damping=0.4))))
    m = robot.cell.model
    axial = m.jnt_dofadr[m.joint("cup_axial").id]
    bend = m.jnt_dofadr[m.joint("cup_bend").id]
    assert m.dof_damping[axial] == pytest.approx(25.0)
    assert np.allclose(m.dof_damping[bend : bend + 3], 0.4)


def test_control_latency_delays_the_servo_command_by_whole_periods():
    late = SimRobot(SimCell(CellConfig(control=ControlConfig(latency_ms=6.0))))
    q0 = late.joint_positions()
    target = q0 + np.r_[0.002, 0, 0, 0, 0, 0]
    sent = late.servo_joints(target)
    ctrl = []
    for _ in range(5):
        late.sync()
        ctrl.append(late.cell.data.ctrl[0])
    # three periods of the old command, then the new one (a 6 ms delay at 2 ms)
    assert ctrl[0] == ctrl[1] == ctrl[2] == pytest.approx(q0[0], abs=1e-9)
    assert ctrl[3] > q0[0] + 1e-3 and sent[0] == pytest.approx(target[0])


def test_ft_latency_shows_the_controller_the_same_readings_later():
    """Under the position servo the physics is the same; the late reading is the prompt one
    four periods (8 ms) earlier (to rounding: the filter starts from a reset, not a history)."""
    now = SimRobot(SimCell(CellConfig(ft=QUIET)))
    late = SimRobot(SimCell(CellConfig(ft=QUIET.replace(latency_ms=8.0))))
    traces: list[list[np.ndarray]] = [[], []]
    for k in range(60):
        for robot, trace in zip((now, late), traces, strict=True):
            q = robot.joint_positions() + np.r_[0, 0, 0, 0, 0, 0.02 * np.sin(k / 5)]
            robot.servo_joints(q)
            robot.sync()
            trace.append(robot.wrench())
    a, b = np.array(traces[0]), np.array(traces[1])
    assert np.array_equal(now.joint_positions(), late.joint_positions())
    np.testing.assert_allclose(b[4:], a[:-4], rtol=0, atol=1e-12)
    assert np.abs(a[4:] - a[:-4]).max() > 1e-3  # the wrench changes: the test can fail


def test_ft_drift_grows_at_its_rate_and_a_tare_removes_it():
    robot = SimRobot(SimCell(CellConfig(ft=QUIET.replace(drift_n_per_s=0.5))))
    still = SimRobot(SimCell(CellConfig(ft=QUIET)))
    for r in (robot, still):
        r.zero_ft()
        for _ in range(500):  # 1 s
            r.sync()
    drift = robot.wrench()[:3] - still.wrench()[:3]
    # the low-pass lags a ramp by 1/(2π·9.37 Hz)·√2 ≈ 24 ms: 0.5 N/s x (1 - 0.024) s
    assert np.linalg.norm(drift) == pytest.approx(0.5 * (1 - 0.024), rel=0.02)
    for r in (robot, still):
        for _ in range(100):
            r.sync()
        r.zero_ft()
    # what is left is the drift during the tare's 0.1 s window less the filter's lag
    drift = robot.wrench()[:3] - still.wrench()[:3]
    assert np.linalg.norm(drift) == pytest.approx(0.5 * (0.1 - 0.024), abs=0.005)


def test_default_cell_builds_the_same_model_as_before_the_transfer_fields():
    """Friction 0.4 on the bore and the lip, damping 0.1 and 10: the scene default's values."""
    m = SimCell(CellConfig()).model
    assert np.allclose(m.geom_friction[:, 0], 0.4)
    dof = m.jnt_dofadr[m.joint("cup_axial").id]
    assert m.dof_damping[dof] == pytest.approx(10.0)
    assert isinstance(m, mujoco.MjModel)
