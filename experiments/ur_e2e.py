"""The teaching and tending trees end to end through the real ur_rtde client.

The simulated UR controller (:mod:`tendtree.sim.ursim`) runs the MuJoCo cell in its own process
at 500 Hz wall-clock; :class:`~tendtree.skills.ur.robot.URRobot` drives it over RTDE on loopback
exactly as it drives a real UR5e, the eye-in-hand camera arrives as MJPEG, and the simulated
person (grasp definition, demonstration, release) answers through the dashboard's ``sim`` side
channel (:class:`~tendtree.sim.ursim.remote_operator.RemoteOperator`). Ground truth (part pose,
seated depth, holder force) is read back from the controller's cell the same way.

Each call starts a fresh controller process for its cell, connects, runs one tree and always
disconnects and kills the process, also on errors::

    res = teach_via_ursim(cell_cfg, out_dir="skills/peg")
    trial = tend_via_ursim(res.skill, cell_cfg, "spiral")

Everything is paced by the controller: a 25 s teaching episode takes at least 25 s of wall time.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.behaviours.namespace import clear_namespace
from tendtree.experiments.teach_sim import TeachResult, marker_of_cell
from tendtree.experiments.teaching_metrics import TeachingTruth, teaching_metrics
from tendtree.experiments.tend_sim import TrialResult, judge, trial_fields
from tendtree.experiments.ursim_session import (
    UrsimOptions,
    idle_speed,
    session_metrics,
    ursim_session,
)
from tendtree.sim.cell_identity import skill_metadata
from tendtree.sim.config import CellConfig
from tendtree.sim.scene import build
from tendtree.sim.stations import PRIMARY_STATION
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError
from tendtree.skills.ibvs import IbvsConfig
from tendtree.skills.robot import Fault
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.trees.runner import run_tree
from tendtree.trees.structure import SLOT_ATTR
from tendtree.trees.teaching import TeachingConfig, hold_before_captures, teaching_tree
from tendtree.trees.tending import TendingConfig, tending_tree


@dataclass(frozen=True)
class FaultInjection(Config):
    """A fault the controller raises during the insertion (through the dashboard)."""

    request: str = field(
        "sim protective_stop injected collision during the insertion",
        "the dashboard request, e.g. 'sim protective_stop collision' (starts with 'sim ')",
    )
    after_insert_s: float = field(
        0.3, "robot time after the insertion leaf started [s]", unit="s", bounds=(0.0, None)
    )

    def check(self) -> None:
        if not self.request.startswith("sim "):
            raise self.error("request", f"= {self.request!r} does not start with 'sim '")


def ursim_teaching_config() -> TeachingConfig:
    """Teaching parameters for this path: twice the IBVS following gains of SimRobot's.

    Measured on a shared 2-core machine: the tree's client loop runs about 25 % slower than the
    controller's wall-clock physics (ticks overrun the 2 ms period), so the joint velocities IBVS
    integrates per period move the arm slower than the demonstrator's hand, and the camera frames
    arrive tens of ms late. With the default gains (6 / 2.5) the marker leaves the view after
    ~2 s of the demonstration (error growing to 70 px); with 12 / 6 teaching succeeds with a
    peak error of ~27 px.
    """
    return TeachingConfig(
        follow=IbvsFollowConfig(
            ibvs=IbvsConfig(
                gain_zero=12.0,
                gain_inf=6.0,
                gain_slope=60.0,
                max_linear_speed=0.25,
                max_angular_speed=1.0,
            )
        )
    )


def teach_via_ursim(
    cell_cfg: CellConfig,
    *,
    out_dir: str | Path | None = None,
    config: TeachingConfig | None = None,
    namespace: str = "/teach_ur",
    timeout_s: float = 240.0,
    options: UrsimOptions | None = None,
    camera_settle_s: float = 0.25,
) -> TeachResult:
    """Teach the cell's task through ur_rtde and the simulated controller.

    Metrics: :func:`~tendtree.experiments.teaching_metrics.teaching_metrics`, as for
    :func:`tendtree.experiments.teach_sim.teach_in_sim` (the robot's contact force is the
    controller cell's ground truth, as the holder's), plus the wall time, the
    controller's own clock (``cell_time_s``), loop overruns on both sides and the operator's
    dashboard round trips.

    Args:
        cell_cfg: the cell the controller simulates.
        out_dir: save the taught skill there (atomically).
        config: teaching parameters; default :func:`ursim_teaching_config`.
        namespace: blackboard namespace of the episode (unset afterwards).
        timeout_s: robot-clock budget [s].
        options: how the controller is started.
        camera_settle_s: hold still this long before RF1 and RF2 [s]
            (:class:`~tendtree.behaviours.hold_for_camera.HoldForCamera`).
    """
    w0 = time.monotonic()
    with ursim_session(cell_cfg, options) as s:
        robot = s.robot
        truth0 = s.truth()
        robot.zero_ft()
        s.operator.dashboard.request("sim reset_max_force")
        root = teaching_tree(
            marker_of_cell(cell_cfg),
            config=config or ursim_teaching_config(),
            out_dir=out_dir,
            namespace=namespace,
            metadata=skill_metadata(cell_cfg, PRIMARY_STATION)
            | {"backend": "ur_rtde 1.6.5 / ursim"},
        )
        if camera_settle_s > 0 and isinstance(root, py_trees.composites.Sequence):
            hold_before_captures(root, camera_settle_s, namespace)
        follower = next(n for n in root.iterate() if getattr(n, SLOT_ATTR, None) == "follow")
        wrist_max = [0.0]

        def measure(_tree: py_trees.trees.BehaviourTree, r: Any) -> None:
            if follower.status is Status.RUNNING:
                wrist_max[0] = max(wrist_max[0], float(np.linalg.norm(r.wrench()[:3])))

        try:
            run = run_tree(
                root,
                robot,
                timeout_s=timeout_s,
                namespace=namespace,
                setup_kwargs={"operator": s.operator},
                post_tick=[measure],
            )
        finally:
            clear_namespace(namespace)
        truth1 = s.truth()
        metrics = session_metrics(s, truth0, truth1, w0)
        skill = run.blackboard.get(keys.TAUGHT_SKILL) if run.success else None
        truth = TeachingTruth(
            part_at_pick=truth0["part_pose"],
            part_after=truth1["part_pose"],
            seated_part=truth1["seated_part_pose"],
            max_wrist_reading_n=wrist_max[0],
            max_robot_contact_force_n=float(truth1["max_robot_contact_force_n"]),
            max_holder_force_n=float(truth1["max_holder_force_n"]),
        )
        metrics |= {"method": "ibvs", "seed": int(cell_cfg.seed)}
        metrics |= teaching_metrics(run, skill, truth, robot.kinematics)
    metrics["wall_time_s"] = time.monotonic() - w0
    return TeachResult(run, skill, metrics)


# --- tending -----------------------------------------------------------------------------
@dataclass
class URTrialResult(TrialResult):
    """A tending episode through ur_rtde: :class:`~tendtree.experiments.tend_sim.TrialResult`
    (ground truth from the controller's cell; no holder-force curve) plus the real-time figures.

    Attributes:
        wall_time_s: wall time of the whole call (controller start to shutdown) [s].
        cell_time_s: the controller's physics time during the episode [s].
        client_overruns: control periods the tree's tick took longer than 1.5 periods.
        controller_overruns: controller cycles that started more than a period late.
        fault_injected_at_s: robot time of the injected fault, NaN without one [s].
        fault_detected_after_s: robot time from the injection to ``robot.fault()`` [s].
        tree_failed_after_s: robot time from the injection to the tree's FAILURE [s].
        fault_wall_after_s: wall time from the injection to the tree's FAILURE [s].
        stopped_joint_speed: largest joint speed 0-100 ms after the episode ended [rad/s].
        safety_mode: the controller's safety mode at the end.
    """

    wall_time_s: float = math.nan
    cell_time_s: float = math.nan
    client_overruns: int = 0
    controller_overruns: int = 0
    fault_injected_at_s: float = math.nan
    fault_detected_after_s: float = math.nan
    tree_failed_after_s: float = math.nan
    fault_wall_after_s: float = math.nan
    stopped_joint_speed: float = math.nan
    safety_mode: str = ""


def _insertion_leaf(root: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
    slots = [n for n in root.iterate() if getattr(n, SLOT_ATTR, None) == "insertion"]
    if len(slots) != 1:
        raise ConfigError(f"expected one insertion slot in the tree, found {len(slots)}")
    return slots[0]


def tend_via_ursim(
    skill: TaughtSkill,
    cell_cfg: CellConfig,
    insertion: str | py_trees.behaviour.Behaviour = "spiral",
    *,
    namespace: str = "/tend_ur",
    timeout_s: float = 120.0,
    options: UrsimOptions | None = None,
    fault: FaultInjection | None = None,
    **cfgs: Any,
) -> URTrialResult:
    """Tend once through ur_rtde and the simulated controller, judged by the cell's truth.

    The same tree and success criterion as :func:`tendtree.experiments.tend_sim.tend_in_sim`; the
    camera is not used (the stream is off). With ``fault``, the controller raises it while the
    insertion runs and the result holds the latencies (robot clock and wall) and the joint
    speed after the stop.

    Args:
        skill: the taught skill.
        cell_cfg: the cell (``base_error.offset_mm`` displaces the holder, unknown to the robot).
        insertion: "spiral", "rrrl", "none" or a leaf built with ``namespace``.
        namespace: blackboard namespace of the episode (unset afterwards).
        timeout_s: robot-clock budget [s].
        options: how the controller is started.
        fault: a fault to inject during the insertion.
        **cfgs: options of :func:`tendtree.trees.tending.tending_tree`.
    """
    w0 = time.monotonic()
    geometry = build(cell_cfg)[1]
    depth = geometry.bore_depth
    if "config" not in cfgs and "insert" not in cfgs:
        cfgs["insert"] = InsertionConfig(bore_depth_m=depth)
    cfg = cfgs.pop("config", None) or TendingConfig.from_kwargs(**cfgs)
    root = tending_tree(skill, insertion, namespace=namespace, config=cfg)
    leaf = _insertion_leaf(root)
    ev: dict[str, float] = {}
    with ursim_session(cell_cfg, options, camera=False) as s:
        robot = s.robot
        truth0 = s.truth()
        s.operator.dashboard.request("sim reset_max_force")

        def watch_fault(tree: py_trees.trees.BehaviourTree, r: Any) -> None:
            if fault is None:
                return
            if "inject" not in ev:
                started = getattr(leaf, "t_start", None)
                if (
                    leaf.status is Status.RUNNING
                    and started is not None
                    and r.time - started >= fault.after_insert_s
                ):
                    reply = s.operator.dashboard.request(fault.request)
                    if reply.startswith(("unknown", "error")):
                        raise ConfigError(f"fault request {fault.request!r} refused: {reply}")
                    ev["inject"], ev["inject_wall"] = r.time, time.monotonic()
                return
            if "detect" not in ev and r.fault() is not Fault.NONE:
                ev["detect"] = r.time
            if "fail" not in ev and tree.root.status is Status.FAILURE:
                ev["fail"], ev["fail_wall"] = r.time, time.monotonic()

        try:
            run = run_tree(
                root, robot, timeout_s=timeout_s, namespace=namespace, post_tick=[watch_fault]
            )
        finally:
            clear_namespace(namespace)
        stopped = idle_speed(robot)
        truth1 = s.truth()
        sm = session_metrics(s, truth0, truth1, w0)
    seated = float(truth1["seated_depth_m"])
    released = not truth1["suction_on"] and not truth1["sealed"]
    t_inj = ev.get("inject", math.nan)
    return URTrialResult(
        **trial_fields(run, cell_cfg, insertion),
        success=judge(
            seated,
            float(truth1["offset_from_bore_m"]),
            released,
            cfg.insert.success_fraction * depth,
        ),
        seated_depth_m=seated,
        released=released,
        max_holder_force_n=float(truth1["max_holder_force_n"]),
        wall_time_s=time.monotonic() - w0,
        cell_time_s=sm["cell_time_s"],
        client_overruns=sm["client_overruns"],
        controller_overruns=sm["controller_overruns"],
        fault_injected_at_s=t_inj,
        fault_detected_after_s=ev.get("detect", math.nan) - t_inj,
        tree_failed_after_s=ev.get("fail", math.nan) - t_inj,
        fault_wall_after_s=ev.get("fail_wall", math.nan) - ev.get("inject_wall", math.nan),
        stopped_joint_speed=stopped,
        safety_mode=str(truth1["safety_mode"]),
    )


def trial_summary(trial: TrialResult) -> dict[str, Any]:
    """JSON-native fields of a trial of either backend (no force curve)."""
    d = dataclasses.asdict(trial)
    d.pop("force_t", None)
    d.pop("force_n", None)
    return d
