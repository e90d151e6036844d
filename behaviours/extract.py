"""Pull a held part out of a bore in force mode, with a seal check and jam detection.

Blackboard: writes ``EXTRACTION`` (a dict: ``success``, ``reason`` ("" on success), ``rise_m``
(how far the TCP rose along the start pose's tool axis [m]), ``max_wrench_n`` (largest wrist
force [N]), ``time_s``, ``t_start``/``t_end`` (robot clock [s])), also when it fails or is
pre-empted. Reads nothing: it starts wherever the cup has just sealed on the part (a
:class:`~tendtree.behaviours.pick.Pick` with ``lift=False``).

Motion: UR force mode in the TCP frame at the start, the tool's x and y compliant with zero
force (the part follows the bore's axis instead of being dragged against its wall), z pulling
``pull_force_n`` back along the tool axis at no more than ``speed``, rotations held.

It succeeds once the TCP has risen ``distance_m`` (the bore depth plus a margin) with the part
still held. It fails, leaving force mode and the robot still, when

- the seal breaks (the part stays in the bore),
- the wrist force exceeds ``max_force_n`` (a hard jam),
- the TCP has not risen ``progress_m`` within ``jam_time_s`` (a jam: the part does not come),
- ``time_budget_s`` is used up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.force_settings import ForceModeSettings
from tendtree.skills.config_io import field
from tendtree.skills.robot import ForceModeCommand


@dataclass(frozen=True)
class ExtractConfig(ForceModeSettings):
    """Parameters of :class:`Extract`."""

    SECTION: ClassVar[str] = "extract"

    pull_force_n: float = field(
        12.0,
        "force pulling the part back along the tool axis [N] (well below the cup's pull-off force)",
        unit="N",
        positive=True,
        bounds=(0.0, 40.0),
    )
    distance_m: float = field(
        0.03,
        "the part is out once the TCP has risen this far [m] (the bore depth plus a margin)",
        unit="m",
        positive=True,
        bounds=(0.0, 0.2),
    )
    speed: float = field(
        0.02,
        "force-mode speed limit along the tool axis [m/s]",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.1),
    )
    lateral_speed: float = field(
        0.005,
        "force-mode speed limit of the compliant lateral axes [m/s]",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.05),
    )
    max_force_n: float = field(
        30.0,
        "a wrist force beyond this is a hard jam: stop at once [N]",
        unit="N",
        positive=True,
    )
    progress_m: float = field(
        0.001,
        "the TCP must rise at least this much every jam_time_s [m]",
        unit="m",
        positive=True,
    )
    jam_time_s: float = field(
        1.0,
        "time allowed without progress before the part counts as jammed [s]",
        unit="s",
        positive=True,
    )
    time_budget_s: float = field(5.0, "the leaf fails after this long [s]", unit="s", positive=True)

    def check(self) -> None:
        if self.max_force_n <= self.pull_force_n:
            raise self.error(
                "max_force_n",
                f"= {self.max_force_n!r} must exceed pull_force_n = {self.pull_force_n!r} N",
            )


class Extract(RobotLeaf):
    """Pull the held part out of its bore (see the module docstring).

    Args:
        config: extraction parameters.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: ExtractConfig | None = None,
        *,
        name: str = "Extract",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or ExtractConfig()
        self.writes(keys.EXTRACTION)
        self._T0 = np.eye(4)
        self._rise = 0.0
        self._max_f = 0.0
        self._progress = (0.0, 0.0)  # (rise [m], robot time [s]) of the last progress
        self._result: dict[str, Any] | None = None

    def command(self) -> ForceModeCommand:
        c = self.cfg
        rot = c.rotation_limit_rad
        return ForceModeCommand(
            task_frame=self._T0,
            selection=np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
            wrench=np.array([0.0, 0.0, -c.pull_force_n, 0.0, 0.0, 0.0]),
            limits=np.array([c.lateral_speed, c.lateral_speed, c.speed, rot, rot, rot]),
            damping=c.damping,
            gain_scaling=c.gain_scaling,
        )

    def start(self) -> None:
        r = self.robot
        self._T0 = r.tcp_pose()
        self._rise, self._max_f, self._result = 0.0, 0.0, None
        self._progress = (0.0, r.time)
        r.zero_ft()  # the cup has just sealed: the wrist reads the press of the pick
        r.force_mode(self.command())

    def step(self) -> Status:
        r, c = self.robot, self.cfg
        f = float(np.linalg.norm(r.wrench()[:3]))
        self._max_f = max(self._max_f, f)
        self._rise = float((self._T0[:3, 3] - r.tcp_pose()[:3, 3]) @ self._T0[:3, 2])
        if self._rise >= self._progress[0] + c.progress_m:
            self._progress = (self._rise, r.time)
        problem = None
        if not r.suction_sealed():
            problem = "the seal broke while pulling: the part stays in the bore"
        elif f > c.max_force_n:
            problem = f"jammed: |F| = {f:.1f} N exceeds {c.max_force_n:.0f} N while pulling"
        elif self._rise >= c.distance_m:
            self._result = self._record(True, "")
            return Status.SUCCESS
        elif r.time - self._progress[1] > c.jam_time_s:
            problem = (
                f"jammed: the part rose {self._rise * 1e3:.1f} mm and no further within "
                f"{c.jam_time_s:.1f} s pulling with {c.pull_force_n:.0f} N"
            )
        elif self.elapsed > c.time_budget_s:
            problem = (
                f"not out within {c.time_budget_s:.1f} s (rose {self._rise * 1e3:.1f} of "
                f"{c.distance_m * 1e3:.1f} mm)"
            )
        if problem is not None:
            self._result = self._record(False, problem)
            return self.fail(problem)
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        if self._robot is None:
            return
        self._robot.force_mode_stop()  # also stops the robot: it is left still
        if self._result is None:
            reason = "pre-empted" if new_status is Status.INVALID else f"ended {new_status.value}"
            self._result = self._record(False, reason)
        self.bb.set(keys.EXTRACTION, self._result)

    def _record(self, success: bool, reason: str) -> dict[str, Any]:
        t = self.robot.time
        return {
            "success": bool(success),
            "reason": reason,
            "rise_m": self._rise,
            "max_wrench_n": self._max_f,
            "time_s": t - self.t_start,
            "t_start": self.t_start,
            "t_end": t,
        }
