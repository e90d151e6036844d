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
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import RobotLeaf
from tendtree.behaviours.capture_reference import CaptureReference
from tendtree.behaviours.force_guard import ForceGuard
from tendtree.behaviours.ibvs_follow import IbvsFollowConfig
from tendtree.behaviours.insertion import InsertionConfig
from tendtree.sim.config import CellConfig
from tendtree.sim.scene import CellGeometry, build
from tendtree.sim.ursim.process import UR_PORTS, UrsimProcess, port_free
from tendtree.sim.ursim.remote_operator import DashboardClient, RemoteOperator
from tendtree.skills.errors import ConfigError, RobotFaultError
from tendtree.skills.ibvs import IbvsConfig
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import Fault
from tendtree.skills.taught_skill import TaughtSkill
from tendtree.skills.transforms import T_to_pose, inv_T, pose_error
from tendtree.skills.ur.config import CameraConfig as URCameraConfig
from tendtree.skills.ur.config import ConnectionConfig, ToolConfig, URConfig
from tendtree.skills.ur.robot import URRobot
from tendtree.trees.runner import RunResult, run_tree
from tendtree.trees.teach_sim import TeachResult, cell_summary
from tendtree.trees.teaching import TeachingConfig, marker_of_cell, teaching_tree
from tendtree.trees.tending import _IN_BORE_M, TendingConfig, TrialResult, tending_tree

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class UrsimOptions:
    """How the simulated controller is started for an episode.

    Attributes:
        camera_port: MJPEG camera port (a free local port).
        startup_timeout_s: longest wait for the controller to listen [s].
        port_wait_s: wait this long for UR's ports to become free (another controller on the
            host) before giving up [s].
        force_limit_n: the controller's protective-stop force limit [N].
        unlock_delay_s: protective-stop unlock delay [s].
        stall_timeout_s: the backend's RTDE stall detection [s] (UR's range 0.01-0.09; the
            widest by default: the simulated loop is not real-time on a shared machine).
        priority: nice value of the controller's process group (its loop, servers and camera
            renderer) and of this process's threads during the episode; negative values (root
            only) keep the 500 Hz loops on time on a busy machine, as a real controller and a
            real-time client run with real-time priority.
            None leaves it alone; without the permission it is left alone with a warning.
        extra_args: further command-line options of ``python -m tendtree.sim.ursim``.
    """

    camera_port: int = 8765
    startup_timeout_s: float = 90.0
    port_wait_s: float = 60.0
    force_limit_n: float = 150.0
    unlock_delay_s: float = 5.0
    stall_timeout_s: float = 0.09
    priority: int | None = -10
    extra_args: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not 0 < self.camera_port < 65536:
            raise ConfigError(f"camera_port must be a TCP port, got {self.camera_port!r}")
        if self.camera_port in UR_PORTS:
            raise ConfigError(f"camera_port {self.camera_port} is one of UR's ports {UR_PORTS}")
        if not self.startup_timeout_s > 0 or not self.port_wait_s >= 0:
            raise ConfigError("startup_timeout_s must be > 0 and port_wait_s >= 0 [s]")


@dataclass(frozen=True)
class FaultInjection:
    """A fault the controller raises during the insertion (through the dashboard).

    Attributes:
        request: the dashboard request, e.g. ``"sim protective_stop collision"``.
        after_insert_s: robot time after the insertion leaf started [s].
    """

    request: str = "sim protective_stop injected collision during the insertion"
    after_insert_s: float = 0.3

    def __post_init__(self) -> None:
        if not self.request.startswith("sim "):
            raise ConfigError(f"a fault request starts with 'sim ', got {self.request!r}")
        if not self.after_insert_s >= 0:
            raise ConfigError(f"after_insert_s must be >= 0 [s], got {self.after_insert_s!r}")


@dataclass
class Session:
    """A running controller with a connected backend and the remote operator."""

    sim: UrsimProcess
    robot: URRobot
    operator: RemoteOperator
    geometry: CellGeometry

    def truth(self) -> dict[str, Any]:
        """The cell's ground truth (``sim truth``), poses as (4, 4) arrays."""
        reply = self.operator.dashboard.request("sim truth")
        try:
            d = json.loads(reply)
        except ValueError as e:
            raise RobotFaultError(f"unexpected 'sim truth' reply {reply[:80]!r}") from e
        for k in ("part_pose", "seated_part_pose"):
            d[k] = np.array(d[k], dtype=float)
        return d


def ur_config_for_cell(
    cell_cfg: CellConfig,
    info: dict[str, Any],
    *,
    camera: bool = True,
    stall_timeout_s: float = 0.08,
) -> URConfig:
    """Backend configuration for the simulated controller: loopback, the cell's TCP and camera."""
    tcp = tuple(float(v) for v in T_to_pose(build(cell_cfg)[1].flange_T_tcp))
    return URConfig(
        connection=ConnectionConfig(host="127.0.0.1", stall_timeout_s=stall_timeout_s),
        tool=ToolConfig(tcp_offset=tcp),  # type: ignore[arg-type]
        camera=URCameraConfig(
            source=info.get("camera_url") or "0",
            calibration=info.get("calibration") or "none",
            enabled=camera,
        ),
    )


def _wait_for_ports(wait_s: float) -> None:
    deadline = time.monotonic() + wait_s
    while True:
        busy = [p for p in UR_PORTS if not port_free(p)]
        if not busy:
            return
        if time.monotonic() >= deadline:
            raise RobotFaultError(
                f"UR ports {busy} stay in use on 127.0.0.1 (another simulated controller is "
                f"running); waited {wait_s:.0f} s"
            )
        time.sleep(0.5)


@contextmanager
def ursim_session(
    cell_cfg: CellConfig, options: UrsimOptions | None = None, *, camera: bool = True
) -> Iterator[Session]:
    """Start the controller on ``cell_cfg``, connect a URRobot and the remote operator; on exit
    disconnect both and kill the process (always, also on errors).

    The backend's kinematic model carries the cell's obstacles and tool capsules (where the
    robot believes them), as SimRobot's does, so IBVS runs under the same collision constraints.
    """
    opt = options or UrsimOptions()
    geometry = build(cell_cfg)[1]
    with (
        tempfile.TemporaryDirectory(prefix="tendtree_ursim_") as tmp,
        _client_priority(opt.priority),
    ):
        cell_path = Path(tmp) / "cell.toml"
        cell_path.write_text(cell_cfg.to_toml())
        args = [
            "--cell",
            str(cell_path),
            "--force-limit",
            str(opt.force_limit_n),
            "--unlock-delay",
            str(opt.unlock_delay_s),
            "--camera-port",
            str(opt.camera_port if camera else 0),
            *opt.extra_args,
        ]
        _wait_for_ports(opt.port_wait_s)
        sim = UrsimProcess(args, startup_timeout=opt.startup_timeout_s)
        robot: URRobot | None = None
        operator: RemoteOperator | None = None
        try:
            sim.start()
            if opt.priority is not None:
                _renice(sim, opt.priority)
            kin = Kinematics(geometry.flange_T_tcp, geometry.tool_capsules, geometry.obstacles)
            cfg = ur_config_for_cell(
                cell_cfg, sim.info, camera=camera, stall_timeout_s=opt.stall_timeout_s
            )
            robot = URRobot(cfg, kinematics=kin).connect()
            r = robot
            dash = DashboardClient("127.0.0.1", int(sim.info["dashboard_port"])).connect()
            operator = RemoteOperator(dash, clock=lambda: r.time)
            yield Session(sim, robot, operator, geometry)
        finally:
            if operator is not None:
                operator.close()
            if robot is not None:
                robot.disconnect()
            sim.stop()


@contextmanager
def _client_priority(nice: int | None) -> Iterator[None]:
    """Run this process's threads (the tree, ur_rtde's receive thread, the camera grabber) at
    ``nice`` for the episode, then put every thread back to the value the process had."""
    if nice is None:
        yield
        return
    before = os.getpriority(os.PRIO_PROCESS, 0)

    def set_all(value: int) -> None:
        for tid in os.listdir("/proc/self/task"):
            try:
                os.setpriority(os.PRIO_PROCESS, int(tid), value)
            except (PermissionError, ProcessLookupError, OSError):
                pass

    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except PermissionError as e:
        log.warning("cannot raise the client's priority to %d: %s", nice, e)
        yield
        return
    set_all(nice)
    try:
        yield
    finally:
        set_all(before)


def _renice(sim: UrsimProcess, nice: int) -> None:
    """Give the controller's whole process group (every thread) the nice value ``nice``."""
    assert sim.proc is not None
    try:
        os.setpriority(os.PRIO_PGRP, os.getpgid(sim.proc.pid), nice)
    except (PermissionError, ProcessLookupError) as e:
        log.warning("cannot set the simulated controller's priority to %d: %s", nice, e)


def _idle_speed(robot: URRobot, periods: int = 50) -> float:
    """Largest joint speed over the next ``periods`` control periods [rad/s]."""
    top = 0.0
    for _ in range(periods):
        robot.sync()
        top = max(top, float(np.max(np.abs(robot.joint_velocities()))))
    return top


# --- teaching ----------------------------------------------------------------------------
class HoldForCamera(RobotLeaf):
    """Hold still for ``duration_s`` of robot time so the next camera frame shows the robot at
    rest (the MJPEG path delivers frames tens of ms late; without this, RF1 is a frame from the
    move up to the DVSP and IBVS chases a wrong reference).

    Args:
        duration_s: how long to wait [s]; longer than the camera's latency plus one frame.
    """

    moves = False

    def __init__(
        self,
        duration_s: float,
        *,
        name: str = "Hold for a fresh frame",
        namespace: str = "/teach_ur",
    ) -> None:
        super().__init__(name, namespace)
        if not duration_s >= 0.0:
            raise ConfigError(f"duration_s must be >= 0 [s], got {duration_s!r}")
        self.duration_s = float(duration_s)

    def step(self) -> Status:
        return Status.SUCCESS if self.elapsed + 1e-9 >= self.duration_s else Status.RUNNING


def hold_before_captures(
    root: py_trees.composites.Sequence, duration_s: float, namespace: str
) -> py_trees.composites.Sequence:
    """Insert a :class:`HoldForCamera` before every reference capture of a teaching tree."""
    for i, child in reversed(list(enumerate(root.children))):
        if isinstance(child, CaptureReference):
            root.insert_child(
                HoldForCamera(
                    duration_s, name=f"Hold for {child.name[8:]} frame", namespace=namespace
                ),
                i,
            )
    return root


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

    Metrics as :func:`tendtree.trees.teach_sim.teach_in_sim` (DFP error against the cell's
    ground truth, teach time on the robot clock, IBVS residual, forces), plus the wall time, the
    controller's own clock (``cell_time_s``), loop overruns on both sides and the operator's
    dashboard round trips.

    Args:
        cell_cfg: the cell the controller simulates.
        out_dir: save the taught skill there (atomically).
        config: teaching parameters; default :func:`ursim_teaching_config`.
        namespace: blackboard namespace of the episode (unset afterwards).
        timeout_s: robot-clock budget [s].
        options: how the controller is started.
        camera_settle_s: hold still this long before RF1 and RF2 [s] (see HoldForCamera).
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
            metadata={"cell": cell_summary(cell_cfg), "backend": "ur_rtde 1.6.5 / ursim"},
        )
        if camera_settle_s > 0 and isinstance(root, py_trees.composites.Sequence):
            hold_before_captures(root, camera_settle_s, namespace)
        wrist_max = [0.0]

        def tick(_tree: py_trees.trees.BehaviourTree, r: Any) -> None:
            wrist_max[0] = max(wrist_max[0], float(np.linalg.norm(r.wrench()[:3])))

        try:
            run = run_tree(
                root,
                robot,
                timeout_s=timeout_s,
                namespace=namespace,
                setup_kwargs={"operator": s.operator},
                on_tick=tick,
            )
        finally:
            _unset_namespace(namespace)
        truth1 = s.truth()
        metrics = _session_metrics(s, truth0, truth1, w0)
        skill = run.blackboard.get(keys.TAUGHT_SKILL) if run.success else None
        metrics |= _teach_metrics(
            run, skill, truth0["part_pose"], truth1["part_pose"], robot.kinematics
        )
        metrics |= {
            "max_wrist_reading_n": wrist_max[0],
            "max_holder_force_n": float(truth1["max_holder_force_n"]),
            "max_contact_force_n": float(truth1["max_holder_force_n"]),
        }
    metrics["wall_time_s"] = time.monotonic() - w0
    return TeachResult(run, skill, metrics)


def _session_metrics(
    s: Session, truth0: dict[str, Any], truth1: dict[str, Any], w0: float
) -> dict[str, Any]:
    return {
        "cell_time_s": float(truth1["time"] - truth0["time"]),
        "controller_overruns": int(truth1["overruns"] - truth0["overruns"]),
        "client_overruns": int(s.robot.overruns),
        "dashboard_round_trips": s.operator.round_trips,
        "max_dashboard_round_trip_ms": s.operator.max_round_trip_s * 1e3,
        "episode_wall_s": time.monotonic() - w0,
    }


def _teach_metrics(
    run: RunResult,
    skill: TaughtSkill | None,
    part_at_pick: np.ndarray,
    part_now: np.ndarray,
    kin: Kinematics,
) -> dict[str, Any]:
    m: dict[str, Any] = {"success": run.success, "reason": run.reason, "run_time_s": run.duration_s}
    hist = run.blackboard.get(keys.IBVS_HISTORY)
    if hist:
        m["ibvs_final_error_px"] = float(hist[-1][1])
        m["ibvs_max_error_px"] = float(max(h[1] for h in hist))
    if skill is None:
        return m
    # ground truth: where the TCP must be to hold the part as grasped at the DGP, where it lies
    true_dfp = part_now @ inv_T(part_at_pick) @ skill.base_T_dgp
    dp, da = pose_error(skill.base_T_dfp, true_dfp)
    traj = skill.trajectory
    m |= {
        "teach_time_s": float(skill.timestamps["rf2"] - skill.timestamps["rf1"]),
        "demonstration_s": float(traj.t[-1] - traj.t[0]),
        "dfp_error_mm": dp * 1e3,
        "dfp_error_deg": float(np.degrees(da)),
        "dfp_error_xyz_mm": ((skill.base_T_dfp[:3, 3] - true_dfp[:3, 3]) * 1e3).tolist(),
        "ibvs_final_error_px": float(
            np.sqrt(np.mean(np.sum((skill.rf2_corners - skill.rf1_corners) ** 2, axis=1)))
        ),
        "samples": int(len(traj.t)),
        "collision_free": bool(all(not kin.in_collision(q) for q in traj.q[::10])),
        "within_limits": bool(all(kin.within_limits(q) for q in traj.q)),
    }
    if run.blackboard.get(keys.SKILL_DIR):
        m["skill_dir"] = run.blackboard[keys.SKILL_DIR]
    return m


# --- tending -----------------------------------------------------------------------------
@dataclass
class URTrialResult(TrialResult):
    """A tending episode through ur_rtde: :class:`~tendtree.trees.tending.TrialResult` (ground
    truth from the controller's cell; no holder-force curve) plus the real-time figures.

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
    guards = [n for n in root.iterate() if isinstance(n, ForceGuard)]
    if len(guards) != 1:
        raise ConfigError(f"expected one force guard around the insertion, found {len(guards)}")
    return guards[0].decorated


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

    The same tree and success criterion as :func:`tendtree.trees.tending.tend_in_sim`; the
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

        def on_tick(tree: py_trees.trees.BehaviourTree, r: Any) -> None:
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
            run = run_tree(root, robot, timeout_s=timeout_s, namespace=namespace, on_tick=on_tick)
        finally:
            _unset_namespace(namespace)
        stopped = _idle_speed(robot)
        truth1 = s.truth()
        sm = _session_metrics(s, truth0, truth1, w0)
    bb = run.blackboard
    ins = bb.get(keys.INSERTION) or {}
    seated = float(truth1["seated_depth_m"])
    released = not truth1["suction_on"] and not truth1["sealed"]
    name = insertion if isinstance(insertion, str) else type(insertion).__name__
    t_inj = ev.get("inject", math.nan)
    return URTrialResult(
        success=bool(
            seated >= cfg.insert.success_fraction * depth
            and truth1["offset_from_bore_m"] < _IN_BORE_M
            and released
        ),
        seated_depth_m=seated,
        released=released,
        tree_success=run.success,
        reason=run.reason,
        insertion=name,
        max_holder_force_n=float(truth1["max_holder_force_n"]),
        max_wrist_force_n=float(ins.get("max_wrench_n", math.nan)),
        insert_time_s=float(ins.get("time_s", math.nan)),
        episode_time_s=run.duration_s,
        guard_tripped=str(bb.get(keys.GUARD_TRIPPED, "") or ""),
        offset_mm=(
            float(cell_cfg.base_error.offset_mm[0]),
            float(cell_cfg.base_error.offset_mm[1]),
        ),
        seed=int(cell_cfg.seed),
        replay=dict(bb.get(keys.REPLAY) or {}),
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


def _unset_namespace(namespace: str) -> None:
    storage = py_trees.blackboard.Blackboard.storage
    prefix = namespace.rstrip("/") + "/"
    for k in [k for k in storage if k.startswith(prefix)]:
        del storage[k]


__all__ = [
    "FaultInjection",
    "HoldForCamera",
    "Session",
    "URTrialResult",
    "UrsimOptions",
    "teach_via_ursim",
    "tend_via_ursim",
    "trial_summary",
    "ur_config_for_cell",
    "hold_before_captures",
    "ursim_session",
    "ursim_teaching_config",
]
