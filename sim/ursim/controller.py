"""The simulated UR controller: a 500 Hz real-time loop that runs ur_rtde's control script.

ur_rtde uploads ``rtde_control.script`` to the script port and then talks to it through RTDE
registers. The script's commands are re-implemented on the simulated robot in
:mod:`tendtree.sim.ursim.control_script` (checked against the script ur-rtde 1.6.5 uploads);
this module is the controller around it: the servers, the program's start and end, safety, and
the state published every cycle.

State comes from the robot (a :class:`~tendtree.sim.sim_robot.SimRobot` on the MuJoCo cell):
``actual_q``, ``actual_TCP_pose`` and ``actual_TCP_force`` are physics, reported the way UR does
(TCP pose as axis-angle for the active TCP; TCP force as the external wrench acting on the tool at
the TCP, base-frame orientation). Safety: protective and emergency stops halt the robot and the
program; a protective stop is unlocked only through the dashboard, never by the controller.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tendtree.sim.ursim.control_script import ControlScript
from tendtree.sim.ursim.dashboard import DashboardServer
from tendtree.sim.ursim.rtde_server import OUTPUT_TYPES, TYPE_CODES, RTDEServer, StateBoard
from tendtree.sim.ursim.script_server import ScriptServer
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import Fault, ForceModeCommand
from tendtree.skills.transforms import T_to_pose, inv_T
from tendtree.skills.ur.codes import RobotMode, RuntimeState, SafetyMode

log = logging.getLogger(__name__)

#: ``sim`` requests about the simulated cell: the demonstrator and the ground truth.
CELL_REQUESTS = frozenset(
    {"grasp_pose", "demonstrate", "demo_status", "release", "truth", "reset_max_force"}
)
#: Longest ``sim stall`` [s].
MAX_STALL_S = 3600.0
#: Bit offsets of the output groups in ``actual_digital_output_bits`` / input bits.
_DO_GROUPS = {
    "standard_digital_output": 0,
    "configurable_digital_output": 8,
    "tool_digital_output": 16,
}


class CellRobot(Protocol):
    """What the controller drives: the Robot protocol's motion and state, plus SimRobot's
    ``raw_tcp_wrench_base`` and fault hooks."""

    @property
    def time(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def kinematics(self) -> Kinematics: ...
    def sync(self) -> None: ...
    def joint_positions(self) -> np.ndarray: ...
    def joint_velocities(self) -> np.ndarray: ...
    def tcp_pose(self) -> np.ndarray: ...
    def raw_tcp_wrench_base(self) -> np.ndarray: ...
    def servo_joints(self, q: np.ndarray) -> np.ndarray: ...
    def force_mode(self, command: ForceModeCommand) -> None: ...
    def force_mode_stop(self) -> None: ...
    def zero_ft(self) -> None: ...
    def stop(self) -> None: ...
    def set_suction(self, on: bool) -> None: ...
    def suction_on(self) -> bool: ...
    def suction_sealed(self) -> bool: ...
    def fault(self) -> Fault: ...
    def inject_fault(self, fault: Fault, reason: str) -> None: ...
    def clear_fault(self) -> None: ...


@dataclass(frozen=True)
class ControllerOptions:
    """Network and behaviour of the simulated controller.

    Attributes:
        host: address all servers bind (loopback).
        rtde_port / dashboard_port / script_port: UR's ports 30004 / 29999 / 30003.
        realtime: pace the loop at the robot's period in wall-clock time (False: as fast as
            possible, for batch runs).
        suction_output: digital output bit driving the vacuum pump (0-7 standard, 8-15
            configurable, 16-17 tool).
        vacuum_input: digital input bit raised while the cup holds vacuum.
        unlock_delay_s: a protective stop can be unlocked this long after it happened [s].
        force_limit_n: a TCP force above this triggers a protective stop [N] (0: off).
        polyscope_version: reported by the dashboard; major > 3 selects 500 Hz in ur_rtde.
        rt_priority: run the 500 Hz loop's thread in the real-time FIFO scheduling class at
            this priority (1-99; 0: ordinary time sharing). A UR controller's loop runs on a
            real-time kernel at real-time priority; under time sharing a host busy with other
            work delays every wake-up of the loop by the other tasks' slices. Needs the
            permission (root or CAP_SYS_NICE); without it the loop runs time-shared, with a
            warning. The loop sleeps every period it is on time, so it never holds a core.
    """

    host: str = "127.0.0.1"
    rtde_port: int = 30004
    dashboard_port: int = 29999
    script_port: int = 30003
    realtime: bool = True
    suction_output: int = 16
    vacuum_input: int = 16
    unlock_delay_s: float = 5.0
    force_limit_n: float = 150.0
    polyscope_version: str = "5.15.0.1234"
    rt_priority: int = 0


@dataclass
class LoopStats:
    """Timing of the real-time loop [s]."""

    cycles: int = 0
    overruns: int = 0
    max_late: float = 0.0
    max_cycle: float = 0.0
    sum_cycle: float = 0.0

    def summary(self) -> str:
        mean = self.sum_cycle / self.cycles if self.cycles else 0.0
        return (
            f"cycles={self.cycles} overruns={self.overruns} max_late_ms={self.max_late * 1e3:.3f} "
            f"mean_cycle_ms={mean * 1e3:.3f} max_cycle_ms={self.max_cycle * 1e3:.3f}"
        )


def _default_outputs() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, typ in OUTPUT_TYPES.items():
        code = TYPE_CODES[typ]
        if typ.startswith("VECTOR"):
            n = int(code[0])
            out[name] = (0.0,) * n if code.endswith("d") else (0,) * n
        else:
            out[name] = 0.0 if code == "d" else False if code == "?" else 0
    for i in range(48):
        out[f"output_int_register_{i}"] = 0
        out[f"output_double_register_{i}"] = 0.0
        out[f"input_int_register_{i}"] = 0
        out[f"input_double_register_{i}"] = 0.0
    for i in range(64, 128):
        out[f"output_bit_register_{i}"] = False
        out[f"input_bit_register_{i}"] = False
    out["joint_mode"] = (253,) * 6  # JOINT_RUNNING_MODE
    out["speed_scaling"] = 1.0
    out["target_speed_fraction"] = 1.0
    out["actual_main_voltage"] = 48.0
    out["actual_robot_voltage"] = 48.0
    out["joint_temperatures"] = (30.0,) * 6
    out["tool_output_voltage"] = 24
    return out


def _shift_wrench(w: np.ndarray, p_from: np.ndarray, p_to: np.ndarray) -> np.ndarray:
    """Move the reference point of a wrench [f; m] from p_from to p_to (same orientation)."""
    f, m = w[:3], w[3:]
    return np.concatenate([f, m + np.cross(p_from - p_to, f)])


class URController:
    """The controller process's core: servers, the handshake and the 500 Hz loop.

    Args:
        robot: the simulated robot the controller drives.
        options: ports and behaviour.
        on_cycle: called after every cycle with the controller (e.g. to feed the camera stream).
    """

    def __init__(
        self,
        robot: CellRobot,
        options: ControllerOptions | None = None,
        on_cycle: Callable[[URController], None] | None = None,
    ) -> None:
        self.robot = robot
        self.opt = options or ControllerOptions()
        self.on_cycle = on_cycle
        self.dt = float(robot.period)
        self.board = StateBoard(cycle_hz=1.0 / self.dt)
        major = int(self.opt.polyscope_version.split(".")[0])
        self.rtde = RTDEServer(self.board, self.opt.host, self.opt.rtde_port, (major, 15, 0, 0))
        self.dashboard = DashboardServer(
            self, self.opt.host, self.opt.dashboard_port, self.opt.polyscope_version
        )
        self.script = ScriptServer(self._on_program, self.opt.host, self.opt.script_port)
        self.stats = LoopStats()
        self._lock = threading.RLock()
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._outputs = _default_outputs()
        kin = robot.kinematics
        self._kin = kin
        self.cell_flange_T_tcp = np.array(kin.flange_T_tcp)
        # controller state
        self.robot_mode = RobotMode.RUNNING
        self.safety_mode = SafetyMode.NORMAL
        self.safety_reason = ""
        self._stopped_at = 0.0
        self._estop_pressed = False
        self.program_running = False
        self.program_name = "<none>"
        self.tcp_offset = self.cell_flange_T_tcp.copy()  # the installation's active TCP
        self.payload = (0.0, (0.0, 0.0, 0.0))
        self._do_bits = 0
        self._stall_until = 0.0
        self._cell = getattr(robot, "cell", None)  # the MuJoCo cell (ground truth), if any
        self.max_robot_contact_n = 0.0  # largest contact force on the robot's links and tool
        self._drop_pending = False
        self.messages: list[str] = []
        self.control_script = ControlScript(self)
        self._sim_requests = self._sim_requests_table()

    # --- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the loop, then the servers (raises OSError if a port is taken)."""
        self._publish()
        self._running.set()
        self._thread = threading.Thread(target=self._loop, name="ursim-loop", daemon=True)
        self._thread.start()
        try:
            self.rtde.start()
            self.dashboard.start()
            self.script.start()
        except OSError:
            self.stop()
            raise

    def stop(self) -> None:
        """Stop the loop and all servers, joining every thread."""
        self._running.clear()
        if self._thread is not None:
            self._thread.join(2.0)
        for srv in (self.rtde, self.dashboard, self.script):
            srv.stop()

    def _real_time(self) -> None:
        """Put the calling thread (the loop) in the FIFO class at ``rt_priority``."""
        prio = self.opt.rt_priority
        if prio <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        except (OSError, AttributeError) as e:  # no permission, or not Linux
            log.warning("loop stays time-shared: cannot use real-time priority %d: %s", prio, e)
        else:
            self.note(f"control loop at real-time priority {prio} (SCHED_FIFO)")

    def _loop(self) -> None:
        self._real_time()
        next_t = time.perf_counter()
        while self._running.is_set():
            start = time.perf_counter()
            late = start - next_t
            if late > self.stats.max_late:
                self.stats.max_late = late
            if late > self.dt:
                self.stats.overruns += 1
                next_t = start  # do not try to catch up a burst of missed cycles
            try:
                with self._lock:
                    self.cycle()
            except Exception:  # keep the controller alive; report like a controller fault
                log.exception("controller cycle failed")
                self.protective_stop("internal controller error (see log)")
            cost = time.perf_counter() - start
            self.stats.cycles += 1
            self.stats.sum_cycle += cost
            self.stats.max_cycle = max(self.stats.max_cycle, cost)
            next_t += self.dt
            if self.opt.realtime:
                delay = next_t - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)

    # --- one cycle ----------------------------------------------------------------------------
    def cycle(self) -> None:
        """One controller period: inputs, script handshake, motion, physics step, outputs."""
        self._fault_injections()
        for ev in self.board.drain_events():
            self._apply_io(ev)
        if self.safety_mode == SafetyMode.NORMAL:
            if self.program_running:
                self.control_script.step(self.board.inputs())
            self.control_script.motion_step()
        self.robot.sync()
        if self._cell is not None:  # ground truth for the side channel (cheap without contacts)
            f = self._cell.robot_contact_force()
            if f > self.max_robot_contact_n:
                self.max_robot_contact_n = f
        self._safety_monitor()
        self._publish()
        if self.on_cycle is not None:
            self.on_cycle(self)

    def _fault_injections(self) -> None:
        if self._drop_pending:
            self._drop_pending = False
            n = self.rtde.drop_connections()
            self.dashboard.drop_connections()
            self.script.drop_connections()
            self.note(f"dropped {n} RTDE connections")
        if self.rtde.stalled.is_set() and time.monotonic() >= self._stall_until:
            self.rtde.stalled.clear()
            self.note("RTDE stream resumed")

    def _apply_io(self, ev: dict[str, Any]) -> None:
        for group, shift in _DO_GROUPS.items():
            if group + "_mask" in ev:
                mask = int(ev[group + "_mask"]) & 0xFF
                val = int(ev.get(group, 0)) & 0xFF
                self._do_bits = (self._do_bits & ~(mask << shift)) | ((val & mask) << shift)
        pump = bool(self._do_bits >> self.opt.suction_output & 1)
        if pump != self.robot.suction_on():
            self.robot.set_suction(pump)

    # --- frames -------------------------------------------------------------------------------
    def base_T_flange(self) -> np.ndarray:
        return self.robot.tcp_pose() @ inv_T(self.cell_flange_T_tcp)

    # --- safety -------------------------------------------------------------------------------
    def _tcp_force_ur(self) -> np.ndarray:
        """External wrench on the tool at the active TCP, base orientation (UR's convention)."""
        w_cell = np.asarray(self.robot.raw_tcp_wrench_base(), float)  # tool on environment
        p_cell = self.robot.tcp_pose()[:3, 3]
        p_active = (self.base_T_flange() @ self.tcp_offset)[:3, 3]
        return -_shift_wrench(w_cell, p_cell, p_active)

    def _safety_monitor(self) -> None:
        if self.safety_mode != SafetyMode.NORMAL:
            return
        if self.robot.fault() is Fault.PROTECTIVE_STOP:
            self.protective_stop("reported by the robot")
            return
        lim = self.opt.force_limit_n
        if lim > 0:
            f = float(np.linalg.norm(self._tcp_force_ur()[:3]))
            if f > lim:
                self.protective_stop(f"TCP force {f:.0f} N exceeds the safety limit {lim:.0f} N")

    def protective_stop(self, reason: str) -> None:
        """Protective stop: motion halts, the program stops; unlock via the dashboard only."""
        if self.safety_mode == SafetyMode.PROTECTIVE_STOP:
            return
        self.safety_mode = SafetyMode.PROTECTIVE_STOP
        self.safety_reason = reason
        self._stopped_at = time.monotonic()
        self._halt(Fault.PROTECTIVE_STOP, f"protective stop: {reason}")

    def emergency_stop(self, reason: str) -> None:
        self.safety_mode = SafetyMode.ROBOT_EMERGENCY_STOP
        self.safety_reason = reason
        self._estop_pressed = True
        self.robot_mode = RobotMode.POWER_OFF
        self._halt(Fault.EMERGENCY_STOP, f"emergency stop: {reason}")

    def _halt(self, fault: Fault, reason: str) -> None:
        self.note(reason)
        self.control_script.halt()
        if self.robot.fault() is Fault.NONE:
            self.robot.inject_fault(fault, reason)
        self.end_program(reason)

    def end_program(self, why: str) -> None:
        if self.program_running:
            self.note(f"program {self.program_name} stopped: {why}")
        self.program_running = False
        self.control_script.end()

    def note(self, msg: str) -> None:
        log.info(msg)
        self.messages.append(msg)
        del self.messages[:-50]

    # --- outputs ------------------------------------------------------------------------------
    def _publish(self) -> None:
        r = self.robot
        q = r.joint_positions()
        qd = r.joint_velocities()
        base_T_tcp = self.base_T_flange() @ self.tcp_offset
        out = dict(self._outputs)
        out["timestamp"] = r.time
        out["actual_q"] = tuple(q)
        out["actual_qd"] = tuple(qd)
        sc = self.control_script
        out["target_q"] = tuple(sc.servo_target if sc.mode == "servo" else q)
        out["actual_TCP_pose"] = tuple(T_to_pose(base_T_tcp))
        out["target_TCP_pose"] = out["actual_TCP_pose"]
        J = self._kin.jacobian(q)  # (6, 6) cell TCP; speed of the active TCP differs by w x r
        tw = J @ qd
        r_off = base_T_tcp[:3, 3] - r.tcp_pose()[:3, 3]
        out["actual_TCP_speed"] = tuple(np.concatenate([tw[:3] + np.cross(tw[3:], r_off), tw[3:]]))
        w = self._tcp_force_ur()
        out["actual_TCP_force"] = tuple(w)
        out["ft_raw_wrench"] = tuple(w)
        out["tcp_force_scalar"] = float(np.linalg.norm(w[:3]))
        out["robot_mode"] = self.robot_mode
        out["safety_mode"] = self.safety_mode
        out["safety_status"] = self.safety_mode
        bits = 1 << 0 if self.safety_mode == SafetyMode.NORMAL else 0
        if self.safety_mode == SafetyMode.PROTECTIVE_STOP:
            bits |= 1 << 2 | 1 << 10
        if self.safety_mode == SafetyMode.ROBOT_EMERGENCY_STOP:
            bits |= 1 << 6 | 1 << 7 | 1 << 10
        out["safety_status_bits"] = bits
        powered = self.robot_mode != RobotMode.POWER_OFF
        out["robot_status_bits"] = (1 if powered else 0) | (2 if self.program_running else 0)
        out["runtime_state"] = (
            RuntimeState.PLAYING if self.program_running else RuntimeState.STOPPED
        )
        out["actual_digital_output_bits"] = self._do_bits
        di = 1 << self.opt.vacuum_input if r.suction_sealed() else 0
        out["actual_digital_input_bits"] = di
        for i in range(3):
            out[f"output_int_register_{i}"] = sc.out_int[i]
        for i in range(6):
            out[f"output_double_register_{i}"] = sc.out_double[i]
        out["payload"] = self.payload[0]
        out["payload_cog"] = self.payload[1]
        self.rtde.send_outputs(self.board.publish(out), out)

    # --- script port ---------------------------------------------------------------------------
    def _on_program(self, program: str) -> None:
        with self._lock:
            first = program.lstrip().splitlines()[0] if program.strip() else ""
            if self.safety_mode != SafetyMode.NORMAL or self.robot_mode != RobotMode.RUNNING:
                self.note(
                    f"cannot start program while {self.safety_mode.name} / {self.robot_mode.name}"
                )
                return
            if first.startswith("def rtde_control"):
                self.program_name = "rtde_control"
                self.program_running = True
                self.control_script.load()
                self.robot.stop()
                self.robot.zero_ft()  # the controller tares the F/T sensor at program start
                self.note("RTDE Control Script Loaded")
            else:
                # any other program replaces the running one and is not interpreted
                self.end_program("replaced by another program")
                self.note(f"program not simulated: {first[:60]!r}")

    # --- dashboard backend ---------------------------------------------------------------------
    def dashboard_state(self) -> dict[str, str]:
        return {
            "robotmode": self.robot_mode.name,
            "safetymode": self.safety_mode.name,
            "program_running": "true" if self.program_running else "false",
            "program": self.program_name,
        }

    def stop_program(self) -> None:
        with self._lock:
            self.control_script.mode = "idle"
            self.robot.stop()
            self.end_program("stopped from the dashboard")

    def play_program(self) -> bool:
        return False  # the control script must be uploaded again by the client

    def power(self, on: bool) -> None:
        with self._lock:
            if not on:
                self.robot_mode = RobotMode.POWER_OFF
                self.end_program("power off")
            elif not self._estop_pressed and self.robot_mode == RobotMode.POWER_OFF:
                self.robot_mode = RobotMode.IDLE

    def brake_release(self) -> None:
        with self._lock:
            if self.robot_mode == RobotMode.IDLE:
                self.robot_mode = RobotMode.RUNNING
                if self.safety_mode == SafetyMode.ROBOT_EMERGENCY_STOP:
                    self.safety_mode = SafetyMode.NORMAL
                    self.robot.clear_fault()

    def unlock_protective_stop(self) -> tuple[bool, str]:
        with self._lock:
            if self.safety_mode != SafetyMode.PROTECTIVE_STOP:
                return True, ""
            wait = self.opt.unlock_delay_s - (time.monotonic() - self._stopped_at)
            if wait > 0:
                return False, f"{self.opt.unlock_delay_s:g}s after occurrence"
            self.safety_mode = SafetyMode.NORMAL
            self.safety_reason = ""
            self.robot.clear_fault()
            self.note("protective stop unlocked from the dashboard")
            return True, ""

    def inject(self, words: list[str]) -> str:
        """Fault injection through the dashboard's ``sim ...`` requests (see dashboard module)."""
        what, args = (words[0], words[1:]) if words else ("", [])
        with self._lock:
            if what in CELL_REQUESTS:
                return self._cell_request(what)
            handler = self._sim_requests.get(what)
            if handler is None:
                return f"unknown sim request {what!r}"
            return handler(args)

    def _sim_stall(self, args: list[str]) -> str:
        try:
            secs = float(args[0]) if args else 1.0
        except ValueError:
            secs = float("nan")
        if not 0.0 <= secs <= MAX_STALL_S:  # also refuses nan
            return f"error: sim stall takes seconds in [0, {MAX_STALL_S:g}], got {' '.join(args)!r}"
        self._stall_until = time.monotonic() + secs
        self.rtde.stalled.set()
        return f"stalling RTDE for {secs:g} s"

    def _sim_requests_table(self) -> dict[str, Callable[[list[str]], str]]:
        def reason(args: list[str]) -> str:
            return " ".join(args) or "injected"

        def protective(args: list[str]) -> str:
            self.protective_stop(reason(args))
            return "protective stop"

        def emergency(args: list[str]) -> str:
            self.emergency_stop(reason(args))
            return "emergency stop"

        def release_estop(args: list[str]) -> str:
            self._estop_pressed = False
            return "emergency stop released"

        def drop(args: list[str]) -> str:
            self._drop_pending = True
            return "dropping connections"

        def status(args: list[str]) -> str:
            return (
                f"safety={self.safety_mode.name} program={self.program_running} "
                f"mode={self.control_script.mode} conns={self.rtde.connection_count()} "
                f"{self.stats.summary()}"
            )

        def reset_stats(args: list[str]) -> str:
            self.stats = LoopStats()
            return "statistics reset"

        return {
            "protective_stop": protective,
            "emergency_stop": emergency,
            "release_estop": release_estop,
            "drop": drop,
            "stall": self._sim_stall,
            "status": status,
            "reset_stats": reset_stats,
            "messages": lambda args: " | ".join(self.messages[-10:]),
        }

    # --- the simulated person and the ground truth (dashboard side channel) --------------------
    def _cell_request(self, what: str) -> str:
        """Answer a ``sim`` request about the simulated cell (caller holds the lock).

        Replies: ``grasp_pose`` and ``truth`` give one line of JSON; the others one word or a
        short sentence. Without a MuJoCo cell (``--kinematic``) the reply starts with ``error:``.
        """
        cell = getattr(self.robot, "cell", None)
        if cell is None:
            return f"error: {what} needs the simulated cell (the controller runs --kinematic)"
        if what == "grasp_pose":  # the user's grasp-pose definition (DGP), with the human error
            return json.dumps({"base_T_tcp": cell.grasp_pose_taught().tolist()})
        if what == "demonstrate":
            if cell.demonstrator is None:
                demo = cell.start_demonstration()
                self.note(f"demonstration started, hand at rest at t={demo.t_end:.2f} s")
            return "demonstrating"
        if what == "demo_status":
            d = cell.demonstrator
            if d is None:
                return "demo none"
            return "demo done" if d.finished(cell.time) else "demo running"
        if what == "release":
            cell.end_demonstration()
            self.note("the hand let go of the part")
            return "released"
        if what == "reset_max_force":
            cell.max_holder_force = 0.0
            self.max_robot_contact_n = 0.0
            return "max holder and robot contact forces reset"
        # truth
        return json.dumps(
            {
                "time": float(cell.time),
                "part_pose": cell.part_pose().tolist(),
                "seated_part_pose": cell.seated_part_pose().tolist(),
                "seated_depth_m": float(cell.seated_depth()),
                "offset_from_bore_m": float(cell.part_offset_from_bore()),
                "holder_force_n": float(cell.holder_force()),
                "max_holder_force_n": float(cell.max_holder_force),
                "max_robot_contact_force_n": float(self.max_robot_contact_n),
                "suction_on": bool(cell.suction_cmd),
                "sealed": bool(cell.sealed),
                "demonstrating": cell.demonstrator is not None,
                "safety_mode": self.safety_mode.name,
                "overruns": int(self.stats.overruns),
                "cycles": int(self.stats.cycles),
            }
        )
