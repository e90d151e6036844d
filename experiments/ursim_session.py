"""A simulated UR controller process for one episode, with a connected ur_rtde backend.

The simulated UR controller (:mod:`tendtree.sim.ursim`) runs the MuJoCo cell in its own process
at 500 Hz wall-clock; :class:`~tendtree.skills.ur.robot.URRobot` drives it over RTDE on loopback
exactly as it drives a real UR5e, and the simulated person answers through the dashboard's
``sim`` side channel (:class:`~tendtree.sim.ursim.remote_operator.RemoteOperator`).
:func:`ursim_session` starts the process, connects both, and always disconnects and kills the
process, also on errors.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.sim.config import CellConfig
from tendtree.sim.scene import CellGeometry, build
from tendtree.sim.sim_robot import tool_payload
from tendtree.sim.ursim.process import UR_PORTS, UrsimProcess, port_free
from tendtree.sim.ursim.remote_operator import DashboardClient, RemoteOperator
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import RobotFaultError
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.transforms import T_to_pose
from tendtree.skills.ur.config import CameraConfig as URCameraConfig
from tendtree.skills.ur.config import ConnectionConfig, ToolConfig, URConfig
from tendtree.skills.ur.robot import URRobot

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class UrsimOptions(Config):
    """How the simulated controller is started for an episode."""

    camera_port: int = field(
        8765, "MJPEG camera port (a free local port, none of UR's)", bounds=(1, 65535)
    )
    startup_timeout_s: float = field(
        90.0, "longest wait for the controller to listen [s]", unit="s", positive=True
    )
    port_wait_s: float = field(
        60.0,
        "wait this long for UR's ports to become free (another controller on the host) before "
        "giving up [s]",
        unit="s",
        bounds=(0.0, None),
    )
    force_limit_n: float = field(
        150.0, "the controller's protective-stop force limit [N]", unit="N", positive=True
    )
    unlock_delay_s: float = field(
        5.0, "protective-stop unlock delay [s]", unit="s", bounds=(0.0, None)
    )
    stall_timeout_s: float = field(
        0.09,
        "the backend's RTDE stall detection [s] (UR's range 0.01-0.09; the widest by default: "
        "the simulated loop is not real-time on a shared machine)",
        unit="s",
        bounds=(0.01, 0.09),
    )
    priority: int | None = field(
        -10,
        "nice value of the controller's process group (its loop, servers and camera renderer) "
        "and of this process's threads during the episode; negative values (root only) keep "
        "the 500 Hz loops on time on a busy machine, as a real controller and a real-time "
        "client run with real-time priority. None leaves it alone; without the permission it "
        "is left alone with a warning",
    )
    rt_priority: int = field(
        20,
        "the controller's 500 Hz loop runs at this real-time (SCHED_FIFO) priority, as a UR "
        "controller's loop does (0: time-shared). Measured on a 2-core host at load 7-9 with "
        "the camera streaming: time-shared at nice -10 the loop missed 1 558 of 3 760 periods "
        "(cell clock 7.5 s in 14.6 s), real-time 5 of 8 090 (16.16 s in 16.2 s). Without the "
        "permission the controller warns and runs time-shared",
        bounds=(0, 99),
    )
    client_rt_priority: int = field(
        15,
        "the thread that runs the episode (the tree's ticks) and the ur_rtde driver process run "
        "at this real-time (SCHED_FIFO) priority, below the controller's, as a real-time UR "
        "client does (0: time-shared). Measured on a 2-core host at load 7.5-7.8, controller "
        "at 20: time-shared, the client's 8 s of periods took 10.6 s of wall time (123 overruns, "
        "39 % of its reads without a new state); real-time 8.14 s (2 overruns, 85 % of the "
        "reads exactly one controller cycle on). Without the permission: a warning",
        bounds=(0, 99),
    )
    extra_args: tuple[str, ...] = field(
        (), "further command-line options of ``python -m tendtree.sim.ursim``"
    )

    def check(self) -> None:
        if self.camera_port in UR_PORTS:
            raise self.error("camera_port", f"= {self.camera_port} is one of UR's ports {UR_PORTS}")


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
    rt_priority: int = 0,
) -> URConfig:
    """Backend configuration for the simulated controller: loopback, the cell's TCP and camera
    (``rt_priority``: the driver's, :attr:`ConnectionConfig.rt_priority`)."""
    model, geometry = build(cell_cfg)
    tcp = tuple(float(v) for v in T_to_pose(geometry.flange_T_tcp))
    mass, cog = tool_payload(model)
    return URConfig(
        connection=ConnectionConfig(
            host="127.0.0.1", stall_timeout_s=stall_timeout_s, rt_priority=rt_priority
        ),
        tool=ToolConfig(
            tcp_offset=tcp, payload_kg=round(mass, 4), payload_cog_m=tuple(np.round(cog, 4))
        ),
        camera=URCameraConfig(
            source=info.get("camera_url") or "0",
            calibration=info.get("calibration") or "none",
            enabled=camera,
            stamped=bool(info.get("camera_url")),  # the controller stamps its frames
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
        _client_real_time(opt.client_rt_priority),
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
            "--rt-priority",
            str(opt.rt_priority),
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
                cell_cfg,
                sim.info,
                camera=camera,
                stall_timeout_s=opt.stall_timeout_s,
                rt_priority=opt.client_rt_priority,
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
    """Run this process's threads (the tree, the camera grabber) at ``nice`` for the episode,
    then put every thread back to the value the process had. The ur_rtde driver process, started
    inside (at connect), inherits the value."""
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


@contextmanager
def _client_real_time(prio: int) -> Iterator[None]:
    """Run the calling thread (the one that ticks the tree) SCHED_FIFO at ``prio`` for the
    episode, then time-shared again. Threads it starts meanwhile (the camera grabber) inherit
    the class."""
    if prio <= 0:
        yield
        return
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, AttributeError) as e:
        log.warning("the episode's thread stays time-shared: no real-time priority %d: %s", prio, e)
        yield
        return
    try:
        yield
    finally:
        os.sched_setscheduler(0, *before)


def _renice(sim: UrsimProcess, nice: int) -> None:
    """Give the controller's whole process group (every thread) the nice value ``nice``."""
    assert sim.proc is not None
    try:
        os.setpriority(os.PRIO_PGRP, os.getpgid(sim.proc.pid), nice)
    except (PermissionError, ProcessLookupError) as e:
        log.warning("cannot set the simulated controller's priority to %d: %s", nice, e)


def idle_speed(robot: URRobot, periods: int = 50) -> float:
    """Largest joint speed over the next ``periods`` control periods [rad/s]."""
    top = 0.0
    for _ in range(periods):
        robot.sync()
        top = max(top, float(np.max(np.abs(robot.joint_velocities()))))
    return top


def session_metrics(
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
