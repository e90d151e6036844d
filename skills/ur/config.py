"""Configuration of the real UR5e backend, read from TOML (``ur.toml``) and validated at the door.

Safety limits are on by default and enforced by the backend itself (on top of the robot's own
safety configuration): servo steps are clipped to ``limits.max_joint_speed`` and force-mode
wrenches above ``limits.max_force`` / ``limits.max_torque`` are refused.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from tendtree.skills.config_io import check_range, field, from_dict, load_toml, to_dict, to_toml
from tendtree.skills.errors import ConfigError

_IO_KINDS = ("tool", "standard", "configurable")
#: Bit offset of each digital I/O kind in UR's ``actual_digital_*_bits`` and pin count.
IO_BIT_OFFSET = {"standard": 0, "configurable": 8, "tool": 16}
IO_PINS = {"standard": 8, "configurable": 8, "tool": 2}


@dataclass(frozen=True)
class ConnectionConfig:
    host: str = field("192.168.1.10", "robot controller IP address or host name")
    frequency_hz: float = field(500.0, "control and receive rate [Hz] (e-Series: 500)")
    stall_timeout_s: float = field(0.08, "no new RTDE state for this long is a lost connection [s]")
    connect_retries: int = field(
        3, "attempts per connect (UR controllers refuse right after stops)"
    )
    connect_timeout_s: float = field(
        10.0, "deadline of one connect attempt; a controller that does not answer fails it [s]"
    )

    def __post_init__(self) -> None:
        if not self.host.strip():
            raise ConfigError("connection.host must name the robot (IP address or host name)")
        check_range("connection.frequency_hz", self.frequency_hz, 10.0, 500.0)
        check_range("connection.stall_timeout_s", self.stall_timeout_s, 0.01, 0.09)
        check_range("connection.connect_retries", self.connect_retries, 1, 10)
        check_range("connection.connect_timeout_s", self.connect_timeout_s, 1.0, 120.0)


@dataclass(frozen=True)
class ToolConfig:
    tcp_offset: tuple[float, float, float, float, float, float] = field(
        (0.0, 0.0, 0.1, 0.0, 0.0, 0.0),
        "TCP in the flange frame, UR pose [x, y, z (m), rx, ry, rz (axis-angle, rad)]",
    )
    payload_kg: float = field(0.3, "tool + cup mass [kg] (set on the controller at connect)")
    payload_cog_m: tuple[float, float, float] = field(
        (0.0, 0.0, 0.03), "payload centre of mass in the flange frame [m]"
    )

    def __post_init__(self) -> None:
        for i, v in enumerate(self.tcp_offset[:3]):
            check_range(f"tool.tcp_offset[{i}] [m]", v, -0.5, 0.5)
        for i, v in enumerate(self.tcp_offset[3:]):
            check_range(f"tool.tcp_offset[{i + 3}] [rad]", v, -6.3, 6.3)
        check_range("tool.payload_kg", self.payload_kg, 0.0, 5.0)
        for i, v in enumerate(self.payload_cog_m):
            check_range(f"tool.payload_cog_m[{i}]", v, -0.5, 0.5)


@dataclass(frozen=True)
class SuctionConfig:
    output: str = field(
        "tool", "digital output kind driving the pump: tool, standard, configurable"
    )
    pin: int = field(0, "output pin (tool 0-1, standard/configurable 0-7)")
    vacuum_input: str = field(
        "tool",
        "digital input of the vacuum switch: tool, standard, "
        "configurable or none (then sealed = pump on)",
    )
    vacuum_pin: int = field(0, "vacuum switch input pin")

    def __post_init__(self) -> None:
        if self.output not in _IO_KINDS:
            raise ConfigError(
                f"suction.output = {self.output!r}; use one of {', '.join(_IO_KINDS)}"
            )
        check_range("suction.pin", self.pin, 0, IO_PINS[self.output] - 1)
        if self.vacuum_input not in (*_IO_KINDS, "none"):
            raise ConfigError(
                f"suction.vacuum_input = {self.vacuum_input!r}; use one of "
                f"{', '.join(_IO_KINDS)} or none"
            )
        if self.vacuum_input != "none":
            check_range("suction.vacuum_pin", self.vacuum_pin, 0, IO_PINS[self.vacuum_input] - 1)

    @property
    def output_bit(self) -> int:
        """Index of the pump output in ``actual_digital_output_bits``."""
        return IO_BIT_OFFSET[self.output] + self.pin

    @property
    def vacuum_bit(self) -> int | None:
        """Index of the vacuum switch in ``actual_digital_input_bits`` (None: no switch)."""
        return (
            None
            if self.vacuum_input == "none"
            else IO_BIT_OFFSET[self.vacuum_input] + self.vacuum_pin
        )


@dataclass(frozen=True)
class LimitsConfig:
    enforce: bool = field(True, "enforce the limits below (keep true on hardware)")
    max_joint_speed: float = field(1.0, "servo steps are clipped to this joint speed [rad/s]")
    max_force: float = field(30.0, "force-mode wrenches with a force above this are refused [N]")
    max_torque: float = field(3.0, "force-mode wrenches with a torque above this are refused [N·m]")
    max_force_mode_speed: float = field(0.1, "force-mode speed limits above this are refused [m/s]")

    def __post_init__(self) -> None:
        check_range("limits.max_joint_speed", self.max_joint_speed, 0.01, 3.14)
        check_range("limits.max_force", self.max_force, 1.0, 150.0)
        check_range("limits.max_torque", self.max_torque, 0.1, 20.0)
        check_range("limits.max_force_mode_speed", self.max_force_mode_speed, 0.001, 0.5)


@dataclass(frozen=True)
class ServoConfig:
    lookahead_time: float = field(0.1, "servoJ lookahead time [s] (ur_rtde range 0.03-0.2)")
    gain: float = field(300.0, "servoJ proportional gain (ur_rtde range 100-2000)")

    def __post_init__(self) -> None:
        check_range("servo.lookahead_time", self.lookahead_time, 0.03, 0.2)
        check_range("servo.gain", self.gain, 100.0, 2000.0)


@dataclass(frozen=True)
class WrenchConfig:
    sign: float = field(
        -1.0,
        "multiplies UR's actual_TCP_force (the force of the environment on "
        "the tool) to give the protocol's wrench (the tool on the environment)",
    )
    cutoff_hz: float = field(9.37, "low-pass cut-off of the wrench [Hz] (the paper's filter)")

    def __post_init__(self) -> None:
        if self.sign not in (-1.0, 1.0):
            raise ConfigError(f"wrench.sign = {self.sign}; use -1.0 (UR convention) or 1.0")
        check_range("wrench.cutoff_hz", self.cutoff_hz, 0.5, 200.0)


@dataclass(frozen=True)
class CameraConfig:
    source: str = field("0", "OpenCV VideoCapture source: a device index ('0') or a URL")
    calibration: str = field(
        "calibration.toml", "calibration file (intrinsics + tcp_T_cam), relative to this file"
    )
    first_frame_timeout_s: float = field(3.0, "connect fails if no frame arrives in this time [s]")
    enabled: bool = field(True, "open the camera at connect")

    def __post_init__(self) -> None:
        if not self.source.strip():
            raise ConfigError("camera.source must be a device index or a URL")
        check_range("camera.first_frame_timeout_s", self.first_frame_timeout_s, 0.1, 30.0)


@dataclass(frozen=True)
class URConfig:
    """Everything the UR backend needs; every field documents its unit."""

    connection: ConnectionConfig = dataclasses.field(default_factory=ConnectionConfig)
    tool: ToolConfig = dataclasses.field(default_factory=ToolConfig)
    suction: SuctionConfig = dataclasses.field(default_factory=SuctionConfig)
    limits: LimitsConfig = dataclasses.field(default_factory=LimitsConfig)
    servo: ServoConfig = dataclasses.field(default_factory=ServoConfig)
    wrench: WrenchConfig = dataclasses.field(default_factory=WrenchConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    base_dir: str = field("", "directory relative paths are resolved against (set by load)")

    @classmethod
    def load(cls, path: str | Path) -> URConfig:
        """Read and validate a TOML file; relative paths in it refer to its directory."""
        cfg = load_toml(cls, path)
        return dataclasses.replace(cfg, base_dir=str(Path(path).resolve().parent))

    @classmethod
    def from_dict(cls, data: dict) -> URConfig:
        return from_dict(cls, data)

    def to_dict(self) -> dict:
        return to_dict(self)

    def to_toml(self) -> str:
        return to_toml(self)

    def resolve(self, relative: str) -> Path:
        """A path from the file, made absolute against ``base_dir``."""
        p = Path(relative)
        return p if p.is_absolute() or not self.base_dir else Path(self.base_dir) / p

    def replace(self, **sections: object) -> URConfig:
        return dataclasses.replace(self, **sections)  # type: ignore[arg-type]
