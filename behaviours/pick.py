"""Pick the part at the taught grasp pose with the suction cup.

Blackboard: reads ``BASE_T_DGP`` (the taught grasp pose, TCP frame, tool z into the part), or
the key given as ``target_key`` (``PART_GRASP``: re-picking where the part was left).

The leaf starts above the DGP (a :class:`~tendtree.behaviours.move_to_pose.MoveToPose` with a
tool offset brings it there) and runs four phases on the robot clock:

1. *descend*: switch the pump on and move straight along the tool axis to ``press_m`` past the
   DGP at no more than ``descend_speed`` (slow: the cup touches the part at the end);
2. *seal*: the descent stops as soon as the cup seals; if it has not sealed ``seal_timeout_s``
   after the descent ended, the leaf fails (and switches the pump off);
3. *lift*: straight back along the tool axis by ``lift_m``; a seal lost on the way fails;
4. success once the lift has arrived, still sealed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.motion import TcpLine
from tendtree.skills.config_io import Config, field
from tendtree.skills.transforms import make_T


@dataclass(frozen=True)
class PickConfig(Config):
    """Parameters of :class:`Pick`."""

    SECTION: ClassVar[str] = "pick"

    standoff_m: float = field(
        0.01,
        "the approach stops this far above the DGP along the tool axis [m] (used by the tree's "
        "approach move; the leaf descends from wherever it starts).",
        unit="m",
        positive=True,
    )
    press_m: float = field(
        0.001,
        "the descent ends this far past the DGP (into the part) [m]; the compliant cup takes it "
        "up.",
        unit="m",
        bounds=(0.0, 0.01),
    )
    descend_speed: float = field(
        0.015,
        "peak TCP speed of the descent [m/s] (contacts at <= 10-20 mm/s).",
        unit="m/s",
        bounds=(0.0, 0.02),
        positive=True,
    )
    seal_timeout_s: float = field(
        0.5,
        "time allowed for the seal after the descent ended [s] (robot clock).",
        unit="s",
        positive=True,
    )
    lift_m: float = field(
        0.05,
        "lift along the tool axis after sealing [m].",
        unit="m",
        positive=True,
    )
    lift_speed: float = field(0.1, "peak TCP speed of the lift [m/s].", unit="m/s", positive=True)


class Pick(RobotLeaf):
    """Descend onto the part at the DGP, seal the cup within a timeout, lift.

    Args:
        config: pick parameters.
        target_key: the blackboard key of the grasp pose (``BASE_T_DGP``; taking a seated part
            out of its holder grasps it at ``BASE_T_DFP``; ``PART_GRASP``: where an insertion
            or a placing left the part).
        lift: lift after sealing (False: succeed as soon as the cup holds, still pressing; an
            :class:`~tendtree.behaviours.extract.Extract` then pulls the part out).
        seal_key: write the TCP pose at the seal under this key, unless the key already holds
            a pose (``BASE_T_SEATED``: the first seal on the seated part measures where the bore
            is; later picks take the part from wherever a search left it).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: PickConfig | None = None,
        *,
        target_key: str = keys.BASE_T_DGP,
        lift: bool = True,
        seal_key: str | None = None,
        name: str = "Pick",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or PickConfig()
        self.target_key, self.lift, self.seal_key = target_key, bool(lift), seal_key
        self.reads(target_key)
        if seal_key is not None:
            self.reads(seal_key)
            self.writes(seal_key)
        self._phase = "descend"
        self._line: TcpLine | None = None
        self._t_phase = 0.0

    def sealed_at(self, base_T_tcp: np.ndarray) -> None:
        """Called once, with the TCP pose, when the cup has sealed on the part (a hook); writes
        it under ``seal_key`` if that is given and empty."""
        if self.seal_key is None:
            return
        try:
            known = self.bb.get(self.seal_key) is not None
        except KeyError:
            known = False
        if not known:
            self.bb.set(self.seal_key, np.array(base_T_tcp, float))

    def _begin(self, phase: str, line: TcpLine | None) -> None:
        self._phase, self._line, self._t_phase = phase, line, self.robot.time

    def start(self) -> None:
        dgp = np.asarray(self.bb.get(self.target_key), float)
        self.robot.set_suction(True)
        goal = dgp @ make_T(p=[0.0, 0.0, self.cfg.press_m])
        self._begin("descend", TcpLine(self.robot.tcp_pose(), goal, self.cfg.descend_speed))

    def step(self) -> Status:
        r = self.robot
        t = r.time - self._t_phase
        if self._phase in ("descend", "seal"):
            if r.suction_sealed():  # stop pressing as soon as the cup holds
                T = r.tcp_pose()
                self.sealed_at(T)
                if not self.lift:
                    r.servo_tcp(T)
                    return Status.SUCCESS
                lift = TcpLine(T, T @ make_T(p=[0.0, 0.0, -self.cfg.lift_m]), self.cfg.lift_speed)
                self._begin("lift", lift)
                return Status.RUNNING
            if self._phase == "descend":
                assert self._line is not None
                r.servo_tcp(self._line.pose(t))
                if self._line.finished(t):
                    self._begin("seal", None)
                return Status.RUNNING
            if t > self.cfg.seal_timeout_s:
                r.set_suction(False)
                return self.fail(
                    f"no seal within {self.cfg.seal_timeout_s:.2f} s at the grasp pose "
                    f"(pressed {self.cfg.press_m * 1e3:.1f} mm past the DGP): part missing or "
                    "grasp pose wrong"
                )
            return Status.RUNNING
        assert self._line is not None  # lift
        if not r.suction_sealed():
            return self.fail("the seal was lost while lifting the part")
        r.servo_tcp(self._line.pose(t))
        return Status.SUCCESS if self._line.finished(t) else Status.RUNNING
