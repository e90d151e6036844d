"""Configuration of the real UR5e backend, read from TOML (``ur.toml``) and validated at the door.

Safety limits are on by default and enforced by the backend itself (on top of the robot's own
safety configuration): servo steps are clipped to ``limits.max_joint_speed`` and force-mode
wrenches above ``limits.max_force`` / ``limits.max_torque`` are refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Self

from tendtree.skills.config_io import Config, field, load_toml

_IO_KINDS = ("tool", "standard", "configurable")
#: Bit offset of each digital I/O kind in UR's ``actual_digital_*_bits`` and pin count.
IO_BIT_OFFSET = {"standard": 0, "configurable": 8, "tool": 16}
IO_PINS = {"standard": 8, "configurable": 8, "tool": 2}


def _named(cfg: Config, name: str, what: str) -> None:
    """A string field that must not be blank."""
    if not getattr(cfg, name).strip():
        raise cfg.error(name, f"must name {what}")


@dataclass(frozen=True)
class ConnectionConfig(Config):
    SECTION: ClassVar[str] = "connection"

    host: str = field("192.168.1.10", "robot controller IP address or host name")
    frequency_hz: float = field(
        500.0, "control and receive rate [Hz] (e-Series: 500)", unit="Hz", bounds=(10.0, 500.0)
    )
    stall_timeout_s: float = field(
        0.08,
        "no new RTDE state for this long is a lost connection [s]",
        unit="s",
        bounds=(0.01, 0.09),
    )
    connect_retries: int = field(
        3, "attempts per connect (UR controllers refuse right after stops)", bounds=(1, 10)
    )
    connect_timeout_s: float = field(
        10.0,
        "deadline of one connect attempt; a controller that does not answer fails it [s]",
        unit="s",
        bounds=(1.0, 120.0),
    )
    rt_priority: int = field(
        0,
        "real-time (SCHED_FIFO) priority 1-99 of the ur_rtde driver process's request thread "
        "and of ur_rtde's receive threads (0: time-shared). On a busy host a time-shared "
        "driver reads the 500 Hz state late and unevenly (measured on 2 cores at load 7-8: "
        "39 % of the periods read no new state, 19 % three or more cycles on); needs root or "
        "CAP_SYS_NICE, else a warning",
        bounds=(0, 99),
    )

    def check(self) -> None:
        _named(self, "host", "the robot (IP address or host name)")


@dataclass(frozen=True)
class ToolConfig(Config):
    SECTION: ClassVar[str] = "tool"

    tcp_offset: tuple[float, float, float, float, float, float] = field(
        (0.0, 0.0, 0.1, 0.0, 0.0, 0.0),
        "TCP in the flange frame, UR pose [x, y, z (m), rx, ry, rz (axis-angle, rad)]",
        bounds=((-0.5, 0.5),) * 3 + ((-6.3, 6.3),) * 3,
    )
    payload_kg: float = field(
        0.3, "tool + cup mass [kg] (set on the controller at connect)", unit="kg", bounds=(0.0, 5.0)
    )
    payload_cog_m: tuple[float, float, float] = field(
        (0.0, 0.0, 0.03),
        "payload centre of mass in the flange frame [m]",
        unit="m",
        bounds=(-0.5, 0.5),
    )


@dataclass(frozen=True)
class SuctionConfig(Config):
    SECTION: ClassVar[str] = "suction"

    output: str = field(
        "tool",
        "digital output kind driving the pump: tool, standard, configurable",
        choices=_IO_KINDS,
    )
    pin: int = field(0, "output pin (tool 0-1, standard/configurable 0-7)", bounds=(0, None))
    vacuum_input: str = field(
        "tool",
        "digital input of the vacuum switch: tool, standard, "
        "configurable or none (then sealed = pump on)",
        choices=(*_IO_KINDS, "none"),
    )
    vacuum_pin: int = field(0, "vacuum switch input pin", bounds=(0, None))

    def check(self) -> None:
        for name, kind in (("pin", self.output), ("vacuum_pin", self.vacuum_input)):
            pins = IO_PINS.get(kind)
            if pins is not None and getattr(self, name) >= pins:
                raise self.error(
                    name,
                    f"= {getattr(self, name)!r} is outside [0, {pins - 1}] for {kind} I/O",
                )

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
class LimitsConfig(Config):
    SECTION: ClassVar[str] = "limits"

    enforce: bool = field(True, "enforce the limits below (keep true on hardware)")
    max_joint_speed: float = field(
        1.0,
        "servo steps are clipped to this joint speed [rad/s]",
        unit="rad/s",
        bounds=(0.01, 3.14),
    )
    max_force: float = field(
        30.0,
        "force-mode wrenches with a force above this are refused [N]",
        unit="N",
        bounds=(1.0, 150.0),
    )
    max_torque: float = field(
        3.0,
        "force-mode wrenches with a torque above this are refused [N·m]",
        unit="N·m",
        bounds=(0.1, 20.0),
    )
    max_force_mode_speed: float = field(
        0.1,
        "force-mode speed limits above this are refused [m/s]",
        unit="m/s",
        bounds=(0.001, 0.5),
    )


@dataclass(frozen=True)
class ServoConfig(Config):
    SECTION: ClassVar[str] = "servo"

    lookahead_time: float = field(
        0.1, "servoJ lookahead time [s] (ur_rtde range 0.03-0.2)", unit="s", bounds=(0.03, 0.2)
    )
    gain: float = field(
        300.0, "servoJ proportional gain (ur_rtde range 100-2000)", bounds=(100.0, 2000.0)
    )


@dataclass(frozen=True)
class WrenchConfig(Config):
    SECTION: ClassVar[str] = "wrench"

    sign: float = field(
        -1.0,
        "multiplies UR's actual_TCP_force (the force of the environment on "
        "the tool) to give the protocol's wrench (the tool on the environment)",
        choices=(-1.0, 1.0),
    )
    cutoff_hz: float = field(
        9.37,
        "low-pass cut-off of the wrench [Hz] (the paper's filter)",
        unit="Hz",
        bounds=(0.5, 200.0),
    )


@dataclass(frozen=True)
class CameraConfig(Config):
    SECTION: ClassVar[str] = "camera"

    source: str = field("0", "OpenCV VideoCapture source: a device index ('0') or a URL")
    calibration: str = field(
        "calibration.toml", "calibration file (intrinsics + tcp_T_cam), relative to this file"
    )
    first_frame_timeout_s: float = field(
        3.0,
        "connect fails if no frame arrives in this time [s]",
        unit="s",
        bounds=(0.1, 30.0),
    )
    enabled: bool = field(True, "open the camera at connect")
    stamped: bool = field(
        False,
        "the source is an MJPEG-over-HTTP stream whose parts carry each frame's exposure time "
        "on the controller's clock (header X-Cell-Time, as the simulated controller serves): "
        "the backend then reports each frame's age (camera_frame_age) for latency compensation",
    )

    def check(self) -> None:
        _named(self, "source", "a device index or a URL")
        if self.stamped and not self.source.startswith("http://"):
            raise self.error("stamped", f"needs an http:// source, got {self.source!r}")


@dataclass(frozen=True)
class URConfig(Config):
    """Everything the UR backend needs; every field documents its unit."""

    SECTION: ClassVar[str] = ""

    connection: ConnectionConfig = field(default_factory=ConnectionConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    suction: SuctionConfig = field(default_factory=SuctionConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    wrench: WrenchConfig = field(default_factory=WrenchConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    base_dir: str = field("", "directory relative paths are resolved against (set by load)")

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Read and validate a TOML file; relative paths in it refer to its directory."""
        return load_toml(cls, path).replace(base_dir=str(Path(path).resolve().parent))

    def resolve(self, relative: str) -> Path:
        """A path from the file, made absolute against ``base_dir``."""
        p = Path(relative)
        return p if p.is_absolute() or not self.base_dir else Path(self.base_dir) / p
