"""The tool's inertial load estimated from the reported joint motion (skills/tool_inertia.py):
against a finite-difference second derivative of the centre of mass's path, and on the sim cell,
where accelerating the tool in free air reads as a push on the wrist sensor."""

from __future__ import annotations

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.filters import LowPass
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.tool_inertia import ToolInertia
from tendtree.skills.transforms import exp6, inv_T

HOME = np.array([-np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])


def test_the_estimate_is_the_mass_times_the_filtered_acceleration_of_the_centre_of_mass():
    kin = Kinematics()
    dt, m, com = 0.002, 0.3, np.array([0.01, -0.02, -0.04])
    inertia = ToolInertia(m, com, dt)
    lp = LowPass(9.37, dt, 3)
    amp, w = np.array([0.3, -0.2, 0.25, 0.4, -0.3, 0.5]), 2 * np.pi * 1.5  # [rad], [rad/s]
    pts, got, want = [], [], []
    for k in range(400):
        t = k * dt
        q = HOME + amp * np.sin(w * t)
        qd = amp * w * np.cos(w * t)
        got.append(inertia.update(kin, q, qd, t).copy())
        T = kin.fk(q)
        pts.append(T[:3, :3] @ com + T[:3, 3])
        if k >= 2:  # the centre of mass's acceleration by central differences of its path
            a = (pts[-1] - 2 * pts[-2] + pts[-3]) / dt**2
            want.append(m * lp(a))
    got_a, want_a = np.array(got[2:]), np.array(want)
    # the estimate differences velocities (one period later than the central difference)
    err = np.abs(got_a[50:] - want_a[50:]).max()
    assert err < 0.03 * np.abs(want_a[50:]).max()
    assert np.abs(want_a).max() > 1.0  # a real load: several m/s² at the tool
    assert inertia.update(kin, HOME, np.zeros(6), 0.0) is inertia.force  # time not advancing


def test_on_the_sim_cell_free_motion_reads_as_a_push_that_the_estimate_removes():
    with SimRobot(SimCell(CellConfig())) as robot:
        mass, com_flange = robot.payload()
        com_tcp = (inv_T(robot.kinematics.flange_T_tcp) @ np.r_[com_flange, 1.0])[:3]
        inertia = ToolInertia(mass, com_tcp, robot.period)
        robot.zero_ft()
        T0 = robot.tcp_pose()
        raw, compensated = [], []
        for axis, d in ((0, 0.12), (1, -0.10), (2, 0.08)):
            goal = T0 @ exp6(np.r_[np.eye(3)[axis] * d, 0.0, 0.0, 0.0])
            start, n = robot.tcp_pose(), 150  # 0.3 s: several m/s² at the tool
            for i in range(1, n + 1):
                s = 0.5 - 0.5 * np.cos(np.pi * i / n)
                target = start.copy()
                target[:3, 3] = start[:3, 3] + s * (goal[:3, 3] - start[:3, 3])
                robot.servo_tcp(target)
                robot.sync()
                push = -robot.tcp_pose()[:3, :3] @ robot.wrench()[:3]
                ma = inertia.update(
                    robot.kinematics, robot.joint_positions(), robot.joint_velocities(), robot.time
                )
                raw.append(np.linalg.norm(push))
                compensated.append(np.linalg.norm(push + ma))
        # accelerating the tool reads as a push of a few newtons (measured 5.3 N); the rigid
        # tool's m a is about half of it (3.0 N left: the cup's own dynamics are not modelled)
        assert max(raw) > 2.5
        assert max(compensated) < 0.7 * max(raw)
