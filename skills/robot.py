"""The Robot protocol: the one interface every backend (MuJoCo cell, ur_rtde) implements.

Behaviours see nothing else. Conventions:

- Poses are 4x4 arrays in SI units named by their frames; ``tcp_pose()`` is ``base_T_tcp``.
- ``wrench()`` is the wrench the tool exerts on its environment, at the TCP, in the TCP frame
  ``[Fx, Fy, Fz, Mx, My, Mz]`` [N, N·m], gravity-compensated and low-pass filtered (9.37 Hz).
  Pressing the tool straight along its z axis onto a surface gives ``Fz > 0``; a force-mode
  wrench is given with the same sign, so a settled force mode reads back what it commands.
- Every array returned is a fresh copy.
- The robot owns the clock: ``time`` [s] advances by ``period`` [s] at every ``sync()``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tendtree.skills.kinematics import Kinematics


class Fault(enum.Enum):
    """Safety state of a robot. Only ``NONE`` allows motion."""

    NONE = "none"
    PROTECTIVE_STOP = "protective_stop"
    EMERGENCY_STOP = "emergency_stop"
    DISCONNECTED = "disconnected"
    FAULT = "fault"


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an undistorted image [px]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        """Camera matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict[str, float]:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
        }


@dataclass(frozen=True)
class ForceModeCommand:
    """UR-style force mode (``forceMode`` in ur_rtde), in the robot's own terms.

    Attributes:
        task_frame: base_T_task (4, 4); the frame the selection, wrench and limits refer to.
        selection: (6,) 1 = compliant axis (force controlled), 0 = position held.
        wrench: (6,) wrench to exert on the environment along compliant axes [N, N·m].
        limits: (6,) compliant axes: maximum speed [m/s, rad/s]; other axes: maximum
            deviation [m, rad].
        damping: force-mode damping in [0, 1] (0: none, 1: maximum).
        gain_scaling: force-mode gain scaling in [0, 2].
    """

    task_frame: np.ndarray
    selection: np.ndarray
    wrench: np.ndarray
    limits: np.ndarray
    damping: float = 0.025
    gain_scaling: float = 0.5


@runtime_checkable
class Robot(Protocol):
    """What a leaf may ask of a robot. Implemented by ``SimRobot`` and ``URRobot``."""

    # --- clock ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Robot clock [s]."""

    @property
    def period(self) -> float:
        """Control period [s] (0.002 for a UR e-series)."""

    def sync(self) -> None:
        """End one control period (sim: step physics one period; real: wait for the period)."""

    # --- state ---------------------------------------------------------------------------
    @property
    def kinematics(self) -> Kinematics:
        """The kinematic model of this robot and its tool (TCP offset included)."""

    def joint_positions(self) -> np.ndarray:
        """Actual joint positions (6,) [rad]."""

    def joint_velocities(self) -> np.ndarray:
        """Actual joint velocities (6,) [rad/s]."""

    def tcp_pose(self) -> np.ndarray:
        """Actual base_T_tcp (4, 4)."""

    def wrench(self) -> np.ndarray:
        """Filtered tool wrench at the TCP in the TCP frame (6,) [N, N·m]; see module doc."""

    def fault(self) -> Fault:
        """Current safety state."""

    def fault_reason(self) -> str:
        """Human-readable reason of the current fault ('' when none)."""

    # --- motion --------------------------------------------------------------------------
    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        """Stream one joint target (6,) [rad] for this period; returns the target actually sent
        after clipping to joint position and velocity limits."""

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        """Stream one TCP target via the robot's IK seeded at the current joints; returns the
        joint target actually sent."""

    def force_mode(self, command: ForceModeCommand) -> None:
        """Enter or update UR-style force mode (holds until ``force_mode_stop``)."""

    def force_mode_stop(self) -> None:
        """Leave force mode and hold the current pose."""

    def zero_ft(self) -> None:
        """Tare the wrist force-torque sensor at the current load."""

    def stop(self) -> None:
        """Stop all motion now (servo and force mode) and hold the current pose."""

    # --- tool ----------------------------------------------------------------------------
    def set_suction(self, on: bool) -> None:
        """Switch the suction pump on or off."""

    def suction_on(self) -> bool:
        """Whether the pump output is on (read back, not the last command)."""

    def suction_sealed(self) -> bool:
        """Whether the cup holds vacuum on a part."""

    # --- camera --------------------------------------------------------------------------
    def camera_image(self) -> np.ndarray:
        """Latest RGB image (H, W, 3) uint8 from the eye-in-hand camera."""

    def camera_intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of ``camera_image``."""

    def tcp_T_cam(self) -> np.ndarray:
        """Hand-eye transform (4, 4): the camera frame (OpenCV: x right, y down, z forward) in
        the TCP frame."""


class ConformanceError(AssertionError):
    """A backend does not behave as the Robot protocol requires."""


def check_robot(robot: Robot, *, move: bool = True) -> list[str]:
    """Run a backend through the protocol's promises; raise ConformanceError at the first broken.

    Checks types and shapes, copies (mutating a returned array changes nothing), the clock
    advancing by exactly one period per ``sync``, finite readings, the camera contract and,
    with ``move``, a small joint servo motion that goes the commanded way and stops on ``stop``.
    Returns the names of the checks passed.
    """
    passed: list[str] = []

    def ok(cond: bool, name: str, detail: str = "") -> None:
        if not cond:
            raise ConformanceError(f"check_robot: {name} failed {detail}".strip())
        passed.append(name)

    ok(isinstance(robot, Robot), "implements Robot protocol")
    ok(
        robot.fault() is Fault.NONE,
        "no fault at start",
        f"(fault={robot.fault()}: {robot.fault_reason()})",
    )
    dt = robot.period
    ok(isinstance(dt, float) and 0 < dt <= 0.01, "period in (0, 10 ms]", f"(period={dt})")
    t0 = robot.time
    robot.sync()
    ok(
        abs(robot.time - t0 - dt) < 0.25 * dt,
        "sync advances the clock by one period",
        f"({robot.time - t0} s vs {dt} s)",
    )
    q = robot.joint_positions()
    ok(q.shape == (6,) and bool(np.all(np.isfinite(q))), "joint_positions (6,) finite")
    q[:] = 1e3
    ok(not np.allclose(robot.joint_positions(), 1e3), "joint_positions returns a copy")
    ok(robot.joint_velocities().shape == (6,), "joint_velocities (6,)")
    T = robot.tcp_pose()
    ok(
        T.shape == (4, 4) and bool(np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-6)),
        "tcp_pose is a rigid transform",
    )
    T_fk = robot.kinematics.fk(robot.joint_positions())
    ok(
        bool(np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) < 2e-3),
        "tcp_pose agrees with kinematics.fk",
        f"({np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) * 1e3:.2f} mm)",
    )
    T[:] = 0
    ok(np.allclose(robot.tcp_pose()[3], [0, 0, 0, 1]), "tcp_pose returns a copy")
    w = robot.wrench()
    ok(w.shape == (6,) and bool(np.all(np.isfinite(w))), "wrench (6,) finite")
    K = robot.camera_intrinsics()
    img = robot.camera_image()
    ok(
        img.dtype == np.uint8 and img.shape == (K.height, K.width, 3),
        "camera image matches intrinsics",
        f"({img.shape} vs {K.height}x{K.width})",
    )
    tTc = robot.tcp_T_cam()
    ok(tTc.shape == (4, 4), "tcp_T_cam (4, 4)")
    ok(
        isinstance(robot.suction_on(), bool) and isinstance(robot.suction_sealed(), bool),
        "suction state bools",
    )
    if move:
        q0 = robot.joint_positions()
        target = q0.copy()
        target[5] += 0.02
        steps = int(round(0.5 / dt))
        for _ in range(steps):
            sent = robot.servo_joints(target)
            robot.sync()
        ok(sent.shape == (6,), "servo_joints returns the command sent")
        moved = robot.joint_positions()[5] - q0[5]
        ok(0.01 < moved < 0.03, "joint servo reaches a 0.02 rad target", f"(moved {moved:.4f} rad)")
        huge = robot.joint_positions()
        huge[0] += 1.0
        sent = robot.servo_joints(huge)
        ok(
            abs(sent[0] - robot.joint_positions()[0]) <= np.pi * dt * 1.01 + 1e-9,
            "servo_joints clips the step to the joint speed limit",
        )
        robot.stop()
        for _ in range(int(0.2 / dt)):
            robot.sync()
        qd = robot.joint_velocities()
        ok(
            float(np.max(np.abs(qd))) < 0.05,
            "stop leaves the robot still",
            f"(|qd|max={np.max(np.abs(qd)):.3f})",
        )
    return passed
