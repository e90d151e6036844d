"""SimRobot's per-period arithmetic on Python floats gives the array form's numbers bit for bit:
the joint clip, force mode's admittance and the wrist reading (offset, noise, both filters, the
tare mean), each checked against the numpy expressions it replaced."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig, FTConfig
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.errors import ForceLimitError, KinematicsError
from tendtree.skills.robot import ForceModeCommand


@pytest.fixture(scope="module")
def robot():
    cfg = CellConfig(seed=11, ft=FTConfig(drift_n_per_s=0.3, latency_ms=4.0))
    with SimRobot(SimCell(cfg)) as r:
        yield r


def test_clip_step_equals_the_array_clip(robot):
    kin = robot.kinematics
    step_max = kin.qd_max * robot.period
    rng = np.random.default_rng(2)
    for _ in range(2000):
        robot._q_cmd = rng.uniform(kin.q_min, kin.q_max)
        # targets near, far, beyond the limits and exactly on them
        q = robot._q_cmd + rng.choice([1e-4, 1e-2, 10.0], 6) * rng.standard_normal(6)
        q[rng.random(6) < 0.1] = kin.q_max[0]
        x = np.minimum(np.maximum(q, kin.q_min), kin.q_max)
        expected = robot._q_cmd + np.minimum(np.maximum(x - robot._q_cmd, -step_max), step_max)
        got = robot._clip_step(q)
        assert got.dtype == float and np.array_equal(got, expected)
    robot.stop()


def test_force_mode_admittance_equals_the_array_form(robot):
    """One force-mode period's lagged velocity and offset from the array expressions."""
    robot.force_mode(
        ForceModeCommand(
            task_frame=robot.tcp_pose(),
            selection=np.array([1, 1, 1, 1, 0, 1.0]),
            wrench=np.array([3.0, -2.0, 4.0, 0.2, 0.0, -0.1]),
            limits=np.array([0.02, 0.001, 0.02, 0.3, 0.3, 0.05]),
            damping=0.05,
            gain_scaling=0.7,
        )
    )
    fm = robot._fm
    k = robot._fm_gain * fm.gain_scaling
    for _ in range(200):
        v0, off0 = np.array(robot._fm_v), np.array(robot._fm_offset)
        R = robot._fm_Rt @ robot.kinematics.fk(robot._q_cmd)[:3, :3]
        w_task = (np.array(robot._wrench_ctrl).reshape(2, 3) @ R.T).reshape(6)
        v = k * (fm.wrench - w_task)
        v_cmd = np.minimum(np.maximum(v, -fm.limits), fm.limits) * fm.selection
        v_exp = v0 + robot._fm_lag * (v_cmd - v0)
        off_exp = off0 + v_exp * robot.period
        robot.sync()
        assert np.array_equal(robot._fm_v, v_exp)
        assert np.array_equal(robot._fm_offset, off_exp)
    assert np.abs(robot._fm_offset[3:]).max() > 0.0  # the rotational path was taken
    robot.force_mode_stop()


def test_wrist_reading_equals_the_array_form(robot):
    """Offset, drift, noise, the reading's latency, both low-passes and the tare mean."""
    lp, lp_ctrl = robot._lp, robot._lp_ctrl
    for _ in range(600):  # more than one block of drawn noise
        if robot._noise_row == len(robot._noise_block):
            robot._update_wrench()  # draws a block; the next periods are compared
            continue
        state = [np.array(s) for s in (lp._s1, lp._s2, lp_ctrl._s1, lp_ctrl._s2)]
        tare0 = np.array(robot._tare_avg)
        fifo0 = [np.array(f) for f in robot._ft_fifo]
        noise = np.array(robot._noise_block[robot._noise_row])
        offset = robot._bias + (robot._drift + robot._drift_step) - robot._tare
        R_f = robot.cell.data.site_xmat[robot._flange_site].reshape(3, 3)
        w_tcp = robot._site_to_tcp @ robot.cell.wrist_raw() + robot._weight_to_tcp @ (
            robot._payload_weight @ R_f
        )
        noisy = (w_tcp + offset) + noise
        seen = fifo0[0] if fifo0 else noisy  # what the controller sees: the oldest reading
        expected = []
        for f, (s1, s2) in ((lp, state[:2]), (lp_ctrl, state[2:])):
            b0, b1, b2 = f.b
            y = b0 * seen + s1
            expected.append((y, b1 * seen - f._a1 * y + s2))
        robot._update_wrench()
        assert np.array_equal(robot._raw_tcp, w_tcp + offset)
        assert np.array_equal(robot.wrench(), expected[0][0])
        assert np.array_equal(robot._wrench_ctrl, expected[1][0])
        assert np.array_equal(lp._s1, expected[0][1])
        assert np.array_equal(lp_ctrl._s1, expected[1][1])
        assert np.array_equal(robot._tare_avg, tare0 + robot._tare_rate * (seen - tare0))
    assert robot._ft_delay == 2 and robot._drifting


def test_servo_command_equals_the_array_form():
    """ctrl = q* + (kv/kp)/dt · (q* − q*_prev), joint by joint, as the array expression."""
    with SimRobot(SimCell(CellConfig(seed=12))) as r:
        rng = np.random.default_rng(6)
        gain = r._kv_over_kp / r.period
        for _ in range(100):
            r.servo_joints(r.joint_positions() + rng.normal(0.0, 0.002, 6))
            expected = r._q_cmd + gain * (r._q_cmd - r._q_cmd_prev)
            r.sync()
            assert np.array_equal(r.cell.data.ctrl, expected)


@pytest.mark.parametrize(
    "bad", [[0.0] * 5, [0.0, 0.0, np.nan, 0.0, 0.0, 0.0], [0.0] * 5 + [np.inf], np.zeros((2, 6))]
)
def test_a_bad_joint_target_is_refused_and_leaves_the_command(bad):
    with SimRobot(SimCell(CellConfig(seed=13))) as r:
        before = r._q_cmd.copy()
        with pytest.raises(ValueError, match="6 finite joint positions"):
            r.servo_joints(np.array(bad, float))
        assert np.array_equal(r._q_cmd, before)


@pytest.mark.parametrize("entry", [np.nan, np.inf, -np.inf])
def test_a_pose_with_a_bad_entry_is_refused_and_leaves_the_command(entry):
    with SimRobot(SimCell(CellConfig(seed=13))) as r:
        before = r._q_cmd.copy()
        pose = r.tcp_pose()
        for i, j in ((0, 3), (2, 1), (3, 3)):
            bad = pose.copy()
            bad[i, j] = entry
            with pytest.raises(ValueError, match="finite 4x4 pose"):
                r.servo_tcp(bad)
            assert np.array_equal(r._q_cmd, before)
        r.servo_tcp(pose)  # the same pose, finite: taken
        try:  # finite entries whose sum overflows are not refused as non-finite
            with np.errstate(all="ignore"):
                r.servo_tcp(np.full((4, 4), 1e308))
        except (ValueError, KinematicsError) as e:
            assert "finite 4x4 pose" not in str(e)


def test_a_bad_pose_in_force_mode_is_refused_and_leaves_the_program_pose():
    with SimRobot(SimCell(CellConfig(seed=13))) as r:
        pose = r.tcp_pose()
        r.force_mode(
            ForceModeCommand(
                task_frame=pose,
                selection=np.array([0, 0, 1, 0, 0, 0.0]),
                wrench=np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]),
                limits=np.array([0.01, 0.01, 0.01, 0.1, 0.1, 0.1]),
                damping=0.05,
                gain_scaling=0.7,
            )
        )
        program = r._fm_program.copy()
        bad = pose.copy()
        bad[1, 3] = np.nan
        with pytest.raises(ValueError, match="finite 4x4 pose"):
            r.servo_tcp(bad)
        with pytest.raises(ValueError, match="finite 4x4 pose"):
            r.servo_tcp(pose[:3])
        assert np.array_equal(r._fm_program, program)
        moved = pose.copy()
        moved[0, 3] += 0.001
        r.servo_tcp(moved)  # a finite pose in force mode moves the program pose
        assert np.array_equal(r._fm_program, moved)


@pytest.mark.parametrize("field", ["task_frame", "selection", "wrench", "limits", "damping"])
def test_a_non_finite_force_mode_command_is_refused_and_the_running_one_kept(robot, field):
    good = ForceModeCommand(
        task_frame=robot.tcp_pose(),
        selection=np.array([0, 0, 1, 0, 0, 0.0]),
        wrench=np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]),
        limits=np.array([0.01, 0.01, 0.01, 0.1, 0.1, 0.1]),
        damping=0.05,
        gain_scaling=1.0,
    )
    robot.force_mode(good)
    running = robot._fm
    if field == "damping":
        bad: object = float("nan")
    else:
        bad = np.array(getattr(good, field), float)
        bad.flat[1] = np.inf if field == "limits" else np.nan
    with pytest.raises(ForceLimitError, match="must be finite"):
        robot.force_mode(dataclasses.replace(good, **{field: bad}))
    assert robot._fm is running  # the running command is untouched
    robot.sync()
    assert np.all(np.isfinite(robot.joint_positions())) and np.all(np.isfinite(robot.tcp_pose()))
    robot.force_mode_stop()
