"""The simulated cell's parameters: one typed config, read from TOML (``--cell cell.toml``).

Lengths in the TOML keys carry their unit in the name (``_mm``, ``_m``, ``_deg``). The holder's
position is given in the robot base frame; ``base_error.offset_mm`` displaces the real holder from
where the robot believes it is (the mobile base's positioning error). Every field declares its
documented range next to it (:func:`tendtree.skills.config_io.field_bounds` lists them): a bench
can draw populations of cells from these ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from tendtree.sim.holder_geometry import BoreGeometry, HolderOffset, HolderPlacement
from tendtree.sim.stations import StationConfig, TrayConfig
from tendtree.skills.config_io import Config, field

#: Horizontal distance from the base axis a UR5e reaches comfortably with the tool down [m].
REACH_M = (0.25, 0.75)
#: Material under the bore's floor [mm] and the holder's wall around the bore [mm] (the scene's
#: geometry: sim/scene.py builds the block from these).
MIN_BORE_FLOOR_MM = 5.0
HOLDER_WALL_MM = 12.0


@dataclass(frozen=True)
class HoleConfig(BoreGeometry):
    SECTION: ClassVar[str] = "hole"

    segments: int = field(32, "number of boxes forming the round bore wall", bounds=(12, 96))
    friction: float = field(
        0.4,
        "sliding friction coefficient between the part and the bore (wall, chamfer, floor) [1]",
        bounds=(0.1, 1.5),
    )


@dataclass(frozen=True)
class PartConfig(Config):
    SECTION: ClassVar[str] = "part"

    diameter_mm: float = field(20.0, "part diameter [mm]", unit="mm", bounds=(8.0, 60.0))
    height_mm: float = field(40.0, "part height [mm]", unit="mm", bounds=(15.0, 100.0))
    chamfer_mm: float = field(
        1.0,
        "lead-in chamfer (45°) on the part's bottom edge [mm] (0 for none; at most 0.3 × the "
        "part's radius)",
        unit="mm",
        bounds=(0.0, None),
    )
    mass_kg: float = field(0.05, "part mass [kg]", unit="kg", bounds=(0.005, 1.0))
    marker_mm: float = field(
        13.0,
        "side of the ArUco marker's black square on the part's top [mm] (at most 0.72 × the "
        "part's diameter)",
        unit="mm",
        bounds=(5.0, None),
    )
    marker_id: int = field(7, "ArUco id (dictionary 4X4_50)", bounds=(0, 49))
    mesh_sides: int = field(
        48,
        "sides of the part's collision mesh (its vertices lie on the part's rims; opt-in "
        "fewer sides make contacts cheaper but the part a polygon whose flats lie "
        "r·(1 − cos(180°/n)) inside its radius: 0.021 mm at 48, 0.086 mm at 24 for a 20 mm "
        "part; benchmarks/contact_options.py --part-sides measures the cost)",
        bounds=(12, 96),
    )

    def check(self) -> None:
        for name, hi in (
            ("chamfer_mm", 0.3 * self.diameter_mm / 2),
            ("marker_mm", 0.72 * self.diameter_mm),
        ):
            value = getattr(self, name)
            if value > hi:
                raise self.error(
                    name, f"= {value!r} is more than {hi:.4g} mm for a {self.diameter_mm!r} mm part"
                )


def _check_reach(cfg: Config, name: str, position_m: tuple[float, ...]) -> None:
    r = math.hypot(position_m[0], position_m[1])
    lo, hi = REACH_M
    if not lo <= r <= hi:
        raise cfg.error(
            name, f"= {list(position_m)!r} is {r:.3f} m from the base axis, outside [{lo}, {hi}] m"
        )


@dataclass(frozen=True)
class HolderConfig(HolderPlacement):
    SECTION: ClassVar[str] = "holder"

    box: bool = field(True, "surround the holder with an opaque box open at the top")
    box_inner_mm: float = field(
        170.0, "inner side of the box [mm]", unit="mm", bounds=(100.0, 400.0)
    )
    box_height_mm: float = field(
        160.0, "height of the box walls above the table [mm]", unit="mm", bounds=(60.0, 300.0)
    )

    def check(self) -> None:
        _check_reach(self, "position_m", self.position_m)


@dataclass(frozen=True)
class PickConfig(Config):
    SECTION: ClassVar[str] = "pick"

    position_m: tuple[float, float, float] = field(
        (0.45, -0.15, 0.0),
        "table point under the part at the pick place, robot base frame [m] (0.25-0.75 m from "
        "the base axis)",
        unit="m",
    )
    yaw_deg: float = field(
        0.0, "part rotation at the pick place [deg]", unit="deg", bounds=(-180.0, 180.0)
    )
    grasp_error_mm: float = field(
        0.5,
        "human error of the taught grasp pose, per axis, 1 sigma [mm]",
        unit="mm",
        bounds=(0.0, 5.0),
    )

    def check(self) -> None:
        _check_reach(self, "position_m", self.position_m)


@dataclass(frozen=True)
class BaseErrorConfig(HolderOffset):
    SECTION: ClassVar[str] = "base_error"


@dataclass(frozen=True)
class CameraConfig(Config):
    SECTION: ClassVar[str] = "camera"

    width: int = field(640, "image width [px]", unit="px", bounds=(64, 1920))
    height: int = field(480, "image height [px]", unit="px", bounds=(48, 1080))
    fovy_deg: float = field(
        42.0,
        "vertical field of view [deg] (RealSense D435i colour)",
        unit="deg",
        bounds=(20.0, 90.0),
    )
    noise_px: float = field(
        0.5, "std of Gaussian pixel noise [grey levels 0-255]", bounds=(0.0, 20.0)
    )
    rate_hz: float = field(30.0, "frame rate [Hz]", unit="Hz", bounds=(1.0, 120.0))
    latency_frames: int = field(
        0,
        "the camera gives the frame rendered this many frame periods earlier (a USB camera's "
        "30-100 ms: 1-3 at 30 Hz) [frames]",
        bounds=(0, 30),
    )


@dataclass(frozen=True)
class FTConfig(Config):
    SECTION: ClassVar[str] = "ft"

    noise_n: float = field(
        0.3,
        "std of wrist force noise per sample [N] (torque: 1/100 of it [N·m])",
        unit="N",
        bounds=(0.0, 5.0),
    )
    bias_n: float = field(
        1.0, "std of the wrist sensor's constant bias per axis [N]", unit="N", bounds=(0.0, 10.0)
    )
    holder_noise_n: float = field(
        0.02, "std of the holder-side sensor's noise [N]", unit="N", bounds=(0.0, 2.0)
    )
    drift_n_per_s: float = field(
        0.0,
        "rate at which the wrist sensor's bias wanders, in a random fixed direction [N/s] "
        "(torque: 1/100 of it [N·m/s]); a tare removes the drift so far",
        unit="N/s",
        bounds=(0.0, 2.0),
    )
    latency_ms: float = field(
        0.0,
        "age of the wrist reading when the controller sees it [ms] (whole control periods)",
        unit="ms",
        bounds=(0.0, 20.0),
    )


@dataclass(frozen=True)
class CupConfig(Config):
    SECTION: ClassVar[str] = "cup"

    axial_stiffness: float = field(
        3000.0, "bellows axial stiffness [N/m]", unit="N/m", bounds=(200.0, 50000.0)
    )
    bending_stiffness: float = field(
        20.0, "bellows bending stiffness [N·m/rad]", unit="N·m/rad", bounds=(1.0, 500.0)
    )
    diameter_mm: float = field(
        18.0,
        "cup lip diameter [mm] (at most the part's diameter: the lip seals on its top face)",
        unit="mm",
        bounds=(5.0, 60.0),
    )
    length_mm: float = field(
        50.0, "cup length from the sensor face to the lip [mm]", unit="mm", bounds=(20.0, 150.0)
    )
    seal_tilt_deg: float = field(
        8.0, "the seal breaks beyond this cup-to-part tilt [deg]", unit="deg", bounds=(1.0, 30.0)
    )
    seal_force_n: float = field(
        40.0, "the seal breaks beyond this pull-off force [N]", unit="N", bounds=(5.0, 200.0)
    )
    axial_damping: float = field(
        10.0, "bellows axial damping [N·s/m]", unit="N·s/m", bounds=(0.5, 200.0)
    )
    bending_damping: float = field(
        0.1, "bellows bending damping [N·m·s/rad]", unit="N·m·s/rad", bounds=(0.005, 5.0)
    )
    friction: float = field(
        0.4,
        "sliding friction coefficient between the cup's lip and the part when they touch "
        "unsealed (the approach to a grasp, a release) [1]; sealed, the weld holds the part",
        bounds=(0.1, 1.5),
    )


@dataclass(frozen=True)
class ControlConfig(Config):
    SECTION: ClassVar[str] = "control"

    latency_ms: float = field(
        0.0,
        "delay between the controller's joint command and the servo acting on it [ms] (whole "
        "control periods)",
        unit="ms",
        bounds=(0.0, 20.0),
    )


@dataclass(frozen=True)
class DemonstratorConfig(Config):
    """The simulated person who carries the part (:mod:`tendtree.sim.demonstrator`).

    Each leg between via points is a minimum-jerk (bell-shaped) speed profile whose peak is
    ``speed_m_s``; people carry parts at 0.1-0.5 m/s peaks. How the person reacts to what the
    robot tells them (``slow down``, ``I lost the part``, ``resumed``) is set by the last four
    fields (:class:`tendtree.sim.operator.SimOperator`).
    """

    SECTION: ClassVar[str] = "demonstrator"

    speed_m_s: float = field(
        0.08,
        "peak speed of the hand on each leg (minimum-jerk profile: the mean is 1/1.875 of it) "
        "[m/s]",
        unit="m/s",
        bounds=(0.01, 0.5),
    )
    tremor_mm: float = field(0.4, "hand tremor amplitude (std) [mm]", unit="mm", bounds=(0.0, 5.0))
    tremor_hz: float = field(6.0, "tremor centre frequency [Hz]", unit="Hz", bounds=(0.5, 20.0))
    pause_s: float = field(
        1.0, "the hand rests this long at the end [s]", unit="s", bounds=(0.0, 10.0)
    )
    via_pause_s: float = field(
        0.0,
        "the hand pauses this long at every intermediate via point [s]",
        unit="s",
        bounds=(0.0, 10.0),
    )
    careful_fraction: float = field(
        0.33,
        "the last leg (into the bore) at this fraction of the peak speed [-]",
        bounds=(0.05, 1.0),
    )
    occlusion_start_s: float = field(
        0.0,
        "a hand crosses the camera's view this long after the demonstration starts [s]",
        unit="s",
        bounds=(0.0, 600.0),
    )
    occlusion_s: float = field(
        0.0,
        "for this long (the marker is hidden; 0: never) [s]",
        unit="s",
        bounds=(0.0, 600.0),
    )
    reaction_s: float = field(
        0.3,
        "the person reacts to what the robot says after this long [s]",
        unit="s",
        bounds=(0.0, 5.0),
    )
    slow_down_factor: float = field(
        0.7,
        "told to slow down, the person scales their pace by this (1: ignores it) [-]",
        bounds=(0.1, 1.0),
    )
    min_pace: float = field(
        0.3,
        "the person never slows below this fraction of their own pace [-]",
        bounds=(0.05, 1.0),
    )
    stops_when_lost: bool = field(
        True, "told the robot lost the part, the person stops until it has found it again"
    )


@dataclass(frozen=True)
class CellConfig(Config):
    """Every parameter of the simulated tending cell."""

    SECTION: ClassVar[str] = ""

    seed: int = field(
        0,
        "seed of all the cell's randomness (noise, bias, tremor, human error)",
        bounds=(0, 2**31 - 1),
    )
    hole: HoleConfig = field(default_factory=HoleConfig)
    part: PartConfig = field(default_factory=PartConfig)
    holder: HolderConfig = field(default_factory=HolderConfig)
    pick: PickConfig = field(default_factory=PickConfig)
    base_error: BaseErrorConfig = field(default_factory=BaseErrorConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    ft: FTConfig = field(default_factory=FTConfig)
    cup: CupConfig = field(default_factory=CupConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    demonstrator: DemonstratorConfig = field(default_factory=DemonstratorConfig)
    station: tuple[StationConfig, ...] = field(
        (), "more stations ([[station]] tables, sim/stations.py); the first is [holder]"
    )
    input_tray: TrayConfig = field(
        default_factory=TrayConfig, doc="where parts come from (the part starts in slot 0)"
    )
    output_tray: TrayConfig = field(default_factory=TrayConfig, doc="where parts are placed")

    def check(self) -> None:
        floor_mm = self.holder.height_mm - MIN_BORE_FLOOR_MM
        if self.hole.depth_mm > floor_mm:
            raise self.error(
                "hole.depth_mm",
                f"= {self.hole.depth_mm!r} does not fit in the holder: holder.height_mm = "
                f"{self.holder.height_mm!r} leaves room for {floor_mm!r} mm (the bore needs a "
                f"{MIN_BORE_FLOOR_MM:g} mm floor)",
            )
        outer_mm = self.part.diameter_mm + self.hole.clearance_mm + 2 * HOLDER_WALL_MM
        if self.holder.box and outer_mm + 2 * self.part.diameter_mm > self.holder.box_inner_mm:
            raise self.error(
                "holder.box_inner_mm",
                f"= {self.holder.box_inner_mm!r} leaves no room around the holder: its "
                f"{outer_mm:.4g} mm block plus a part's width on each side need "
                f"{outer_mm + 2 * self.part.diameter_mm:.4g} mm",
            )
        hi = self.part.diameter_mm
        if self.cup.diameter_mm > hi:
            raise self.error(
                "cup.diameter_mm",
                f"= {self.cup.diameter_mm!r} does not fit on the part: the lip must seal on "
                f"the part's top face, at most part.diameter_mm = {hi!r} mm",
            )
        from tendtree.sim.layout import check_layout  # the floor plan reads this module

        check_layout(self)
