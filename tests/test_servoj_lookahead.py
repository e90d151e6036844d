"""The simulated controller's servoJ smooths an uneven target stream as UR's lookahead does: a
cycle without a new target goes on at the stream's rate (at most LOOKAHEAD_CYCLES), so the servo
sees an even ramp instead of a stop and a double step; a stream that ends is held."""

from __future__ import annotations

import numpy as np

from tendtree.sim.ursim.control_script import LOOKAHEAD_CYCLES
from tendtree.sim.ursim.controller import URController
from tendtree.sim.ursim.kinematic_arm import KinematicArm
from tendtree.skills.ur.codes import ScriptCommand


def _servoj(ctl: URController, q: np.ndarray) -> None:
    """One servoJ input package, as ur_rtde writes it."""
    values = {"input_int_register_0": int(ScriptCommand.SERVOJ)}
    values |= {f"input_double_register_{i}": float(v) for i, v in enumerate(q)}
    ctl.board.write_inputs(values)


def test_a_missed_cycle_is_bridged_at_the_streams_rate_and_an_ended_stream_is_held() -> None:
    arm = KinematicArm()
    ctl = URController(arm)  # servers built, not started: the cycle is stepped by hand
    ctl.program_running = True
    ctl.control_script.load()
    q0 = arm.joint_positions()
    step = np.r_[1e-3, -5e-4, 0.0, 0.0, 2e-4, 0.0]  # [rad] per package
    sent = []
    k = 0
    for cycle in range(12):
        if cycle not in (5, 8):  # the client's package for these cycles comes one cycle late
            k += 1
            _servoj(ctl, q0 + k * step)
        if cycle in (6, 9):  # ... together with the next one: the controller sees the newest
            k += 1
            _servoj(ctl, q0 + k * step)
        ctl.cycle()
        sent.append(ctl.control_script.servo_target.copy())
    steps = np.diff(np.array(sent), axis=0)
    np.testing.assert_allclose(steps, np.tile(step, (len(steps), 1)), atol=1e-12)  # even
    # the stream ends: LOOKAHEAD_CYCLES more steps, then the target holds
    last = sent[-1]
    for _ in range(LOOKAHEAD_CYCLES + 5):
        ctl.cycle()
    np.testing.assert_allclose(
        ctl.control_script.servo_target, last + LOOKAHEAD_CYCLES * step, atol=1e-12
    )
