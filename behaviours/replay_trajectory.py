"""Carry the picked part along the taught path to the pre-insertion pose above the DFP.

Blackboard: reads ``TAUGHT_SKILL`` (its trajectory and hand-eye/relative pose) and
``BASE_T_DFP``; writes ``PRE_INSERT`` (the pose reached, the insertion's start) and ``REPLAY``
(statistics: ``duration_s``, ``demo_duration_s``, ``ratio``, ``n_waypoints``, ``end_error_m``,
``max_deviation_m``, ``planning_samples``).

What is replayed. The recorded trajectory is the robot's TCP while it followed the object by
IBVS at the relative pose of eq. (2), so the object (grasp) frame along the demonstration is
``base_T_tcp(t) · tcp_T_cam · cam_T_obj`` (eq. (3) at every sample; its last sample is the DFP).
With the part picked at the DGP, moving the TCP along these poses carries the part along the
demonstrated path. :func:`grasp_path` cuts that path to what tending needs:

- it starts at the first sample as high above the DGP as the TCP is now (after the pick's lift:
  the demonstration's lift off the table is not replayed downward again);
- it ends at the last sample still ``cut_margin_m`` above the pre-insertion height over the DFP
  (the demonstrator's descent into the bore is left to the insertion leaf), followed by the
  pre-insertion pose ``base_T_dfp · Trans(0, 0, -pre_insert_m)`` (along the tool axis).

The poses are turned into joints by IK seeded along the path, reduced to a few collision-free
waypoints with :func:`tendtree.skills.waypoints.simplify` (the robot's kinematics holds the
cell's obstacles), and replayed with :class:`tendtree.skills.replay.JointReplay`: one ruckig
update per tick, within the velocity/acceleration/jerk limits, joint limits and Q_c checked on
every command. The plan is computed once when the leaf starts, with the robot at rest after the
pick (tens of milliseconds).

Success: the replay finished and the TCP settled within ``end_tolerance_m`` of the
pre-insertion pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import KinematicsError
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.replay import JointReplay, ReplayLimits
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.skills.transforms import make_T
from tendtree.skills.waypoints import simplify


@dataclass(frozen=True)
class ReplayConfig(Config):
    """Parameters of :class:`ReplayTrajectory`."""

    SECTION: ClassVar[str] = "replay"

    limits: ReplayLimits = field(default_factory=ReplayLimits)
    pre_insert_m: float = field(
        0.025,
        "TCP distance above the DFP along the tool axis where insertion starts [m] (bore depth "
        "plus an approach gap).",
        unit="m",
        positive=True,
    )
    cut_margin_m: float = field(
        0.01,
        "the taught path is left this far above the pre-insertion height [m].",
        unit="m",
        bounds=(0.0, None),
    )
    sample_dt: float = field(
        0.04,
        "the demonstration is resampled at this period before IK [s].",
        unit="s",
        positive=True,
    )
    tol_m: float = field(
        0.005,
        "waypoint simplification tolerance on the TCP path [m].",
        unit="m",
        positive=True,
    )
    tol_rad: float = field(
        float(np.radians(2.0)),
        "simplification tolerance on the TCP orientation [rad].",
        unit="rad",
        positive=True,
    )
    blend_radius: float = field(
        0.02,
        "corner blend radius of the replay [rad] (joint-space norm).",
        unit="rad",
        bounds=(0.0, None),
    )
    end_tolerance_m: float = field(
        5e-4,
        "success when the TCP is this close to the pre-insertion pose [m].",
        unit="m",
        positive=True,
    )
    settle_timeout_s: float = field(
        1.0,
        "time allowed to settle after the replay ended [s].",
        unit="s",
        positive=True,
    )


def grasp_path(
    skill: TaughtSkill,
    base_T_dfp: np.ndarray,
    base_T_tcp_now: np.ndarray,
    cfg: ReplayConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """The part's taught path as TCP poses for the tending robot, cut as the module explains.

    Args:
        skill: the taught skill (trajectory, hand-eye, relative pose, DGP).
        base_T_dfp: the DFP to go above (4, 4) (usually ``skill.base_T_dfp``).
        base_T_tcp_now: the TCP pose now, holding the part (4, 4).
        cfg: replay parameters.

    Returns:
        TCP poses (K, 4, 4) along the path, then the pre-insertion pose (4, 4) (not in the K).

    Raises:
        KinematicsError: the path never rises to the current height, or never above the
            pre-insertion height.
    """
    traj = skill.trajectory
    # resample by time: the recording's 500 Hz holds the demonstrator's tremor
    keep = np.searchsorted(traj.t, np.arange(traj.t[0], traj.t[-1], cfg.sample_dt))
    keep = np.unique(np.append(keep, len(traj) - 1))
    rec_T_grasp = skill.tcp_T_cam @ skill.cam_T_obj
    poses = traj.base_T_tcp[keep] @ rec_T_grasp  # (K, 4, 4)
    p = poses[:, :3, 3]
    dgp = skill.base_T_dgp
    h_pick = (p - dgp[:3, 3]) @ -dgp[:3, 2]
    h_now = float((base_T_tcp_now[:3, 3] - dgp[:3, 3]) @ -dgp[:3, 2])
    high = np.flatnonzero(h_pick >= h_now - 1e-3)
    if high.size == 0:
        raise KinematicsError(
            f"the taught path never rises {h_now * 1e3:.0f} mm above the grasp pose (the pick's "
            "lift): lower PickConfig.lift_m"
        )
    first = int(high[0])
    pre = np.asarray(base_T_dfp, float) @ make_T(p=[0.0, 0.0, -cfg.pre_insert_m])
    h_dfp = (p - base_T_dfp[:3, 3]) @ -base_T_dfp[:3, 2]
    above = np.flatnonzero(h_dfp[first:] >= cfg.pre_insert_m + cfg.cut_margin_m)
    if above.size == 0:
        raise KinematicsError(
            "the taught path never passes above the pre-insertion pose after the lift"
        )
    last = first + int(above[-1])
    return poses[first : last + 1], pre


def joint_path(kin: Kinematics, q_now: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """IK of ``poses`` (K, 4, 4) seeded along the path from ``q_now``; returns (K + 1, 6) [rad]
    starting with ``q_now``.

    Raises:
        KinematicsError: a pose is unreachable from its predecessor's branch.
    """
    qs = [np.asarray(q_now, float)]
    for k, T in enumerate(poses):
        try:
            qs.append(kin.ik(T, qs[-1]))
        except KinematicsError as e:
            raise KinematicsError(f"taught path sample {k} is unreachable: {e}") from e
    return np.array(qs)


class ReplayTrajectory(RobotLeaf):
    """Replay the taught path from the pick to the pre-insertion pose (see module docstring).

    Args:
        config: replay parameters.
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: ReplayConfig | None = None,
        *,
        name: str = "Replay trajectory",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.cfg = config or ReplayConfig()
        self.reads(keys.TAUGHT_SKILL, keys.BASE_T_DFP)
        self.writes(keys.PRE_INSERT, keys.REPLAY)
        self._replay: JointReplay | None = None
        self._pre = np.eye(4)
        self._stats: dict[str, float] = {}
        self._t_done: float | None = None

    def start(self) -> None:
        r = self.robot
        skill: TaughtSkill = self.bb.get(keys.TAUGHT_SKILL)
        dfp = np.asarray(self.bb.get(keys.BASE_T_DFP), float)
        kin = r.kinematics
        q_now = r.joint_positions()
        poses, self._pre = grasp_path(skill, dfp, r.tcp_pose(), self.cfg)
        q_path = joint_path(kin, q_now, np.concatenate([poses, self._pre[None]]))
        simple = simplify(q_path, kin, self.cfg.tol_m, self.cfg.tol_rad, stride=1)
        self._replay = JointReplay(
            simple.waypoints, r.period, self.cfg.limits, blend_radius=self.cfg.blend_radius, kin=kin
        )
        self._replay.start(q_now)
        self._t_done = None
        t = skill.trajectory.t
        self._stats = {
            "demo_duration_s": float(t[-1] - t[0]),
            "n_waypoints": int(len(simple.waypoints)),
            "max_deviation_m": float(simple.max_deviation_m),
            "planning_samples": int(len(q_path)),
        }

    def step(self) -> Status:
        assert self._replay is not None
        r = self.robot
        rep = self._replay
        if not rep.done:
            q, _, _ = rep.step()
            r.servo_joints(q)
            if rep.done:
                self._t_done = r.time
                self._stats["duration_s"] = rep.time
                self._stats["ratio"] = rep.time / max(self._stats["demo_duration_s"], 1e-9)
            return Status.RUNNING
        r.servo_joints(rep.waypoints[-1])
        err = float(np.linalg.norm(r.tcp_pose()[:3, 3] - self._pre[:3, 3]))
        if err < self.cfg.end_tolerance_m and np.max(np.abs(r.joint_velocities())) < 2e-3:
            self._stats["end_error_m"] = err
            self._stats["settle_s"] = r.time - (self._t_done or r.time)
            self.bb.set(keys.REPLAY, dict(self._stats))
            self.bb.set(keys.PRE_INSERT, self._pre.copy())
            return Status.SUCCESS
        if self._t_done is not None and r.time - self._t_done > self.cfg.settle_timeout_s:
            return self.fail(
                f"did not settle within {self.cfg.end_tolerance_m * 1e3:.1f} mm of the "
                f"pre-insertion pose ({err * 1e3:.2f} mm after {self.cfg.settle_timeout_s:.1f} s)"
            )
        return Status.RUNNING
