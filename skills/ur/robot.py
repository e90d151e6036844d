"""URRobot: the Robot protocol on a real UR5e (or a simulated controller) through ur_rtde.

- The clock is the 500 Hz control period: ``sync()`` ends a period with ``waitPeriod`` and
  starts the next with ``initPeriod``; ``time`` counts periods (``period`` per ``sync``).
- Joint servo streams ``servoJ`` (positional arguments only) once per period; TCP servo uses our
  own IK seeded at the current joints (``servoL`` re-solves IK on the controller without a seed).
- Force mode sets damping and gain scaling explicitly before ``forceMode`` (the uploaded script's
  defaults are 0.025 / 0.5, not URScript's); ``zero_ft`` tares before contact phases.
- The wrench: ``getActualTCPForce`` is the external force on the tool, at the TCP, in base-frame
  orientation; it is rotated into the TCP frame, given the protocol's sign (``wrench.sign``) and
  low-pass filtered at 9.37 Hz like the simulated wrench.
- Faults (protective stop, emergency stop, lost connection, stalled state stream, control script
  not running) are detected at every ``sync()``, latch, and make every motion call raise
  :class:`RobotFaultError`. Calls that wait for the controller's answer run with a time-out so a
  leaf can always fail within 100 ms. Reconnection is explicit (:meth:`URRobot.reconnect`); a
  protective stop is never unlocked by this class.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

import numpy as np

from tendtree.skills.errors import (
    ConfigError,
    ForceLimitError,
    RobotFaultError,
    SensorError,
    TendtreeError,
)
from tendtree.skills.filters import LowPass
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import CameraIntrinsics, Fault, ForceModeCommand
from tendtree.skills.transforms import T_to_pose, pose_to_T
from tendtree.skills.ur.calibration import CameraCalibration
from tendtree.skills.ur.config import URConfig

log = logging.getLogger(__name__)
T = TypeVar("T")

#: RTDE fields the backend reads (an explicit recipe keeps the 500 Hz stream small).
RECEIVE_VARIABLES = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "actual_TCP_force",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
    "robot_status_bits",
    "actual_digital_output_bits",
    "actual_digital_input_bits",
]
RUNTIME_PLAYING = 2
_SAFETY_MODE_NAMES = {
    1: "normal",
    2: "reduced",
    3: "protective stop",
    4: "recovery",
    5: "safeguard stop",
    6: "system emergency stop",
    7: "robot emergency stop",
    8: "violation",
    9: "fault",
    10: "validate joint id",
    11: "undefined",
    12: "automatic mode safeguard stop",
    13: "three-position enabling stop",
}


#: ur_rtde interfaces that could not be disconnected; destroying them would abort the process.
_UNCLOSABLE: list[Any] = []


def _import(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"the UR backend needs the '{name}' module of ur_rtde: pip install 'ur-rtde==1.6.5' "
            "(the version the simulated controller is tested against)"
        ) from e


class _Worker:
    """One daemon thread that runs blocking ur_rtde calls so the caller can stop waiting.

    (concurrent.futures joins its threads at interpreter exit, which would hang on a call the
    controller never answers; a daemon thread does not.)
    """

    def __init__(self) -> None:
        self._q: queue.Queue[tuple[Callable[..., Any], tuple[Any, ...], cf.Future[Any]] | None] = (
            queue.Queue()
        )
        self._thread = threading.Thread(target=self._run, name="ur-cmd", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            fn, args, fut = item
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(fn(*args))
                except BaseException as e:  # handed to the caller
                    fut.set_exception(e)

    def submit(self, fn: Callable[..., T], *args: Any) -> cf.Future[T]:
        fut: cf.Future[T] = cf.Future()
        self._q.put((fn, args, fut))
        return fut

    def shutdown(self, timeout: float = 0.5) -> None:
        self._q.put(None)
        self._thread.join(timeout)


class _FrameGrabber:
    """Reads a VideoCapture continuously in a thread and keeps the latest RGB frame."""

    def __init__(self, source: str) -> None:
        import cv2

        self._cv2 = cv2
        src: int | str = int(source) if source.strip().isdigit() else source
        self.cap = cv2.VideoCapture(src)
        if not self.cap.isOpened():
            raise SensorError(f"cannot open camera source {source!r} (device index or URL)")
        self._frame: np.ndarray | None = None
        self._count = 0
        self._lock = threading.Lock()
        self._new = threading.Condition(self._lock)
        self._running = True
        self.error = ""
        self._thread = threading.Thread(target=self._run, name="ur-camera", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            ok, frame = self.cap.read()
            if not ok:
                self.error = "camera stream ended"
                time.sleep(0.01)
                continue
            rgb = self._cv2.cvtColor(frame, self._cv2.COLOR_BGR2RGB)
            with self._new:
                self._frame = rgb
                self._count += 1
                self._new.notify_all()

    def wait_first(self, timeout: float) -> bool:
        with self._new:
            if self._frame is None:
                self._new.wait(timeout)
            return self._frame is not None

    def latest(self) -> np.ndarray | None:
        with self._lock:
            return None if self._frame is None else self._frame.copy()

    def close(self) -> None:
        self._running = False
        self._thread.join(2.0)
        self.cap.release()


class URRobot:
    """A UR5e driven through ur_rtde, implementing :class:`tendtree.skills.robot.Robot`.

    Construction does no I/O; :meth:`connect` (or ``with URRobot(cfg) as robot``) connects.

    Args:
        config: backend configuration (host, I/O pins, TCP, payload, limits).
        calibration: camera calibration; default: read from ``config.camera.calibration``.
        kinematics: kinematic model (TCP offset from ``config.tool``); default: no obstacles.
    """

    def __init__(
        self,
        config: URConfig | None = None,
        *,
        calibration: CameraCalibration | None = None,
        kinematics: Kinematics | None = None,
    ) -> None:
        self.config = config or URConfig()
        self._calibration = calibration
        flange_T_tcp = pose_to_T(np.array(self.config.tool.tcp_offset))
        self._kin = kinematics or Kinematics(flange_T_tcp)
        if not np.allclose(self._kin.flange_T_tcp, flange_T_tcp, atol=1e-9):
            raise ConfigError(
                "kinematics.flange_T_tcp differs from tool.tcp_offset; build the "
                "kinematics with the configured TCP"
            )
        self._dt = 1.0 / self.config.connection.frequency_hz
        self._c: Any = None  # RTDEControlInterface
        self._r: Any = None  # RTDEReceiveInterface
        self._io: Any = None  # RTDEIOInterface
        self._camera: _FrameGrabber | None = None
        self._worker: _Worker | None = None
        self._lp = LowPass(self.config.wrench.cutoff_hz, self._dt, 6)
        self._reset_state()

    def _reset_state(self) -> None:
        self._time = 0.0
        self._t_start: Any = None
        self._q = np.zeros(6)
        self._qd = np.zeros(6)
        self._base_T_tcp = np.eye(4)
        self._wrench = np.zeros(6)
        self._do_bits = 0
        self._di_bits = 0
        self._last_ts = -1.0
        self._last_ts_change = 0.0
        self._fault = Fault.NONE
        self._reason = ""
        self._fault_time = 0.0
        self._q_cmd: np.ndarray | None = None
        self._in_force_mode = False
        self._fm_params: tuple[float, float] | None = None
        self.overruns = 0

    # --- connection ---------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._c is not None

    def connect(self) -> URRobot:
        """Connect the receive, control and I/O interfaces, set TCP and payload, open the camera.

        Raises:
            RobotFaultError: the controller cannot be reached after ``connection.connect_retries``
                attempts, or reports a protective/emergency stop.
        """
        if self._c is not None:
            return self
        cfg = self.config
        rtde_control = _import("rtde_control")
        rtde_receive = _import("rtde_receive")
        rtde_io = _import("rtde_io")
        host, freq = cfg.connection.host, cfg.connection.frequency_hz
        last: Exception | None = None
        for attempt in range(cfg.connection.connect_retries):
            try:
                self._r = rtde_receive.RTDEReceiveInterface(host, freq, RECEIVE_VARIABLES)
                self._refuse_if_stopped()
                self._c = rtde_control.RTDEControlInterface(host, freq)
                self._io = rtde_io.RTDEIOInterface(host)
                break
            except RuntimeError as e:  # ur_rtde reports connection problems as RuntimeError
                last = e
                self._close_interfaces()
                time.sleep(0.5 * (attempt + 1))
        else:
            raise RobotFaultError(
                f"cannot connect to the UR controller at {host}: {last}"
            ) from last
        self._worker = _Worker()
        self._reset_state()
        try:
            self._blocking("setTcp", self._c.setTcp, list(cfg.tool.tcp_offset), timeout=1.0)
            self._blocking(
                "setPayload",
                self._c.setPayload,
                cfg.tool.payload_kg,
                list(cfg.tool.payload_cog_m),
                timeout=1.0,
            )
            self._poll()
            self._lp.reset(self._raw_wrench_tcp())
            self._wrench = self._raw_wrench_tcp()
            if self._fault is not Fault.NONE:
                raise RobotFaultError(f"robot not ready: {self._reason}")
            if cfg.camera.enabled:
                if self._calibration is None:
                    self._calibration = CameraCalibration.load(cfg.resolve(cfg.camera.calibration))
                self._camera = _FrameGrabber(cfg.camera.source)
                if not self._camera.wait_first(cfg.camera.first_frame_timeout_s):
                    raise SensorError(
                        f"no image from camera {cfg.camera.source!r} within "
                        f"{cfg.camera.first_frame_timeout_s} s"
                    )
        except Exception:
            self.disconnect()
            raise
        self._t_start = self._c.initPeriod()
        return self

    def _refuse_if_stopped(self) -> None:
        """Before uploading the control script: a stopped robot is a person's job, not a retry's."""
        r = self._r
        t_end = time.monotonic() + 1.0
        while r.getTimestamp() == 0.0 and time.monotonic() < t_end:
            time.sleep(0.005)
        why = ""
        if r.isEmergencyStopped():
            why = "emergency stop is active: release it and power the robot on"
        elif r.isProtectiveStopped():
            why = (
                "protective stop is active: clear its cause, unlock it on the teach pendant, "
                "then reconnect()"
            )
        if why:
            self._close_interfaces()
            raise RobotFaultError(
                f"cannot connect to the UR controller at {self.config.connection.host}: {why}"
            )

    def reconnect(self) -> URRobot:
        """Explicit recovery: disconnect everything and connect again (uploads the script).

        A protective stop must have been unlocked by a person first (teach pendant, or the
        dashboard after checking the cell); otherwise this raises RobotFaultError.
        """
        self.disconnect()
        return self.connect()

    def _close_interfaces(self, timeout: float = 5.0) -> None:
        """Disconnect the three interfaces, bounded in time.

        After a lost connection ur_rtde 1.6.5's RTDEIO/RTDEReceive still hold a dead socket:
        ``disconnect()`` raises and their destructor later aborts the process ("write: Broken
        pipe"). They are reconnected first and then closed; an interface that cannot be closed
        (controller unreachable) is kept alive in ``_UNCLOSABLE`` instead of being destroyed.
        """
        ifaces = [
            (n, i)
            for n, i in (("io", self._io), ("control", self._c), ("receive", self._r))
            if i is not None
        ]
        lost = self._fault is Fault.DISCONNECTED
        self._c = self._r = self._io = None
        if not ifaces:
            return

        def close_all() -> None:
            for name, iface in ifaces:
                try:
                    if name != "control" and (lost or not iface.isConnected()):
                        iface.reconnect()
                    iface.disconnect()
                except RuntimeError as e:
                    log.warning(
                        "ur_rtde %s interface could not be closed (%s); keeping it", name, e
                    )
                    _UNCLOSABLE.append(iface)

        t = threading.Thread(target=close_all, name="ur-close", daemon=True)
        t.start()
        t.join(timeout)
        if t.is_alive():
            log.warning(
                "closing the ur_rtde interfaces takes longer than %.0f s; leaving it", timeout
            )
            _UNCLOSABLE.extend(i for _, i in ifaces)

    def disconnect(self) -> None:
        """Stop the robot (when it can be reached), close the camera and all interfaces."""
        if self._c is not None and self._fault is Fault.NONE:
            try:
                self.stop()
            except TendtreeError:
                pass
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if self._worker is not None:
            self._worker.shutdown()
            self._worker = None
        self._close_interfaces()

    def __enter__(self) -> URRobot:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _blocking(
        self, name: str, fn: Callable[..., T], *args: Any, timeout: float | None = None
    ) -> T:
        """Run a ur_rtde call that waits for the controller's answer, with a time-out [s].

        The call runs in the worker thread (ur_rtde releases the GIL); if the controller does
        not answer in time the robot is marked DISCONNECTED and RobotFaultError is raised.
        """
        if self._worker is None:
            raise RobotFaultError(f"{name}: not connected")
        limit = 0.09 if timeout is None else timeout
        fut = self._worker.submit(fn, *args)
        try:
            return fut.result(timeout=limit)
        except cf.TimeoutError:
            self._set_fault(
                Fault.DISCONNECTED,
                f"the controller did not answer {name} within {limit * 1e3:.0f} ms",
            )
            raise RobotFaultError(self._reason) from None
        except RuntimeError as e:
            raise self._lost(name, e) from e

    def _lost(self, name: str, e: Exception) -> RobotFaultError:
        """ur_rtde raised (socket closed under it): the connection is lost."""
        self._set_fault(
            Fault.DISCONNECTED,
            f"lost the connection to the controller during {name} (ur_rtde: {e})",
        )
        return RobotFaultError(self._reason)

    def _rt(self, name: str, fn: Callable[..., T], *args: Any) -> T:
        """A real-time (fire-and-forget) ur_rtde call; a RuntimeError means a lost connection."""
        try:
            return fn(*args)
        except RuntimeError as e:
            raise self._lost(name, e) from e

    # --- clock --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def period(self) -> float:
        return self._dt

    def sync(self) -> None:
        """End this control period (``waitPeriod``), start the next and read the new state."""
        if self._c is None:
            raise RobotFaultError("sync: not connected (call connect())")
        if self._t_start is not None:
            if (time.perf_counter() - self._period_wall) > 1.5 * self._dt:
                self.overruns += 1
            self._c.waitPeriod(self._t_start)
        self._t_start = self._c.initPeriod()
        self._period_wall = time.perf_counter()
        self._time += self._dt
        self._poll()

    _period_wall = 0.0

    # --- state --------------------------------------------------------------------------------
    def _raw_wrench_tcp(self) -> np.ndarray:
        w = np.asarray(self._r.getActualTCPForce(), float)
        R = self._base_T_tcp[:3, :3]
        return self.config.wrench.sign * np.concatenate([R.T @ w[:3], R.T @ w[3:]])

    def _poll(self) -> None:
        r = self._r
        if self._fault is Fault.NONE:
            if not r.isConnected():
                self._set_fault(
                    Fault.DISCONNECTED,
                    "lost the connection to the controller (RTDE receive interface disconnected)",
                )
        ts = float(r.getTimestamp())
        if ts != self._last_ts:
            self._last_ts = ts
            self._last_ts_change = self._time
            self._q = np.asarray(r.getActualQ(), float)
            self._qd = np.asarray(r.getActualQd(), float)
            self._base_T_tcp = pose_to_T(np.asarray(r.getActualTCPPose(), float))
            self._do_bits = int(r.getActualDigitalOutputBits())
            self._di_bits = int(r.getActualDigitalInputBits())
            self._wrench = self._lp(self._raw_wrench_tcp())
        if self._fault is not Fault.NONE:
            return
        stalled = self._time - self._last_ts_change
        if stalled > self.config.connection.stall_timeout_s:
            self._set_fault(
                Fault.DISCONNECTED,
                f"RTDE state stream stalled: no new state for {stalled * 1e3:.0f} ms",
            )
        elif r.isEmergencyStopped():
            self._set_fault(
                Fault.EMERGENCY_STOP,
                f"emergency stop ({_SAFETY_MODE_NAMES.get(r.getSafetyMode(), 'unknown')})",
            )
        elif r.isProtectiveStopped():
            self._set_fault(
                Fault.PROTECTIVE_STOP,
                "protective stop reported by the controller: "
                "clear its cause, then unlock it on the teach pendant",
            )
        elif int(r.getSafetyMode()) not in (1, 2):
            mode = int(r.getSafetyMode())
            self._set_fault(
                Fault.FAULT, f"safety mode {mode} ({_SAFETY_MODE_NAMES.get(mode, '?')})"
            )
        elif int(r.getRuntimeState()) != RUNTIME_PLAYING:
            self._set_fault(
                Fault.FAULT,
                "the ur_rtde control script is not running on the "
                f"controller (runtime state {int(r.getRuntimeState())})",
            )

    def _set_fault(self, fault: Fault, reason: str) -> None:
        if self._fault is not Fault.NONE:
            return
        self._fault, self._reason, self._fault_time = fault, reason, self._time
        log.error("UR fault at t=%.3f s: %s", self._time, reason)
        self._halt_without_waiting()

    def _halt_without_waiting(self) -> None:
        """Command a stop with real-time (fire-and-forget) calls only: they cannot block."""
        c = self._c
        if c is None or self._fault in (Fault.PROTECTIVE_STOP, Fault.EMERGENCY_STOP):
            return  # the robot's safety system has stopped it already
        try:
            if self._in_force_mode:  # hold every axis: no compliant axis, no motion
                c.forceMode(
                    T_to_pose(self._base_T_tcp).tolist(),
                    [0] * 6,
                    [0.0] * 6,
                    2,
                    [0.005, 0.005, 0.005, 0.02, 0.02, 0.02],
                )
            elif self._q_cmd is not None:
                c.servoJ(
                    self._q.tolist(),
                    0.0,
                    0.0,
                    self._dt,
                    self.config.servo.lookahead_time,
                    self.config.servo.gain,
                )
        except RuntimeError:
            pass

    @property
    def kinematics(self) -> Kinematics:
        return self._kin

    def joint_positions(self) -> np.ndarray:
        return self._q.copy()

    def joint_velocities(self) -> np.ndarray:
        return self._qd.copy()

    def tcp_pose(self) -> np.ndarray:
        return self._base_T_tcp.copy()

    def wrench(self) -> np.ndarray:
        return self._wrench.copy()

    def fault(self) -> Fault:
        return self._fault

    def fault_reason(self) -> str:
        return self._reason

    @property
    def fault_time(self) -> float:
        """Robot time [s] at which the current fault was detected."""
        return self._fault_time

    def _require_ok(self, what: str) -> None:
        if self._c is None:
            raise RobotFaultError(f"{what}: not connected (call connect())")
        if self._fault is not Fault.NONE:
            raise RobotFaultError(f"{what} refused: {self._fault.value}: {self._reason}")

    # --- motion -------------------------------------------------------------------------------
    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        """Stream one joint target [rad]; clipped to the joint limits and to
        ``limits.max_joint_speed`` relative to the previous target. Returns what was sent."""
        self._require_ok("servo_joints")
        q = np.asarray(q, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"servo_joints needs 6 finite joint positions, got {q!r}")
        if self._in_force_mode:
            raise RobotFaultError("servo_joints during force mode: call force_mode_stop() first")
        q = np.clip(q, self._kin.q_min, self._kin.q_max)
        prev = self._q if self._q_cmd is None else self._q_cmd
        if self.config.limits.enforce:
            step = self.config.limits.max_joint_speed * self._dt
            q = prev + np.clip(q - prev, -step, step)
        s = self.config.servo
        if not self._rt(
            "servoJ", self._c.servoJ, q.tolist(), 0.0, 0.0, self._dt, s.lookahead_time, s.gain
        ):
            self._poll()
            raise RobotFaultError(
                f"servoJ rejected by the controller: {self._reason or 'not running'}"
            )
        self._q_cmd = q
        return q.copy()

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        """Stream one TCP target via our IK seeded at the current joints."""
        self._require_ok("servo_tcp")
        seed = self._q if self._q_cmd is None else self._q_cmd
        return self.servo_joints(self._kin.ik(np.asarray(base_T_tcp, float), seed))

    def _check_force_limits(self, command: ForceModeCommand) -> None:
        lim = self.config.limits
        if not lim.enforce:
            return
        sel = np.asarray(command.selection, float) > 0.5
        w = np.abs(np.asarray(command.wrench, float)) * sel
        f, m = float(np.linalg.norm(w[:3])), float(np.linalg.norm(w[3:]))
        if f > lim.max_force:
            raise ForceLimitError(
                f"force-mode force {f:.1f} N exceeds limits.max_force = {lim.max_force} N"
            )
        if m > lim.max_torque:
            raise ForceLimitError(
                f"force-mode torque {m:.2f} N·m exceeds limits.max_torque = {lim.max_torque} N·m"
            )
        v = float(np.max(np.abs(np.asarray(command.limits, float)[:3]) * sel[:3], initial=0.0))
        if v > lim.max_force_mode_speed:
            raise ForceLimitError(
                f"force-mode speed limit {v:.3f} m/s exceeds "
                f"limits.max_force_mode_speed = {lim.max_force_mode_speed} m/s"
            )

    def force_mode(self, command: ForceModeCommand) -> None:
        """Enter/update force mode; damping and gain scaling are sent explicitly whenever they
        change (and before the first ``forceMode``)."""
        self._require_ok("force_mode")
        self._check_force_limits(command)
        params = (float(command.damping), float(command.gain_scaling))
        if params != self._fm_params:
            if not 0.0 <= params[0] <= 1.0 or not 0.0 <= params[1] <= 2.0:
                raise ForceLimitError(
                    f"force-mode damping {params[0]} must be in [0, 1] and gain "
                    f"scaling {params[1]} in [0, 2]"
                )
            if self._q_cmd is not None and not self._in_force_mode:
                self._blocking("servoStop", self._c.servoStop, 10.0)
                self._q_cmd = None
            ok1 = self._blocking("forceModeSetDamping", self._c.forceModeSetDamping, params[0])
            ok2 = self._blocking(
                "forceModeSetGainScaling", self._c.forceModeSetGainScaling, params[1]
            )
            if not (ok1 and ok2):
                self._poll()
                raise RobotFaultError(
                    f"force-mode parameters rejected: {self._reason or 'unknown'}"
                )
            self._fm_params = params
        elif self._q_cmd is not None and not self._in_force_mode:
            self._blocking("servoStop", self._c.servoStop, 10.0)
            self._q_cmd = None
        ok = self._rt(
            "forceMode",
            self._c.forceMode,
            T_to_pose(np.asarray(command.task_frame, float)).tolist(),
            [int(round(s)) for s in command.selection],
            [float(v) for v in command.wrench],
            2,
            [float(v) for v in command.limits],
        )
        if not ok:
            self._poll()
            raise RobotFaultError(
                f"forceMode rejected by the controller: {self._reason or 'unknown'}"
            )
        self._in_force_mode = True

    def force_mode_stop(self) -> None:
        """Leave force mode and hold the current pose. While faulted it behaves like ``stop()``
        (never raises: a leaf cleaning up after a fault must not crash the tree)."""
        if self._c is None:
            return
        if self._fault is not Fault.NONE:
            self.stop()
            return
        if self._in_force_mode:
            self._blocking("forceModeStop", self._c.forceModeStop, timeout=0.3)
            self._in_force_mode = False
        self._q_cmd = None

    def zero_ft(self) -> None:
        """Tare the wrist F/T sensor (``zeroFtSensor``) and restart the filter at zero."""
        self._require_ok("zero_ft")
        if not self._blocking("zeroFtSensor", self._c.zeroFtSensor):
            self._poll()
            raise RobotFaultError(f"zeroFtSensor rejected: {self._reason or 'unknown'}")
        self._lp.reset(np.zeros(6))
        self._wrench = np.zeros(6)

    def stop(self) -> None:
        """Stop servo and force mode and hold. While faulted, only real-time commands are sent
        (or nothing, when the robot's own safety system already stopped it)."""
        if self._c is None:
            return
        if self._fault is not Fault.NONE:
            self._halt_without_waiting()
            self._q_cmd = None
            self._in_force_mode = False
            return
        if self._in_force_mode:
            self._blocking("forceModeStop", self._c.forceModeStop, timeout=0.3)
            self._in_force_mode = False
        elif self._q_cmd is not None:
            self._blocking("servoStop", self._c.servoStop, 10.0, timeout=0.3)
        self._q_cmd = None

    # --- tool ---------------------------------------------------------------------------------
    def set_suction(self, on: bool) -> None:
        """Switch the pump output (tool or standard/configurable DO); read back with suction_on().
        Switching on is refused while faulted; switching off is always attempted."""
        if self._io is None:
            raise RobotFaultError("set_suction: not connected")
        if on:
            self._require_ok("set_suction(on)")
        s = self.config.suction
        setter = {
            "tool": self._io.setToolDigitalOut,
            "standard": self._io.setStandardDigitalOut,
            "configurable": self._io.setConfigurableDigitalOut,
        }[s.output]
        try:
            accepted = setter(s.pin, bool(on))
        except RuntimeError as e:
            raise self._lost("set_suction", e) from e
        if not accepted and on:
            raise RobotFaultError("the controller did not accept the suction output")

    def suction_on(self) -> bool:
        return bool(self._do_bits >> self.config.suction.output_bit & 1)

    def suction_sealed(self) -> bool:
        bit = self.config.suction.vacuum_bit
        if bit is None:
            return self.suction_on()
        return bool(self._di_bits >> bit & 1)

    # --- camera -------------------------------------------------------------------------------
    def _calib(self) -> CameraCalibration:
        if self._calibration is None:
            cfg = self.config
            self._calibration = CameraCalibration.load(cfg.resolve(cfg.camera.calibration))
        return self._calibration

    def camera_image(self) -> np.ndarray:
        """Latest RGB frame (H, W, 3) uint8; its size must match the calibration."""
        if self._camera is None:
            raise SensorError("camera_image: no camera open (camera.enabled and connect())")
        img = self._camera.latest()
        if img is None:
            raise SensorError(f"camera_image: no frame yet ({self._camera.error or 'waiting'})")
        k = self._calib().intrinsics
        if img.shape[:2] != (k.height, k.width):
            raise SensorError(
                f"camera image {img.shape[1]}x{img.shape[0]} does not match the "
                f"calibration {k.width}x{k.height}"
            )
        return img

    def camera_intrinsics(self) -> CameraIntrinsics:
        return self._calib().intrinsics

    def tcp_T_cam(self) -> np.ndarray:
        return np.array(self._calib().tcp_T_cam, dtype=float)

    @property
    def calibration_path(self) -> Path:
        return self.config.resolve(self.config.camera.calibration)
