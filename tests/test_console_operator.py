"""The console operator answers requests without blocking, from a real pipe."""

from __future__ import annotations

import io
import os

from tendtree.sim.sim_robot import SimRobot
from tendtree.skills import operator as op
from tendtree.trees.console_operator import ConsoleOperator


def test_requests_poll_a_pipe_without_blocking():
    robot = SimRobot()
    r, w = os.pipe()
    with os.fdopen(r, "r") as rin, os.fdopen(w, "w") as win:
        out = io.StringIO()
        oper = ConsoleOperator(robot, stream_in=rin, stream_out=out)
        oper.request(op.DEFINE_GRASP)
        assert "cup sits centred" in out.getvalue()
        assert oper.grasp_pose() is None and not oper.done(op.DEFINE_GRASP)  # returns at once
        win.write("\n")
        win.flush()
        assert oper.done(op.DEFINE_GRASP)
        T = oper.grasp_pose()
        assert T is not None and abs(T[:3, 3] - robot.tcp_pose()[:3, 3]).max() < 1e-9
        oper.request(op.DEMONSTRATE)
        assert not oper.done(op.DEMONSTRATE)


def test_feedback_is_printed_for_the_person():
    robot = SimRobot()
    out = io.StringIO()
    oper = ConsoleOperator(robot, stream_in=io.StringIO(), stream_out=out)
    for message in op.FEEDBACK:
        oper.notify(message)
    lines = out.getvalue().splitlines()
    assert len(lines) == len(op.FEEDBACK)
    assert lines[0].startswith("--- Slow down") and "lost the part" in lines[1]
    assert lines[2].startswith("--- Resumed")
