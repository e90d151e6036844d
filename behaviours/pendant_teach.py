"""Teach-pendant teaching (baseline 1 of the paper): the person jogs the held part to its final
place with rate commands and confirms; the TCP pose at the confirm is the DFP.

The leaf is the robot's side of PolyScope's jog buttons. Every tick it reads the button the
operator holds (:meth:`~tendtree.skills.operator_models.JogOperator.jog_command`), ramps the TCP
velocity towards that button's constant speed (``accel`` limited, like the controller's jog)
and streams the integrated set point with ``servo_tcp``. The robot is position controlled: a
part pressed onto the holder stays pressed while the person looks (the cup deforms). The
person confirms by completing :data:`~tendtree.skills.operator_models.PENDANT_TEACH`; the leaf
then holds still and writes

- ``BASE_T_DFP``: the TCP pose at the confirm, from the joint positions (the rigid nominal
  TCP, as the robot reports it; whatever the cup's deformation adds is in it), and
- ``CAM_T_OBJ``: the grasp frame seen from the camera while the robot carried the part, the
  TCP itself (``inv(tcp_T_cam)``), so that the recorded TCP path is the part's path.

On a real cell the same leaf runs with an operator whose ``jog_command`` comes from a jog
device and whose confirm is a key; it never knows who presses the buttons. The person's model
lives in :class:`tendtree.sim.operators.SimPendantOperator`.

Safety: a wrist force beyond ``force_limit_n`` stops the jog and fails the leaf (the protective
stop a UR raises at its force limit); so does a leaf that runs longer than ``timeout_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import TendtreeError
from tendtree.skills.operator_models import PENDANT_TEACH, JogOperator
from tendtree.skills.transforms import exp6, inv_T


@dataclass(frozen=True)
class PendantTeachConfig(Config):
    """Parameters of :class:`PendantTeach`."""

    accel: float = field(
        0.5,
        "jog acceleration of the TCP [m/s²] (rotation: [rad/s²] with the same number).",
        unit="rad/s²",
        bounds=(0.01, 10.0),
    )
    max_speed: float = field(
        0.25,
        "a jog faster than this is clipped [m/s].",
        unit="m/s",
        bounds=(0.001, 1.0),
    )
    force_limit_n: float = field(
        150.0,
        "wrist force that stops the jog (a protective stop) [N].",
        unit="N",
        bounds=(5.0, 500.0),
    )
    timeout_s: float = field(
        600.0,
        "the operator must confirm within this time [s] (robot clock).",
        unit="s",
        bounds=(1.0, 7200.0),
    )


class PendantTeach(RobotLeaf):
    """Jog by the operator's buttons until they confirm; writes BASE_T_DFP and CAM_T_OBJ.

    Args:
        config: jog parameters.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: PendantTeachConfig | None = None,
        *,
        name: str = "Teach pendant: jog and confirm",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or PendantTeachConfig()
        self.writes(keys.BASE_T_DFP, keys.CAM_T_OBJ)
        self._target = np.eye(4)
        self._v = np.zeros(6)
        self.presses = 0
        self._pressed = False

    def _jogger(self) -> JogOperator:
        op = self.operator
        if not isinstance(op, JogOperator):
            raise TendtreeError(f"{self.name}: the operator has no jog input (needs jog_command())")
        return op

    def start(self) -> None:
        self._jogger().request(PENDANT_TEACH)
        self._target = self.robot.tcp_pose()
        self._v = np.zeros(6)
        self.presses = 0
        self._pressed = False

    def step(self) -> Status:
        r = self.robot
        op = self._jogger()
        if op.done(PENDANT_TEACH):
            r.servo_tcp(self._target)
            self.bb.set(keys.BASE_T_DFP, r.tcp_pose())
            self.bb.set(keys.CAM_T_OBJ, inv_T(r.tcp_T_cam()))
            return Status.SUCCESS
        f = float(np.linalg.norm(r.wrench()[:3]))
        if f > self.cfg.force_limit_n:
            return self.fail(
                f"wrist force {f:.0f} N beyond the limit {self.cfg.force_limit_n:.0f} N "
                "(protective stop while jogging)"
            )
        if self.elapsed > self.cfg.timeout_s:
            return self.fail(f"the operator did not confirm within {self.cfg.timeout_s:.0f} s")
        cmd = op.jog_command()
        v_des = (
            np.zeros(6)
            if cmd is None
            else np.clip(cmd.twist(), -self.cfg.max_speed, self.cfg.max_speed)
        )
        if cmd is not None and not self._pressed:
            self.presses += 1
        self._pressed = cmd is not None
        dv = self.cfg.accel * r.period
        self._v += np.clip(v_des - self._v, -dv, dv)
        dt = r.period
        T = self._target.copy()
        T[:3, 3] += self._v[:3] * dt
        T[:3, :3] = exp6(np.r_[0.0, 0.0, 0.0, self._v[3:] * dt])[:3, :3] @ T[:3, :3]
        self._target = T
        r.servo_tcp(T)
        self.feedback_message = f"{self.presses} presses"
        return Status.RUNNING
