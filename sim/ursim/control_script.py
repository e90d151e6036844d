"""ur_rtde's control script, simulated: one handler per command, looked up in a table.

ur_rtde uploads ``rtde_control.script`` and then writes a command number into
``input_int_register_0`` and its arguments into the double/int input registers; the script
answers through ``output_int_register_0`` (1 ready, 2 done) and the output double registers.
Real-time commands (:data:`tendtree.skills.ur.codes.REALTIME_COMMANDS`) run every cycle without
the done handshake; the others run once per command and may take several cycles (moves and
stops are generators stepped once per cycle).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from tendtree.skills.robot import ForceModeCommand
from tendtree.skills.transforms import T_to_pose, exp6, inv_T, log6, pose_to_T
from tendtree.skills.ur.codes import REALTIME_COMMANDS, ScriptCommand

if TYPE_CHECKING:
    from tendtree.sim.ursim.controller import URController

Cmd = ScriptCommand
#: Handler of one command: (double registers 0-17, int registers 0-7) -> None.
Handler = Callable[[list[float], list[int]], None]
#: Cycles servoJ extrapolates a target stream that missed a cycle before it holds (4 ms).
LOOKAHEAD_CYCLES = 2
#: Accepted and answered, not modelled (watchdog set-up, teach mode, stopScript's own handler).
ACCEPTED_ONLY = frozenset({Cmd.SET_WATCHDOG, Cmd.END_TEACH_MODE, Cmd.TEACH_MODE, Cmd.STOP_SCRIPT})


class ControlScript:
    """The script's state (motion mode, targets, force-mode parameters, output registers) and its
    command table, stepped by the controller once per cycle while the program runs."""

    def __init__(self, controller: URController) -> None:
        self.ctl = controller
        self.robot = controller.robot
        self.kin = controller.robot.kinematics
        self.dt = controller.dt
        self.mode = "idle"  # idle | servo | speed | force
        self.servo_target = self.robot.joint_positions()
        # servoJ's lookahead (see _servo_to): the last target received, the input package count
        # then, the step per package, and the cycles extrapolated since
        self._received: np.ndarray | None = None
        self._received_seq = 0
        self._step = np.zeros(6)
        self._extrapolated = 0
        self.speed = np.zeros(6)
        self.speed_joint = True
        self.force_cmd: ForceModeCommand | None = None
        # ur_rtde's servo thread runs beside its force-mode thread: servoJ in force mode moves
        # the held axes' reference, and the thread outlives forceModeStop (until servoStop)
        self.force_servo = False
        self.damping, self.gain_scaling = 0.025, 0.5
        self.op: Iterator[None] | None = None
        self.executing = False
        self.out_int = [0] * 3
        self.out_double = [0.0] * 6
        self.handlers: dict[int, Handler] = {
            Cmd.SERVOJ: self._servoj,
            Cmd.SERVOL: self._servol,
            Cmd.SPEEDJ: self._speedj,
            Cmd.SPEEDL: self._speedl,
            Cmd.FORCE_MODE: self._force_mode,
            Cmd.FORCE_MODE_STOP: self._force_mode_stop,
            Cmd.ZERO_FT_SENSOR: lambda d, n: self.robot.zero_ft(),
            Cmd.SPEED_STOP: self._stop,
            Cmd.SERVO_STOP: self._servo_stop,
            Cmd.STOPL: self._stop,
            Cmd.STOPJ: self._stop,
            Cmd.JOG_STOP: self._stop,
            Cmd.MOVEJ: lambda d, n: self._start(self._move_joints(np.array(d[0:6]), d[6], d[7])),
            Cmd.MOVEJ_IK: self._movej_ik,
            Cmd.MOVEL: lambda d, n: self._start(self._move_linear(pose_to_T(d[0:6]), d[6], d[7])),
            Cmd.MOVEL_FK: self._movel_fk,
            Cmd.SET_PAYLOAD: self._set_payload,
            Cmd.FORCE_MODE_SET_DAMPING: self._set_damping,
            Cmd.FORCE_MODE_SET_GAIN_SCALING: self._set_gain_scaling,
            Cmd.GET_STEPTIME: lambda d, n: self._answer([self.dt]),
            Cmd.SET_TCP: self._set_tcp,
            Cmd.GET_INVERSE_KINEMATICS_ARGS: lambda d, n: self._answer(
                self.ik(pose_to_T(d[0:6]), np.array(d[6:12]))
            ),
            Cmd.GET_INVERSE_KINEMATICS_DEFAULT: lambda d, n: self._answer(
                self.ik(pose_to_T(d[0:6]), self.robot.joint_positions())
            ),
            Cmd.PROTECTIVE_STOP: lambda d, n: self.ctl.protective_stop(
                "protective_stop() called by the program"
            ),
            Cmd.IS_POSE_WITHIN_SAFETY_LIMITS: lambda d, n: self._answer_flag(True),
            Cmd.IS_JOINTS_WITHIN_SAFETY_LIMITS: lambda d, n: self._answer_flag(
                self.kin.within_limits(np.array(d[0:6]))
            ),
            Cmd.GET_JOINT_TORQUES: lambda d, n: self._answer([0.0] * 6),  # not modelled
            Cmd.GET_TCP_OFFSET: lambda d, n: self._answer(T_to_pose(self.ctl.tcp_offset)),
            Cmd.GET_FORWARD_KINEMATICS_DEFAULT: lambda d, n: self._answer(
                T_to_pose(self.fk_active(self.robot.joint_positions()))
            ),
            Cmd.GET_FORWARD_KINEMATICS_ARGS: lambda d, n: self._answer(
                T_to_pose(self.kin.fk(np.array(d[0:6]), "flange") @ pose_to_T(d[6:12]))
            ),
            Cmd.IS_STEADY: lambda d, n: self._answer_flag(
                float(np.max(np.abs(self.robot.joint_velocities()))) < 1e-3
            ),
            Cmd.GET_ACTUAL_TOOL_FLANGE_POSE: lambda d, n: self._answer(
                T_to_pose(self.ctl.base_T_flange())
            ),
        }
        for cmd in ACCEPTED_ONLY:
            self.handlers[cmd] = lambda d, n: None

    # --- the program ----------------------------------------------------------------------------
    def load(self) -> None:
        """The program starts: the script's start-up defaults, the arm held."""
        self.executing = False
        self.op = None
        self.mode = "idle"
        self.force_servo = False
        self.damping, self.gain_scaling = 0.025, 0.5
        self.out_int[0] = 1

    def halt(self) -> None:
        """Safety stop: no motion generator, no motion mode, no force mode."""
        self.op = None
        self.mode = "idle"
        self.force_cmd = None
        self.force_servo = False

    def end(self) -> None:
        """The program has ended: no command executing, no handshake."""
        self.executing = False
        self.op = None
        self.out_int[0] = 0

    def step(self, ins: dict[str, Any]) -> None:
        """One cycle of the script's main loop (the caller checks that the program runs)."""
        if self.op is not None:
            try:
                next(self.op)
                return
            except StopIteration:
                self.op = None
                self.out_int[0] = 2  # signal_done_with_cmd
                return
        cmd = int(ins.get("input_int_register_0", 0))
        if cmd in REALTIME_COMMANDS:
            self.process(cmd, ins)
            self.out_int[0] = 1
        elif cmd == Cmd.NO_CMD:
            self.executing = False
            self.out_int[0] = 1
        elif not self.executing:
            self.executing = True
            self.process(cmd, ins)
            if cmd == Cmd.STOP_SCRIPT:
                self.ctl.end_program("stopScript received")
            elif self.op is None:
                self.out_int[0] = 2

    def process(self, cmd: int, ins: dict[str, Any]) -> None:
        d = [float(ins.get(f"input_double_register_{i}", 0.0)) for i in range(18)]
        n = [int(ins.get(f"input_int_register_{i}", 0)) for i in range(8)]
        handler = self.handlers.get(cmd)
        if handler is None:
            self.ctl.note(f"command {cmd} is not simulated")
            return
        handler(d, n)

    def motion_step(self) -> None:
        """The script's servo thread: stream the current target (servo / speed modes)."""
        if self.op is not None:
            return
        if self.mode == "servo":
            self.robot.servo_joints(self.servo_target)
        elif self.mode == "speed":
            q = self.robot.joint_positions()
            qd = self.speed if self.speed_joint else self.kin.dls(q, self.speed)
            self.robot.servo_joints(q + qd * self.dt)

    # --- handlers -------------------------------------------------------------------------------
    def _answer(self, values: Any) -> None:
        self.out_double[:] = [float(v) for v in values]

    def _answer_flag(self, ok: bool) -> None:
        self.out_int[1] = 1 if ok else 0

    def _start(self, op: Iterator[None]) -> None:
        self.op = op

    def _servoj(self, d: list[float], n: list[int]) -> None:
        self._servo_to(np.array(d[0:6]))

    def _servol(self, d: list[float], n: list[int]) -> None:  # IK seeded at the current target
        streaming = self.force_servo or self.mode == "servo"
        seed = self.servo_target if streaming else self.robot.joint_positions()
        self._servo_to(self.ik(pose_to_T(d[0:6]), seed))

    def _servo_to(self, q: np.ndarray) -> None:
        if self.mode == "force":  # the program motion of the held axes
            self.servo_target, self.force_servo = q, True
            self.robot.servo_joints(q)
            return
        self._enter_mode("servo")
        seq = self.ctl.board.input_seq
        if seq != self._received_seq or self._received is None:  # a new servoJ this cycle
            if self._received is not None and seq > self._received_seq:
                self._step = (q - self._received) / (seq - self._received_seq)
            else:
                self._step = np.zeros(6)
            self._received, self._received_seq, self._extrapolated = q, seq, 0
            self.servo_target = q
        elif self._extrapolated < LOOKAHEAD_CYCLES:
            # no new target this cycle (the client's period and ours drift apart): go on at the
            # rate of the last targets for at most LOOKAHEAD_CYCLES, as servoJ's lookahead smooths
            # an uneven stream; holding would brake the servo to zero and the next target,
            # two steps on, would double its speed, shaking the tool
            self._extrapolated += 1
            self.servo_target = self.servo_target + self._step

    def _servo_stop(self, d: list[float], n: list[int]) -> None:
        if self.mode == "force":  # the servo thread ends; force mode goes on
            self.force_servo = False
            return
        self._stop(d, n)

    def _speedj(self, d: list[float], n: list[int]) -> None:
        self._enter_mode("speed")
        self.speed, self.speed_joint = np.array(d[0:6]), True

    def _speedl(self, d: list[float], n: list[int]) -> None:
        self._enter_mode("speed")
        self.speed, self.speed_joint = np.array(d[0:6]), False

    def _force_mode(self, d: list[float], n: list[int]) -> None:
        fm = ForceModeCommand(
            task_frame=pose_to_T(d[0:6]),
            selection=np.array(n[2:8], float),
            wrench=np.array(d[6:12]),
            limits=np.array(d[12:18]),
            damping=self.damping,
            gain_scaling=self.gain_scaling,
        )
        if n[1] != 2:
            self.ctl.note(f"force mode type {n[1]} simulated as type 2")
        self.force_cmd = fm
        self.mode = "force"
        self.robot.force_mode(fm)

    def _force_mode_stop(self, d: list[float], n: list[int]) -> None:  # end_force_mode(); stopl
        self.force_cmd = None
        self.robot.force_mode_stop()
        if self.force_servo:  # the servo thread goes on streaming its last target
            self.force_servo = False
            self.mode = "servo"
            return
        self.mode = "idle"
        self.op = self._settle()

    def _stop(self, d: list[float], n: list[int]) -> None:  # speedStop, servoStop, stopL/J, jog
        self.mode = "idle"
        self.force_cmd, self.force_servo = None, False
        self.robot.stop()
        self.op = self._settle()

    def _movej_ik(self, d: list[float], n: list[int]) -> None:
        q = self.ik(pose_to_T(d[0:6]), self.robot.joint_positions())
        self.op = self._move_joints(q, d[6], d[7])

    def _movel_fk(self, d: list[float], n: list[int]) -> None:
        self.op = self._move_linear(self.fk_active(np.array(d[0:6])), d[6], d[7])

    def _set_payload(self, d: list[float], n: list[int]) -> None:
        self.ctl.payload = (d[0], (d[1], d[2], d[3]))

    def _set_damping(self, d: list[float], n: list[int]) -> None:
        self.damping = d[0]

    def _set_gain_scaling(self, d: list[float], n: list[int]) -> None:
        self.gain_scaling = d[0]

    def _set_tcp(self, d: list[float], n: list[int]) -> None:
        self.ctl.tcp_offset = pose_to_T(d[0:6])

    def _enter_mode(self, mode: str) -> None:
        if self.mode != mode:
            if self.mode == "force":
                self.robot.force_mode_stop()
                self.force_cmd = None
                self.force_servo = False
            if mode == "servo":
                self.servo_target = self.robot.joint_positions()
                self._received, self._step = None, np.zeros(6)  # a new stream
            self.mode = mode

    # --- frames ---------------------------------------------------------------------------------
    def fk_active(self, q: np.ndarray) -> np.ndarray:
        """Pose of the installation's active TCP (``setTcp``) at joints ``q``."""
        return self.kin.fk(q, "flange") @ self.ctl.tcp_offset

    def ik(self, base_T_active: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Joints that put the active TCP at ``base_T_active``; unreachable -> protective stop."""
        target = base_T_active @ inv_T(self.ctl.tcp_offset) @ self.ctl.cell_flange_T_tcp
        try:
            return self.kin.ik(target, seed)
        except Exception as e:  # the real controller raises a protective stop on unreachable IK
            self.ctl.protective_stop(f"inverse kinematics failed: {e}")
            return np.asarray(seed, float)

    # --- motions (one step per cycle) -------------------------------------------------------------
    def _settle(self, max_time: float = 0.2) -> Iterator[None]:
        """Wait (as stopl/stopj do) until the arm has stopped or ``max_time`` passed [s]."""
        for _ in range(int(max_time / self.dt)):
            yield
            if float(np.max(np.abs(self.robot.joint_velocities()))) < 1e-2:
                return

    def _move_joints(self, q_goal: np.ndarray, v: float, a: float) -> Iterator[None]:
        """moveJ: trapezoidal profile on the leading joint [rad/s, rad/s²]."""
        self.mode = "idle"
        q0 = self.robot.joint_positions()
        dq = q_goal - q0
        dist = float(np.max(np.abs(dq)))
        for s in _trapezoid(dist, max(v, 1e-3), max(a, 1e-3), self.dt):
            self.robot.servo_joints(q0 + s * dq)
            yield
        yield from self._hold(q_goal)

    def _move_linear(self, goal: np.ndarray, v: float, a: float) -> Iterator[None]:
        """moveL: straight line of the active TCP, rotation by slerp [m/s, m/s²]."""
        self.mode = "idle"
        start = self.fk_active(self.robot.joint_positions())
        xi = log6(inv_T(start) @ goal)
        dist = max(
            float(np.linalg.norm(goal[:3, 3] - start[:3, 3])), 0.1 * float(np.linalg.norm(xi[3:]))
        )
        q = self.robot.joint_positions()
        for s in _trapezoid(dist, max(v, 1e-3), max(a, 1e-3), self.dt):
            q = self.ik(start @ exp6(s * xi), q)
            self.robot.servo_joints(q)
            yield
        yield from self._hold(q)

    def _hold(self, q: np.ndarray, max_time: float = 1.0) -> Iterator[None]:
        """The end of a move: hold ``q`` until the arm is there (or ``max_time`` passed [s])."""
        for _ in range(int(max_time / self.dt)):
            self.robot.servo_joints(q)
            yield
            if float(np.max(np.abs(self.robot.joint_positions() - q))) < 1e-4:
                break
        self.servo_target = self.robot.joint_positions()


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
