"""Move the TCP to a pose from the blackboard, jerk-limited in joint space (ruckig, online)."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.errors import KinematicsError
from tendtree.skills.replay import JointReplay, ReplayLimits
from tendtree.skills.transforms import make_T


class MoveToPose(RobotLeaf):
    """Go to ``pose_key`` displaced by ``tool_offset`` [m] along the tool axes (negative z: back
    along the tool, i.e. up for a tool pointing down), and optionally write the pose reached.

    The joint goal is the IK solution seeded at the current configuration; the motion is a
    straight joint-space line checked against Q_c and the joint limits at every step.

    Args:
        pose_key: blackboard key of the base_T_tcp target.
        tool_offset: (x, y, z) displacement in the target's tool frame [m].
        write_key: where to write the pose reached (e.g. the DVSP), or None.
        speed_scale: fraction of the UR5e joint limits used.
        tolerance: success when the TCP is this close to the goal and the robot is still [m].
    """

    def __init__(
        self,
        pose_key: str,
        *,
        tool_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        write_key: str | None = None,
        speed_scale: float = 0.3,
        tolerance: float = 2e-4,
        timeout_s: float = 30.0,
        name: str | None = None,
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name or f"Move to {pose_key}", namespace)
        self.pose_key, self.tool_offset, self.write_key = pose_key, tool_offset, write_key
        self.speed_scale, self.tolerance, self.timeout_s = speed_scale, tolerance, timeout_s
        self.reads(pose_key)
        if write_key:
            self.writes(write_key)
        self._replay: JointReplay | None = None
        self._goal = np.eye(4)

    def start(self) -> None:
        kin = self.robot.kinematics
        self._goal = np.asarray(self.bb.get(self.pose_key), float) @ make_T(
            p=list(self.tool_offset)
        )
        q0 = self.robot.joint_positions()
        try:
            q_goal = kin.ik(self._goal, q0)
        except KinematicsError as e:
            raise KinematicsError(f"target unreachable: {e}") from e
        if not kin.admissible(q_goal):
            raise KinematicsError("target configuration collides with the cell or violates limits")
        limits = ReplayLimits(speed_scale=self.speed_scale)
        self._replay = JointReplay(q_goal[None, :], self.robot.period, limits, kin=kin)
        self._replay.start(q0)

    def step(self) -> Status:
        assert self._replay is not None
        if not self._replay.done:
            q, _, _ = self._replay.step()
            self.robot.servo_joints(q)
            return Status.RUNNING
        self.robot.servo_joints(self._replay.waypoints[-1])
        T = self.robot.tcp_pose()
        if (
            np.linalg.norm(T[:3, 3] - self._goal[:3, 3]) < self.tolerance
            and np.max(np.abs(self.robot.joint_velocities())) < 1e-3
        ):
            if self.write_key:
                self.bb.set(self.write_key, T)
            return Status.SUCCESS
        if self.elapsed > self.timeout_s:
            return self.fail(f"did not settle within {self.tolerance * 1e3:.1f} mm of the goal")
        return Status.RUNNING
