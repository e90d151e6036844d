"""The simulated UR controller: a 500 Hz real-time loop that runs ur_rtde's control script.

ur_rtde uploads ``rtde_control.script`` to the script port and then talks to it through RTDE
registers. This module re-implements that script's main loop on the simulated robot instead of
interpreting URScript (checked against the script ur-rtde 1.6.5 uploads):

- the command id is ``input_int_register_0``, arguments are ``input_double_register_*`` and
  ``input_int_register_1..7``; results go to ``output_double_register_0..5`` and
  ``output_int_register_1``;
- real-time commands (servoJ 11, servoL 24, speedJ 9, speedL 10, forceMode 6, ...) are applied
  every cycle and answered "ready" (``output_int_register_0 = 1``);
- other commands run once (blocking moves over as many cycles as they take) and answer "done"
  (2); the client then sends command 0 and the script answers "ready" again.

State comes from the robot (a :class:`~tendtree.sim.sim_robot.SimRobot` on the MuJoCo cell):
``actual_q``, ``actual_TCP_pose`` and ``actual_TCP_force`` are physics, reported the way UR does
(TCP pose as axis-angle for the active TCP; TCP force as the external wrench acting on the tool at
the TCP, base-frame orientation). Safety: protective and emergency stops halt the robot and the
program; a protective stop is unlocked only through the dashboard, never by the controller.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tendtree.sim.ursim.dashboard import DashboardServer
from tendtree.sim.ursim.rtde_server import OUTPUT_TYPES, TYPE_CODES, RTDEServer, StateBoard
from tendtree.sim.ursim.script_server import ScriptServer
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import Fault, ForceModeCommand
from tendtree.skills.transforms import T_to_pose, exp6, inv_T, log6, pose_to_T

log = logging.getLogger(__name__)

#: Commands the control script processes every cycle without the done handshake.
RT_COMMANDS = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
STOP_SCRIPT = 255
#: ``sim`` requests about the simulated cell: the demonstrator and the ground truth.
CELL_REQUESTS = frozenset(
    {"grasp_pose", "demonstrate", "demo_status", "release", "truth", "reset_max_force"}
)

# RTDE enumerations (UR's RTDE guide).
ROBOT_MODE_POWER_OFF, ROBOT_MODE_IDLE, ROBOT_MODE_RUNNING = 3, 5, 7
SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP, SAFETY_ROBOT_EMERGENCY_STOP = 1, 3, 7
RUNTIME_STOPPED, RUNTIME_PLAYING = 1, 2
_SAFETY_NAMES = {
    SAFETY_NORMAL: "NORMAL",
    SAFETY_PROTECTIVE_STOP: "PROTECTIVE_STOP",
    SAFETY_ROBOT_EMERGENCY_STOP: "ROBOT_EMERGENCY_STOP",
}
_ROBOT_MODE_NAMES = {
    ROBOT_MODE_POWER_OFF: "POWER_OFF",
    ROBOT_MODE_IDLE: "IDLE",
    ROBOT_MODE_RUNNING: "RUNNING",
}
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
        self._cell_flange_T_tcp = np.array(kin.flange_T_tcp)
        # controller state
        self.robot_mode = ROBOT_MODE_RUNNING
        self.safety_mode = SAFETY_NORMAL
        self.safety_reason = ""
        self._stopped_at = 0.0
        self._estop_pressed = False
        self.program_running = False
        self.program_name = "<none>"
        self._executing = False
        self._op: Iterator[None] | None = None
        self._mode = "idle"  # idle | servo | speed | force
        self._servo_target = robot.joint_positions()
        self._speed = np.zeros(6)
        self._speed_joint = True
        self._force_cmd: ForceModeCommand | None = None
        self._damping = 0.025
        self._gain_scaling = 0.5
        self.tcp_offset = self._cell_flange_T_tcp.copy()  # the installation's active TCP
        self.payload = (0.0, (0.0, 0.0, 0.0))
        self._do_bits = 0
        self._out_int = [0] * 3
        self._out_double = [0.0] * 6
        self._stall_until = 0.0
        self._drop_pending = False
        self.messages: list[str] = []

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

    def _loop(self) -> None:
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
        if self.program_running and self.safety_mode == SAFETY_NORMAL:
            self._script_step(self.board.inputs())
        self._motion_step()
        self.robot.sync()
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
            self._note(f"dropped {n} RTDE connections")
        if self.rtde.stalled.is_set() and time.monotonic() >= self._stall_until:
            self.rtde.stalled.clear()
            self._note("RTDE stream resumed")

    def _apply_io(self, ev: dict[str, Any]) -> None:
        for group, shift in _DO_GROUPS.items():
            if group + "_mask" in ev:
                mask = int(ev[group + "_mask"]) & 0xFF
                val = int(ev.get(group, 0)) & 0xFF
                self._do_bits = (self._do_bits & ~(mask << shift)) | ((val & mask) << shift)
        pump = bool(self._do_bits >> self.opt.suction_output & 1)
        if pump != self.robot.suction_on():
            self.robot.set_suction(pump)

    # --- the control script's main loop --------------------------------------------------------
    def _script_step(self, ins: dict[str, Any]) -> None:
        if self._op is not None:
            try:
                next(self._op)
                return
            except StopIteration:
                self._op = None
                self._out_int[0] = 2  # signal_done_with_cmd
                return
        cmd = int(ins.get("input_int_register_0", 0))
        if cmd in RT_COMMANDS:
            self._process(cmd, ins)
            self._out_int[0] = 1
        elif cmd == 0:
            self._executing = False
            self._out_int[0] = 1
        elif not self._executing:
            self._executing = True
            self._process(cmd, ins)
            if cmd == STOP_SCRIPT:
                self._end_program("stopScript received")
            elif self._op is None:
                self._out_int[0] = 2

    def _process(self, cmd: int, ins: dict[str, Any]) -> None:
        d = [float(ins.get(f"input_double_register_{i}", 0.0)) for i in range(18)]
        n = [int(ins.get(f"input_int_register_{i}", 0)) for i in range(8)]
        r = self.robot
        if cmd == 11:  # servoJ
            self._enter_mode("servo")
            self._servo_target = np.array(d[0:6])
        elif cmd == 24:  # servoL: IK of the pose (seeded at the current joints)
            self._enter_mode("servo")
            self._servo_target = self._ik(pose_to_T(d[0:6]), self._servo_target)
        elif cmd in (9, 10):  # speedJ / speedL
            self._enter_mode("speed")
            self._speed = np.array(d[0:6])
            self._speed_joint = cmd == 9
        elif cmd == 6:  # forceMode
            fm = ForceModeCommand(
                task_frame=pose_to_T(d[0:6]),
                selection=np.array(n[2:8], float),
                wrench=np.array(d[6:12]),
                limits=np.array(d[12:18]),
                damping=self._damping,
                gain_scaling=self._gain_scaling,
            )
            if n[1] != 2:
                self._note(f"force mode type {n[1]} simulated as type 2")
            self._force_cmd = fm
            if self._mode != "force":
                self._mode = "force"
            r.force_mode(fm)
        elif cmd == 7:  # forceModeStop: end_force_mode(); stopl(10)
            self._force_cmd = None
            r.force_mode_stop()
            self._mode = "idle"
            self._op = self._settle()
        elif cmd == 8:
            r.zero_ft()
        elif cmd in (15, 16, 33, 34, 42):  # speedStop, servoStop, stopL, stopJ, jogStop
            self._mode = "idle"
            r.stop()
            self._op = self._settle()
        elif cmd == 1:  # moveJ
            self._op = self._move_joints(np.array(d[0:6]), d[6], d[7])
        elif cmd == 2:  # moveJ_IK
            q = self._ik(pose_to_T(d[0:6]), r.joint_positions())
            self._op = self._move_joints(q, d[6], d[7])
        elif cmd == 3:  # moveL
            self._op = self._move_linear(pose_to_T(d[0:6]), d[6], d[7])
        elif cmd == 4:  # moveL_FK
            self._op = self._move_linear(self._fk_active(np.array(d[0:6])), d[6], d[7])
        elif cmd == 17:
            self.payload = (d[0], (d[1], d[2], d[3]))
        elif cmd == 20:
            self._damping = d[0]
        elif cmd == 21:
            self._gain_scaling = d[0]
        elif cmd == 26:  # get_steptime
            self._out_double[0] = self.dt
        elif cmd == 29:  # set_tcp
            self.tcp_offset = pose_to_T(d[0:6])
        elif cmd == 30:  # get_inverse_kin(x, qnear, ...)
            self._out_double[:] = list(self._ik(pose_to_T(d[0:6]), np.array(d[6:12])))
        elif cmd == 46:  # get_inverse_kin(x)
            self._out_double[:] = list(self._ik(pose_to_T(d[0:6]), r.joint_positions()))
        elif cmd == 31:  # protective_stop()
            self.protective_stop("protective_stop() called by the program")
        elif cmd in (36, 37):  # is_within_safety_limits
            q_or_pose = np.array(d[0:6])
            ok = self._kin.within_limits(q_or_pose) if cmd == 37 else True
            self._out_int[1] = 1 if ok else 0
        elif cmd == 38:  # get_joint_torques: not modelled
            self._out_double[:] = [0.0] * 6
        elif cmd == 40:
            self._out_double[:] = list(T_to_pose(self.tcp_offset))
        elif cmd == 43:
            self._out_double[:] = list(T_to_pose(self._fk_active(r.joint_positions())))
        elif cmd == 44:
            T = self._kin.fk(np.array(d[0:6]), "flange") @ pose_to_T(d[6:12])
            self._out_double[:] = list(T_to_pose(T))
        elif cmd == 47:  # is_steady
            self._out_int[1] = int(float(np.max(np.abs(r.joint_velocities()))) < 1e-3)
        elif cmd == 58:  # get_actual_tool_flange_pose
            self._out_double[:] = list(T_to_pose(self._base_T_flange()))
        elif cmd in (35, 19, 18, STOP_SCRIPT):
            pass  # watchdog set-up, teach mode: accepted, not modelled
        else:
            self._note(f"command {cmd} is not simulated")

    def _enter_mode(self, mode: str) -> None:
        if self._mode != mode:
            if self._mode == "force":
                self.robot.force_mode_stop()
                self._force_cmd = None
            if mode == "servo" and self._mode != "servo":
                self._servo_target = self.robot.joint_positions()
            self._mode = mode

    # --- motion -------------------------------------------------------------------------------
    def _motion_step(self) -> None:
        if self.safety_mode != SAFETY_NORMAL or self._op is not None:
            return
        if self._mode == "servo":
            self.robot.servo_joints(self._servo_target)
        elif self._mode == "speed":
            q = self.robot.joint_positions()
            qd = self._speed if self._speed_joint else self._kin.dls(q, self._speed)
            self.robot.servo_joints(q + qd * self.dt)

    def _settle(self, max_time: float = 0.2) -> Iterator[None]:
        """Wait (as stopl/stopj do) until the arm has stopped or ``max_time`` passed [s]."""
        for _ in range(int(max_time / self.dt)):
            yield
            if float(np.max(np.abs(self.robot.joint_velocities()))) < 1e-2:
                return

    def _move_joints(self, q_goal: np.ndarray, v: float, a: float) -> Iterator[None]:
        """moveJ: trapezoidal profile on the leading joint [rad/s, rad/s²]."""
        self._mode = "idle"
        q0 = self.robot.joint_positions()
        dq = q_goal - q0
        dist = float(np.max(np.abs(dq)))
        for s in _trapezoid(dist, max(v, 1e-3), max(a, 1e-3), self.dt):
            self.robot.servo_joints(q0 + s * dq)
            yield
        for _ in range(int(1.0 / self.dt)):
            self.robot.servo_joints(q_goal)
            yield
            if float(np.max(np.abs(self.robot.joint_positions() - q_goal))) < 1e-4:
                break
        self._servo_target = self.robot.joint_positions()

    def _move_linear(self, goal: np.ndarray, v: float, a: float) -> Iterator[None]:
        """moveL: straight line of the active TCP, rotation by slerp [m/s, m/s²]."""
        self._mode = "idle"
        start = self._fk_active(self.robot.joint_positions())
        xi = log6(inv_T(start) @ goal)
        dist = max(
            float(np.linalg.norm(goal[:3, 3] - start[:3, 3])), 0.1 * float(np.linalg.norm(xi[3:]))
        )
        q = self.robot.joint_positions()
        for s in _trapezoid(dist, max(v, 1e-3), max(a, 1e-3), self.dt):
            T = start @ exp6(s * xi)
            q = self._ik(T, q)
            self.robot.servo_joints(q)
            yield
        for _ in range(int(1.0 / self.dt)):
            self.robot.servo_joints(q)
            yield
            if float(np.max(np.abs(self.robot.joint_positions() - q))) < 1e-4:
                break
        self._servo_target = self.robot.joint_positions()

    # --- frames -------------------------------------------------------------------------------
    def _base_T_flange(self) -> np.ndarray:
        return self.robot.tcp_pose() @ inv_T(self._cell_flange_T_tcp)

    def _fk_active(self, q: np.ndarray) -> np.ndarray:
        return self._kin.fk(q, "flange") @ self.tcp_offset

    def _ik(self, base_T_active: np.ndarray, seed: np.ndarray) -> np.ndarray:
        target = base_T_active @ inv_T(self.tcp_offset) @ self._cell_flange_T_tcp
        try:
            return self._kin.ik(target, seed)
        except Exception as e:  # the real controller raises a protective stop on unreachable IK
            self.protective_stop(f"inverse kinematics failed: {e}")
            return np.asarray(seed, float)

    # --- safety -------------------------------------------------------------------------------
    def _tcp_force_ur(self) -> np.ndarray:
        """External wrench on the tool at the active TCP, base orientation (UR's convention)."""
        w_cell = np.asarray(self.robot.raw_tcp_wrench_base(), float)  # tool on environment
        p_cell = self.robot.tcp_pose()[:3, 3]
        p_active = (self._base_T_flange() @ self.tcp_offset)[:3, 3]
        return -_shift_wrench(w_cell, p_cell, p_active)

    def _safety_monitor(self) -> None:
        if self.safety_mode != SAFETY_NORMAL:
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
        if self.safety_mode == SAFETY_PROTECTIVE_STOP:
            return
        self.safety_mode = SAFETY_PROTECTIVE_STOP
        self.safety_reason = reason
        self._stopped_at = time.monotonic()
        self._halt(Fault.PROTECTIVE_STOP, f"protective stop: {reason}")

    def emergency_stop(self, reason: str) -> None:
        self.safety_mode = SAFETY_ROBOT_EMERGENCY_STOP
        self.safety_reason = reason
        self._estop_pressed = True
        self.robot_mode = ROBOT_MODE_POWER_OFF
        self._halt(Fault.EMERGENCY_STOP, f"emergency stop: {reason}")

    def _halt(self, fault: Fault, reason: str) -> None:
        self._note(reason)
        self._op = None
        self._mode = "idle"
        self._force_cmd = None
        if self.robot.fault() is Fault.NONE:
            self.robot.inject_fault(fault, reason)
        self._end_program(reason)

    def _end_program(self, why: str) -> None:
        if self.program_running:
            self._note(f"program {self.program_name} stopped: {why}")
        self.program_running = False
        self._executing = False
        self._op = None
        self._out_int[0] = 0

    def _note(self, msg: str) -> None:
        log.info(msg)
        self.messages.append(msg)
        del self.messages[:-50]

    # --- outputs ------------------------------------------------------------------------------
    def _publish(self) -> None:
        r = self.robot
        q = r.joint_positions()
        qd = r.joint_velocities()
        base_T_tcp = self._base_T_flange() @ self.tcp_offset
        out = dict(self._outputs)
        out["timestamp"] = r.time
        out["actual_q"] = tuple(q)
        out["actual_qd"] = tuple(qd)
        out["target_q"] = tuple(self._servo_target if self._mode == "servo" else q)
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
        bits = 1 << 0 if self.safety_mode == SAFETY_NORMAL else 0
        if self.safety_mode == SAFETY_PROTECTIVE_STOP:
            bits |= 1 << 2 | 1 << 10
        if self.safety_mode == SAFETY_ROBOT_EMERGENCY_STOP:
            bits |= 1 << 6 | 1 << 7 | 1 << 10
        out["safety_status_bits"] = bits
        powered = self.robot_mode != ROBOT_MODE_POWER_OFF
        out["robot_status_bits"] = (1 if powered else 0) | (2 if self.program_running else 0)
        out["runtime_state"] = RUNTIME_PLAYING if self.program_running else RUNTIME_STOPPED
        out["actual_digital_output_bits"] = self._do_bits
        di = 1 << self.opt.vacuum_input if r.suction_sealed() else 0
        out["actual_digital_input_bits"] = di
        for i in range(3):
            out[f"output_int_register_{i}"] = self._out_int[i]
        for i in range(6):
            out[f"output_double_register_{i}"] = self._out_double[i]
        out["payload"] = self.payload[0]
        out["payload_cog"] = self.payload[1]
        self.board.publish(out)

    # --- script port ---------------------------------------------------------------------------
    def _on_program(self, program: str) -> None:
        with self._lock:
            first = program.lstrip().splitlines()[0] if program.strip() else ""
            if self.safety_mode != SAFETY_NORMAL or self.robot_mode != ROBOT_MODE_RUNNING:
                self._note(
                    f"cannot start program while {_SAFETY_NAMES.get(self.safety_mode)} / "
                    f"{_ROBOT_MODE_NAMES.get(self.robot_mode)}"
                )
                return
            if first.startswith("def rtde_control"):
                self.program_name = "rtde_control"
                self.program_running = True
                self._executing = False
                self._op = None
                self._mode = "idle"
                self._damping, self._gain_scaling = 0.025, 0.5  # the script's start-up defaults
                self.robot.stop()
                self.robot.zero_ft()  # the controller tares the F/T sensor at program start
                self._out_int[0] = 1
                self._note("RTDE Control Script Loaded")
            else:
                # any other program replaces the running one and is not interpreted
                self._end_program("replaced by another program")
                self._note(f"program not simulated: {first[:60]!r}")

    # --- dashboard backend ---------------------------------------------------------------------
    def dashboard_state(self) -> dict[str, str]:
        return {
            "robotmode": _ROBOT_MODE_NAMES.get(self.robot_mode, "RUNNING"),
            "safetymode": _SAFETY_NAMES.get(self.safety_mode, "NORMAL"),
            "program_running": "true" if self.program_running else "false",
            "program": self.program_name,
        }

    def stop_program(self) -> None:
        with self._lock:
            self._mode = "idle"
            self.robot.stop()
            self._end_program("stopped from the dashboard")

    def play_program(self) -> bool:
        return False  # the control script must be uploaded again by the client

    def power(self, on: bool) -> None:
        with self._lock:
            if not on:
                self.robot_mode = ROBOT_MODE_POWER_OFF
                self._end_program("power off")
            elif not self._estop_pressed and self.robot_mode == ROBOT_MODE_POWER_OFF:
                self.robot_mode = ROBOT_MODE_IDLE

    def brake_release(self) -> None:
        with self._lock:
            if self.robot_mode == ROBOT_MODE_IDLE:
                self.robot_mode = ROBOT_MODE_RUNNING
                if self.safety_mode == SAFETY_ROBOT_EMERGENCY_STOP:
                    self.safety_mode = SAFETY_NORMAL
                    self.robot.clear_fault()

    def unlock_protective_stop(self) -> tuple[bool, str]:
        with self._lock:
            if self.safety_mode != SAFETY_PROTECTIVE_STOP:
                return True, ""
            wait = self.opt.unlock_delay_s - (time.monotonic() - self._stopped_at)
            if wait > 0:
                return False, f"{self.opt.unlock_delay_s:g}s after occurrence"
            self.safety_mode = SAFETY_NORMAL
            self.safety_reason = ""
            self.robot.clear_fault()
            self._note("protective stop unlocked from the dashboard")
            return True, ""

    def inject(self, words: list[str]) -> str:
        """Fault injection through the dashboard's ``sim ...`` requests (see dashboard module)."""
        with self._lock:
            what = words[0] if words else ""
            reason = " ".join(words[1:]) or "injected"
            if what == "protective_stop":
                self.protective_stop(reason)
                return "protective stop"
            if what == "emergency_stop":
                self.emergency_stop(reason)
                return "emergency stop"
            if what == "release_estop":
                self._estop_pressed = False
                return "emergency stop released"
            if what == "drop":
                self._drop_pending = True
                return "dropping connections"
            if what == "stall":
                secs = float(words[1]) if len(words) > 1 else 1.0
                self._stall_until = time.monotonic() + secs
                self.rtde.stalled.set()
                return f"stalling RTDE for {secs:g} s"
            if what == "status":
                return (
                    f"safety={_SAFETY_NAMES.get(self.safety_mode)} program={self.program_running} "
                    f"mode={self._mode} conns={self.rtde.connection_count()} {self.stats.summary()}"
                )
            if what == "reset_stats":
                self.stats = LoopStats()
                return "statistics reset"
            if what == "messages":
                return " | ".join(self.messages[-10:])
            if what in CELL_REQUESTS:
                return self._cell_request(what)
            return f"unknown sim request {what!r}"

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
                self._note(f"demonstration started, hand at rest at t={demo.t_end:.2f} s")
            return "demonstrating"
        if what == "demo_status":
            d = cell.demonstrator
            if d is None:
                return "demo none"
            return "demo done" if d.finished(cell.time) else "demo running"
        if what == "release":
            cell.end_demonstration()
            self._note("the hand let go of the part")
            return "released"
        if what == "reset_max_force":
            cell.max_holder_force = 0.0
            return "max holder force reset"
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
                "suction_on": bool(cell.suction_cmd),
                "sealed": bool(cell.sealed),
                "demonstrating": cell.demonstrator is not None,
                "safety_mode": _SAFETY_NAMES.get(self.safety_mode, str(self.safety_mode)),
                "overruns": int(self.stats.overruns),
                "cycles": int(self.stats.cycles),
            }
        )


def _trapezoid(dist: float, v: float, a: float, dt: float) -> Iterator[float]:
    """Path parameter s in (0, 1] of a trapezoidal speed profile over ``dist``, one per period."""
    if dist < 1e-9:
        return
    t_acc = v / a
    if a * t_acc * t_acc > dist:  # triangular profile
        t_acc = (dist / a) ** 0.5
        v = a * t_acc
    total = dist / v + t_acc
    t = 0.0
    while t < total:
        t = min(t + dt, total)
        if t < t_acc:
            x = 0.5 * a * t * t
        elif t < total - t_acc:
            x = 0.5 * a * t_acc * t_acc + v * (t - t_acc)
        else:
            tr = total - t
            x = dist - 0.5 * a * tr * tr
        yield min(x / dist, 1.0)
