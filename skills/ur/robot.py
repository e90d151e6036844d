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
- Every ur_rtde object lives in a driver process of its own (:mod:`tendtree.skills.ur.driver`):
  a crash inside ur_rtde is a lost connection for the tree, never the end of the process that
  ticks it. One request per real-time call, one state exchange per period.
- Faults (protective stop, emergency stop, lost connection, stalled state stream, control script
  not running, a driver process that died or stopped answering) are detected at every
  ``sync()``, latch, and make every motion call raise :class:`RobotFaultError`. Every call to
  the driver has a deadline, so a leaf can always fail within 100 ms. Reconnection is explicit
  (:meth:`URRobot.reconnect`); a protective stop is never unlocked by this class.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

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
from tendtree.skills.ur.codes import RuntimeState, SafetyMode
from tendtree.skills.ur.config import URConfig
from tendtree.skills.ur.driver import (
    STATE_FIELDS,
    DriverDied,
    DriverError,
    DriverProcess,
    DriverTimeout,
)
from tendtree.skills.ur.mjpeg import StampedMjpegReader

log = logging.getLogger(__name__)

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
#: Deadlines of driver calls [s]: real-time calls and the period's state exchange (a stalled
#: stream fails a leaf within 100 ms), and calls that wait for the script's handshake
#: (``forceModeSetDamping``, ``zeroFtSensor``: several control periods plus the host's and the
#: network's delays; the arm holds while they wait, nothing is streamed).
RT_TIMEOUT_S = 0.09
SYNC_TIMEOUT_S = 0.09
BLOCKING_TIMEOUT_S = 0.3


def _require_ur_rtde() -> None:
    """Fail early, in the caller, when ur_rtde is missing (the driver process imports it)."""
    for name in ("rtde_control", "rtde_receive", "rtde_io"):
        if importlib.util.find_spec(name) is None:
            raise ImportError(
                f"the UR backend needs the '{name}' module of ur_rtde: pip install "
                "'ur-rtde==1.6.5' (the version the simulated controller is tested against)"
            )


class _FrameGrabber:
    """Reads a camera continuously in a thread and keeps the latest RGB frame and its exposure
    time on the controller's clock (NaN when the source does not stamp its frames).

    Args:
        source: a device index or a URL (``cv2.VideoCapture``).
        stamped: the source is an MJPEG-over-HTTP stream whose parts carry the exposure time
            (:class:`~tendtree.skills.ur.mjpeg.StampedMjpegReader`).
    """

    def __init__(self, source: str, stamped: bool = False) -> None:
        import cv2

        self._cv2 = cv2
        self.cap: Any = None
        self.reader: StampedMjpegReader | None = None
        if stamped:
            self.reader = StampedMjpegReader(source)
        else:
            src: int | str = int(source) if source.strip().isdigit() else source
            self.cap = cv2.VideoCapture(src)
            if not self.cap.isOpened():
                raise SensorError(f"cannot open camera source {source!r} (device index or URL)")
        self._frame: np.ndarray | None = None
        self._stamp = math.nan
        self._count = 0
        self._lock = threading.Lock()
        self._new = threading.Condition(self._lock)
        self._running = True
        self.error = ""
        self._thread = threading.Thread(target=self._run, name="ur-camera", daemon=True)
        self._thread.start()

    def _read(self) -> tuple[bool, Any, float]:
        if self.reader is not None:
            return self.reader.read()
        ok, frame = self.cap.read()
        return ok, frame, math.nan

    def _run(self) -> None:
        while self._running:
            ok, frame, stamp = self._read()
            if not ok:
                self.error = "camera stream ended"
                time.sleep(0.01)
                continue
            rgb = self._cv2.cvtColor(frame, self._cv2.COLOR_BGR2RGB)
            with self._new:
                self._frame = rgb
                self._stamp = stamp
                self._count += 1
                self._new.notify_all()

    def wait_first(self, timeout: float) -> bool:
        with self._new:
            if self._frame is None:
                self._new.wait(timeout)
            return self._frame is not None

    def latest(self) -> tuple[np.ndarray | None, float]:
        """A copy of the newest frame and its exposure time [s] (NaN: unknown)."""
        with self._lock:
            return (None if self._frame is None else self._frame.copy()), self._stamp

    def close(self) -> None:
        self._running = False
        if self.reader is not None:
            self.reader.close()  # unblocks a read in progress
        self._thread.join(2.0)
        if self.cap is not None:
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
        self._drv: DriverProcess | None = None  # the process that owns the ur_rtde interfaces
        self._camera: _FrameGrabber | None = None
        self._lp = LowPass(self.config.wrench.cutoff_hz, self._dt, 6)
        self._reset_state()

    def _reset_state(self) -> None:
        self._time = 0.0
        self._period_wall = 0.0
        self._q = np.zeros(6)
        self._qd = np.zeros(6)
        self._base_T_tcp = np.eye(4)
        self._force_base = np.zeros(6)
        self._wrench = np.zeros(6)
        self._do_bits = 0
        self._di_bits = 0
        self._last_ts = -1.0
        self._frame_stamp = math.nan  # exposure time of the last frame given [s], controller clock
        self._last_ts_change = 0.0
        self._fault = Fault.NONE
        self._reason = ""
        self._fault_time = 0.0
        self._q_cmd: np.ndarray | None = None
        # the kind of streamed command the controller may not have read yet (and the state
        # timestamp when it was sent), and one of another kind held until it has
        self._streamed: str | None = None
        self._streamed_ts = 0.0
        self._deferred: tuple[str, str, tuple[Any, ...]] | None = None
        self._in_force_mode = False
        self._fm_params: tuple[float, float] | None = None
        self.overruns = 0

    # --- connection ---------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._drv is not None

    @property
    def driver_pid(self) -> int | None:
        """Process id of the ur_rtde driver process (None while disconnected)."""
        return None if self._drv is None else self._drv.pid

    def connect(self) -> URRobot:
        """Start the driver process, connect the receive, control and I/O interfaces in it, set
        TCP and payload, open the camera. Every attempt has a deadline
        (``connection.connect_timeout_s``): a controller that does not answer (or a stalled
        state stream) fails the attempt instead of hanging.

        Raises:
            RobotFaultError: the controller cannot be reached after ``connection.connect_retries``
                attempts, or reports a protective/emergency stop.
        """
        if self._drv is not None:
            return self
        _require_ur_rtde()
        cfg = self.config
        host = cfg.connection.host
        last = ""
        for attempt in range(cfg.connection.connect_retries):
            drv = DriverProcess()
            try:
                warning = drv.call(
                    "connect",
                    {
                        "host": host,
                        "frequency_hz": cfg.connection.frequency_hz,
                        "variables": RECEIVE_VARIABLES,
                        "rt_priority": cfg.connection.rt_priority,
                    },
                    timeout=cfg.connection.connect_timeout_s,
                )
                if warning:
                    log.warning(warning)
            except DriverError as e:
                drv.kill()
                if e.kind == "refused":  # a stopped robot is a person's job, not a retry's
                    raise RobotFaultError(
                        f"cannot connect to the UR controller at {host}: {e}"
                    ) from None
                last = str(e)
            except (DriverTimeout, DriverDied) as e:
                drv.kill()
                last = (
                    f"no answer within connection.connect_timeout_s = "
                    f"{cfg.connection.connect_timeout_s} s"
                    if isinstance(e, DriverTimeout)
                    else str(e)
                )
            else:
                self._drv = drv
                break
            if attempt + 1 < cfg.connection.connect_retries:
                time.sleep(0.5 * (attempt + 1))
        else:
            raise RobotFaultError(f"cannot connect to the UR controller at {host}: {last}")
        self._reset_state()
        try:
            self._blocking("setTcp", "c", "setTcp", list(cfg.tool.tcp_offset), timeout=1.0)
            self._blocking(
                "setPayload",
                "c",
                "setPayload",
                cfg.tool.payload_kg,
                list(cfg.tool.payload_cog_m),
                timeout=1.0,
            )
            self._exchange("state")
            self._lp.reset(self._raw_wrench_tcp())
            self._wrench = self._raw_wrench_tcp()
            if self._fault is not Fault.NONE:
                raise RobotFaultError(f"robot not ready: {self._reason}")
            if cfg.camera.enabled:
                if self._calibration is None:
                    self._calibration = CameraCalibration.load(cfg.resolve(cfg.camera.calibration))
                self._camera = _FrameGrabber(cfg.camera.source, cfg.camera.stamped)
                if not self._camera.wait_first(cfg.camera.first_frame_timeout_s):
                    raise SensorError(
                        f"no image from camera {cfg.camera.source!r} within "
                        f"{cfg.camera.first_frame_timeout_s} s"
                    )
            self._exchange("sync")  # starts the first period (initPeriod in the driver)
        except Exception:
            self.disconnect()
            raise
        self._period_wall = time.perf_counter()
        return self

    def reconnect(self) -> URRobot:
        """Explicit recovery: end the driver process and connect again with a new one (uploads
        the script). ur_rtde's own ``reconnect()`` is never used (see
        :mod:`tendtree.skills.ur.driver` for why).

        A protective stop must have been unlocked by a person first (teach pendant, or the
        dashboard after checking the cell); otherwise this raises RobotFaultError.
        """
        self.disconnect()
        return self.connect()

    def disconnect(self) -> None:
        """Stop the robot (when it can be reached), close the camera and end the driver process.

        After a lost connection the driver process is killed at once (the OS closes its
        sockets); otherwise its interfaces disconnect cleanly, bounded to 2 s.
        """
        if self._drv is not None and self._fault is Fault.NONE:
            try:
                self.stop()
            except TendtreeError:
                pass
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        drv, self._drv = self._drv, None
        if drv is not None:
            if self._fault is Fault.DISCONNECTED:
                drv.kill()
            else:
                drv.close(timeout=2.0)

    def __enter__(self) -> URRobot:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _call(self, name: str, op: str, *args: Any, timeout: float) -> Any:
        """One request to the driver process; every way it can fail becomes a latched fault."""
        if self._drv is None:
            raise RobotFaultError(f"{name}: not connected (call connect())")
        try:
            return self._drv.call(op, *args, timeout=timeout)
        except DriverTimeout:
            self._set_fault(
                Fault.DISCONNECTED,
                f"lost the connection to the controller: the driver did not answer {name} "
                f"within {timeout * 1e3:.0f} ms",
            )
        except DriverDied as e:
            self._set_fault(Fault.DISCONNECTED, f"lost the connection to the controller: {e}")
        except DriverError as e:
            self._set_fault(
                Fault.DISCONNECTED,
                f"lost the connection to the controller during {name} (ur_rtde: {e})",
            )
        raise RobotFaultError(self._reason)

    def _blocking(
        self, name: str, iface: str, method: str, *args: Any, timeout: float | None = None
    ) -> Any:
        """A ur_rtde call that waits for the controller's answer, with a time-out [s] (run in the
        driver's worker thread, so real-time calls still pass while it waits)."""
        limit = BLOCKING_TIMEOUT_S if timeout is None else timeout
        out = self._call(name, "block", iface, method, list(args), timeout=limit)
        self._streamed = None  # the controller has read everything sent before it
        return out

    def _stream(self, iface: str, method: str, *args: Any) -> None:
        """A streaming command (``servoJ``, ``forceMode``): sent without waiting; a refusal comes
        back with the next state and latches a fault there.

        The controller reads the command registers once a cycle, the latest write winning: a
        second kind of streamed command before it has read the first (``forceMode`` then
        ``servoJ``) would overwrite it, so it is held (the newest one) until the controller's
        state shows two cycles since the first was sent, at most ~4 ms."""
        if self._drv is None:
            raise RobotFaultError(f"{method}: not connected (call connect())")
        if self._streamed not in (None, method):
            self._deferred = (iface, method, args)
            return
        if self._streamed is None:
            self._streamed, self._streamed_ts = method, self._last_ts
        self._send_stream(iface, method, args)

    def _send_stream(self, iface: str, method: str, args: tuple[Any, ...]) -> None:
        assert self._drv is not None
        try:
            self._drv.send(iface, method, list(args))
        except DriverDied as e:
            self._set_fault(Fault.DISCONNECTED, f"lost the connection to the controller: {e}")
            raise RobotFaultError(self._reason) from None

    def _rt(self, name: str, iface: str, method: str, *args: Any) -> Any:
        """A real-time ur_rtde call (it returns at once in the driver)."""
        return self._call(name, "rt", iface, method, list(args), timeout=RT_TIMEOUT_S)

    # --- clock --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def period(self) -> float:
        return self._dt

    def sync(self) -> None:
        """End this control period (``waitPeriod``), start the next and read the new state."""
        if self._drv is None:
            raise RobotFaultError("sync: not connected (call connect())")
        if (time.perf_counter() - self._period_wall) > 1.5 * self._dt:
            self.overruns += 1
        try:
            self._exchange("sync")
        except RobotFaultError:
            pass  # latched: reported by fault(), motion calls refuse
        self._period_wall = time.perf_counter()
        self._time += self._dt
        if self._streamed is not None and self._last_ts - self._streamed_ts > 1.5 * self._dt:
            self._streamed = None  # the controller has read it
        if self._streamed is None and self._deferred is not None:
            deferred, self._deferred = self._deferred, None
            if self._fault is Fault.NONE:
                self._streamed, self._streamed_ts = deferred[1], self._last_ts
                try:
                    self._send_stream(*deferred)
                except RobotFaultError:
                    pass  # latched

    # --- state --------------------------------------------------------------------------------
    def _raw_wrench_tcp(self) -> np.ndarray:
        w = self._force_base
        R = self._base_T_tcp[:3, :3]
        return self.config.wrench.sign * np.concatenate([R.T @ w[:3], R.T @ w[3:]])

    def _exchange(self, op: str) -> None:
        """Read the state from the driver (``sync`` also paces the period) and check faults."""
        if self._fault is not Fault.NONE and not self._drv_alive():
            return
        state = self._call(op, op, timeout=SYNC_TIMEOUT_S)
        self._apply(dict(zip(STATE_FIELDS, state, strict=True)))

    def _drv_alive(self) -> bool:
        return self._drv is not None and self._drv.alive()

    def _apply(self, s: dict[str, Any]) -> None:
        if self._fault is Fault.NONE and not s["connected"]:
            self._set_fault(
                Fault.DISCONNECTED,
                "lost the connection to the controller (RTDE receive interface disconnected)",
            )
        ts = float(s["timestamp"])
        if ts != self._last_ts:
            self._last_ts = ts
            self._last_ts_change = self._time
            self._q = np.asarray(s["q"], float)
            self._qd = np.asarray(s["qd"], float)
            self._base_T_tcp = pose_to_T(np.asarray(s["tcp_pose"], float))
            self._do_bits = int(s["digital_output_bits"])
            self._di_bits = int(s["digital_input_bits"])
            self._force_base = np.asarray(s["tcp_force"], float)
            self._wrench = self._lp(self._raw_wrench_tcp())
        for method, why in s["failed_sends"]:
            if "RuntimeError" in why:  # ur_rtde raises when the socket has gone
                self._set_fault(
                    Fault.DISCONNECTED,
                    f"lost the connection to the controller during {method} (ur_rtde: {why})",
                )
            else:
                self._set_fault(Fault.FAULT, f"{method} {why}")
        if self._fault is not Fault.NONE:
            return
        stalled = self._time - self._last_ts_change
        safety = int(s["safety_mode"])
        if stalled > self.config.connection.stall_timeout_s:
            self._set_fault(
                Fault.DISCONNECTED,
                f"RTDE state stream stalled: no new state for {stalled * 1e3:.0f} ms",
            )
        elif s["emergency_stopped"]:
            self._set_fault(
                Fault.EMERGENCY_STOP,
                f"emergency stop ({SafetyMode.describe(safety)})",
            )
        elif s["protective_stopped"]:
            self._set_fault(
                Fault.PROTECTIVE_STOP,
                "protective stop reported by the controller: "
                "clear its cause, then unlock it on the teach pendant",
            )
        elif safety not in (SafetyMode.NORMAL, SafetyMode.REDUCED):
            self._set_fault(Fault.FAULT, f"safety mode {safety} ({SafetyMode.describe(safety)})")
        elif int(s["runtime_state"]) != RuntimeState.PLAYING:
            self._set_fault(
                Fault.FAULT,
                "the ur_rtde control script is not running on the "
                f"controller (runtime state {int(s['runtime_state'])})",
            )

    def _set_fault(self, fault: Fault, reason: str) -> None:
        if self._fault is not Fault.NONE:
            return
        self._deferred = None
        self._fault, self._reason, self._fault_time = fault, reason, self._time
        log.error("UR fault at t=%.3f s: %s", self._time, reason)
        self._halt_without_waiting()

    def _halt_without_waiting(self) -> None:
        """Command a stop with one-way real-time commands only: they cannot block (a driver that
        has died cannot move the robot either)."""
        drv = self._drv
        if drv is None or not drv.alive():
            return
        if self._fault in (Fault.PROTECTIVE_STOP, Fault.EMERGENCY_STOP):
            return  # the robot's safety system has stopped it already
        try:
            if self._in_force_mode:  # hold every axis: no compliant axis, no motion
                drv.send(
                    "c",
                    "forceMode",
                    [
                        T_to_pose(self._base_T_tcp).tolist(),
                        [0] * 6,
                        [0.0] * 6,
                        2,
                        [0.005, 0.005, 0.005, 0.02, 0.02, 0.02],
                    ],
                )
            elif self._q_cmd is not None:
                # (in force mode no servoJ after it: the controller reads one command a cycle,
                # a servoJ would overwrite the hold and leave the compliant axes pressing)
                s = self.config.servo
                drv.send(
                    "c",
                    "servoJ",
                    [self._q.tolist(), 0.0, 0.0, self._dt, s.lookahead_time, s.gain],
                )
        except DriverDied:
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
        if self._drv is None:
            raise RobotFaultError(f"{what}: not connected (call connect())")
        if self._fault is not Fault.NONE:
            raise RobotFaultError(f"{what} refused: {self._fault.value}: {self._reason}")

    # --- motion -------------------------------------------------------------------------------
    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        """Stream one joint target [rad]; clipped to the joint limits and to
        ``limits.max_joint_speed`` relative to the previous target. Returns what was sent.

        In force mode the target moves the axes the selection holds (a spiral search's lateral
        set point); the compliant axes ignore it. ``force_mode_stop`` and ``stop`` end both."""
        self._require_ok("servo_joints")
        q = np.asarray(q, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"servo_joints needs 6 finite joint positions, got {q!r}")
        # during force mode the target is the reference of the held axes (UR's program motion:
        # ur_rtde's script runs its servo thread beside the force-mode thread)
        q = np.clip(q, self._kin.q_min, self._kin.q_max)
        prev = self._q if self._q_cmd is None else self._q_cmd
        if self.config.limits.enforce:
            step = self.config.limits.max_joint_speed * self._dt
            q = prev + np.clip(q - prev, -step, step)
        s = self.config.servo
        self._stream("c", "servoJ", q.tolist(), 0.0, 0.0, self._dt, s.lookahead_time, s.gain)
        self._q_cmd = q
        return q.copy()

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        """Stream one TCP target via our IK seeded at the current joints."""
        self._require_ok("servo_tcp")
        seed = self._q if self._q_cmd is None else self._q_cmd
        return self.servo_joints(self._kin.ik(np.asarray(base_T_tcp, float), seed))

    def _check_force_limits(self, command: ForceModeCommand) -> None:
        # a NaN compares False with every limit below: refused first, limits enforced or not
        for name in ("task_frame", "selection", "wrench", "limits"):
            if not np.all(np.isfinite(np.asarray(getattr(command, name), float))):
                raise ForceLimitError(
                    f"force-mode {name} must be finite, got {getattr(command, name)!r}"
                )
        if not (math.isfinite(command.damping) and math.isfinite(command.gain_scaling)):
            raise ForceLimitError("force-mode damping and gain scaling must be finite")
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
                self._blocking("servoStop", "c", "servoStop", 10.0)
                self._q_cmd = None
            ok1 = self._blocking("forceModeSetDamping", "c", "forceModeSetDamping", params[0])
            ok2 = self._blocking(
                "forceModeSetGainScaling", "c", "forceModeSetGainScaling", params[1]
            )
            if not (ok1 and ok2):
                self._exchange("state")
                raise RobotFaultError(
                    f"force-mode parameters rejected: {self._reason or 'unknown'}"
                )
            self._fm_params = params
        elif self._q_cmd is not None and not self._in_force_mode:
            self._blocking("servoStop", "c", "servoStop", 10.0)
            self._q_cmd = None
        self._stream(
            "c",
            "forceMode",
            T_to_pose(np.asarray(command.task_frame, float)).tolist(),
            [int(round(s)) for s in command.selection],
            [float(v) for v in command.wrench],
            2,
            [float(v) for v in command.limits],
        )
        self._in_force_mode = True

    def force_mode_stop(self) -> None:
        """Leave force mode and hold the current pose. While faulted it behaves like ``stop()``
        (never raises: a leaf cleaning up after a fault must not crash the tree)."""
        self._deferred = None
        if self._drv is None:
            return
        if self._fault is not Fault.NONE:
            self.stop()
            return
        if self._in_force_mode:
            if self._q_cmd is not None:
                # first the servo thread: forceModeStop alone leaves it running, and it would
                # drive the arm to the last held-axis target once force mode has ended
                self._blocking("servoStop", "c", "servoStop", 10.0, timeout=0.3)
            self._blocking("forceModeStop", "c", "forceModeStop", timeout=0.3)
            self._in_force_mode = False
        self._q_cmd = None

    def zero_ft(self) -> None:
        """Tare the wrist F/T sensor (``zeroFtSensor``) and restart the filter at zero."""
        self._require_ok("zero_ft")
        if not self._blocking("zeroFtSensor", "c", "zeroFtSensor"):
            self._exchange("state")
            raise RobotFaultError(f"zeroFtSensor rejected: {self._reason or 'unknown'}")
        self._lp.reset(np.zeros(6))
        self._wrench = np.zeros(6)

    def stop(self) -> None:
        """Stop servo and force mode and hold. While faulted, only real-time commands are sent
        (or nothing, when the robot's own safety system already stopped it)."""
        self._deferred = None
        if self._drv is None:
            return
        if self._fault is not Fault.NONE:
            self._halt_without_waiting()
            self._q_cmd = None
            self._in_force_mode = False
            return
        if self._q_cmd is not None:  # first: see force_mode_stop
            self._blocking("servoStop", "c", "servoStop", 10.0, timeout=0.3)
        if self._in_force_mode:
            self._blocking("forceModeStop", "c", "forceModeStop", timeout=0.3)
            self._in_force_mode = False
        self._q_cmd = None

    # --- tool ---------------------------------------------------------------------------------
    def set_suction(self, on: bool) -> None:
        """Switch the pump output (tool or standard/configurable DO); read back with suction_on().
        Switching on is refused while faulted; switching off is always attempted."""
        if self._drv is None:
            raise RobotFaultError("set_suction: not connected")
        if on:
            self._require_ok("set_suction(on)")
        s = self.config.suction
        setter = {
            "tool": "setToolDigitalOut",
            "standard": "setStandardDigitalOut",
            "configurable": "setConfigurableDigitalOut",
        }[s.output]
        accepted = self._rt("set_suction", "io", setter, s.pin, bool(on))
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
        img, self._frame_stamp = self._camera.latest()
        if img is None:
            raise SensorError(f"camera_image: no frame yet ({self._camera.error or 'waiting'})")
        k = self._calib().intrinsics
        if img.shape[:2] != (k.height, k.width):
            raise SensorError(
                f"camera image {img.shape[1]}x{img.shape[0]} does not match the "
                f"calibration {k.width}x{k.height}"
            )
        return img

    def camera_frame_age(self) -> float | None:
        """How old the frame :meth:`camera_image` last gave is, on the controller's clock [s]:
        the newest state's timestamp minus the frame's exposure time. None when the camera does
        not stamp its frames (``camera.stamped``)."""
        if not math.isfinite(self._frame_stamp):
            return None
        return max(0.0, self._last_ts - self._frame_stamp)

    def camera_intrinsics(self) -> CameraIntrinsics:
        return self._calib().intrinsics

    def payload(self) -> tuple[float, np.ndarray]:
        """The tool's mass [kg] and centre of mass in the flange frame (3,) [m], as configured
        (``tool.payload_kg`` / ``tool.payload_cog_m``, set on the controller at connect)."""
        t = self.config.tool
        return float(t.payload_kg), np.array(t.payload_cog_m, dtype=float)

    def tcp_T_cam(self) -> np.ndarray:
        return np.array(self._calib().tcp_T_cam, dtype=float)

    @property
    def calibration_path(self) -> Path:
        return self.config.resolve(self.config.camera.calibration)
