"""The simulated cell's parameters: one typed config, read from TOML (``--cell cell.toml``).

Lengths in the TOML keys carry their unit in the name (``_mm``, ``_m``, ``_deg``). The holder's
position is given in the robot base frame; ``base_error.offset_mm`` displaces the real holder from
where the robot believes it is (the mobile base's positioning error).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from tendtree.skills.config_io import check_range, field, from_dict, load_toml, to_dict, to_toml


@dataclass(frozen=True)
class HoleConfig:
    clearance_mm: float = field(0.5, "diametral clearance between part and bore [mm]")
    depth_mm: float = field(20.0, "bore depth [mm]")
    chamfer_mm: float = field(0.5, "chamfer width at the bore mouth [mm] (0 for none)")
    segments: int = field(32, "number of boxes forming the round bore wall")

    def __post_init__(self) -> None:
        check_range("hole.clearance_mm", self.clearance_mm, 0.2, 5.0)
        check_range("hole.depth_mm", self.depth_mm, 5.0, 60.0)
        check_range("hole.chamfer_mm", self.chamfer_mm, 0.0, 3.0)
        check_range("hole.segments", self.segments, 12, 96)


@dataclass(frozen=True)
class PartConfig:
    diameter_mm: float = field(20.0, "part diameter [mm]")
    height_mm: float = field(40.0, "part height [mm]")
    chamfer_mm: float = field(
        1.0, "lead-in chamfer (45°) on the part's bottom edge [mm] (0 for none)"
    )
    mass_kg: float = field(0.05, "part mass [kg]")
    marker_mm: float = field(13.0, "side of the ArUco marker's black square on the part's top [mm]")
    marker_id: int = field(7, "ArUco id (dictionary 4X4_50)")

    def __post_init__(self) -> None:
        check_range("part.diameter_mm", self.diameter_mm, 8.0, 60.0)
        check_range("part.height_mm", self.height_mm, 15.0, 100.0)
        check_range("part.chamfer_mm", self.chamfer_mm, 0.0, 0.3 * self.diameter_mm / 2)
        check_range("part.mass_kg", self.mass_kg, 0.005, 1.0)
        check_range("part.marker_mm", self.marker_mm, 5.0, 0.72 * self.diameter_mm)
        check_range("part.marker_id", self.marker_id, 0, 49)


@dataclass(frozen=True)
class HolderConfig:
    position_m: tuple[float, float, float] = field(
        (0.45, 0.25, 0.0), "top of the table under the holder's axis, in the robot base frame [m]"
    )
    yaw_deg: float = field(0.0, "holder rotation about the vertical [deg]")
    height_mm: float = field(40.0, "height of the holder block above the table [mm]")
    box: bool = field(True, "surround the holder with an opaque box open at the top")
    box_inner_mm: float = field(170.0, "inner side of the box [mm]")
    box_height_mm: float = field(160.0, "height of the box walls above the table [mm]")

    def __post_init__(self) -> None:
        x, y, z = self.position_m
        r = (x * x + y * y) ** 0.5
        if not 0.25 <= r <= 0.75:
            check_range("holder.position_m (horizontal reach)", r, 0.25, 0.75)
        check_range("holder.position_m[2]", z, -0.2, 0.3)
        check_range("holder.yaw_deg", self.yaw_deg, -180.0, 180.0)
        check_range("holder.height_mm", self.height_mm, 25.0, 120.0)
        check_range("holder.box_inner_mm", self.box_inner_mm, 100.0, 400.0)
        check_range("holder.box_height_mm", self.box_height_mm, 60.0, 300.0)


@dataclass(frozen=True)
class PickConfig:
    position_m: tuple[float, float, float] = field(
        (0.45, -0.15, 0.0), "table point under the part at the pick place, robot base frame [m]"
    )
    yaw_deg: float = field(0.0, "part rotation at the pick place [deg]")
    grasp_error_mm: float = field(
        0.5, "human error of the taught grasp pose, per axis, 1 sigma [mm]"
    )

    def __post_init__(self) -> None:
        x, y, _ = self.position_m
        check_range("pick.position_m (horizontal reach)", (x * x + y * y) ** 0.5, 0.25, 0.75)
        check_range("pick.yaw_deg", self.yaw_deg, -180.0, 180.0)
        check_range("pick.grasp_error_mm", self.grasp_error_mm, 0.0, 5.0)


@dataclass(frozen=True)
class BaseErrorConfig:
    offset_mm: tuple[float, float] = field(
        (0.0, 0.0), "holder offset from its believed position (x, y) [mm]"
    )

    def __post_init__(self) -> None:
        for i, v in enumerate(self.offset_mm):
            check_range(f"base_error.offset_mm[{i}]", v, -10.0, 10.0)


@dataclass(frozen=True)
class CameraConfig:
    width: int = field(640, "image width [px]")
    height: int = field(480, "image height [px]")
    fovy_deg: float = field(42.0, "vertical field of view [deg] (RealSense D435i colour)")
    noise_px: float = field(0.5, "std of Gaussian pixel noise [grey levels 0-255]")
    rate_hz: float = field(30.0, "frame rate [Hz]")

    def __post_init__(self) -> None:
        check_range("camera.width", self.width, 64, 1920)
        check_range("camera.height", self.height, 48, 1080)
        check_range("camera.fovy_deg", self.fovy_deg, 20.0, 90.0)
        check_range("camera.noise_px", self.noise_px, 0.0, 20.0)
        check_range("camera.rate_hz", self.rate_hz, 1.0, 120.0)


@dataclass(frozen=True)
class FTConfig:
    noise_n: float = field(
        0.3, "std of wrist force noise per sample [N] (torque: 1/100 of it [N·m])"
    )
    bias_n: float = field(1.0, "std of the wrist sensor's constant bias per axis [N]")
    holder_noise_n: float = field(0.02, "std of the holder-side sensor's noise [N]")

    def __post_init__(self) -> None:
        check_range("ft.noise_n", self.noise_n, 0.0, 5.0)
        check_range("ft.bias_n", self.bias_n, 0.0, 10.0)
        check_range("ft.holder_noise_n", self.holder_noise_n, 0.0, 2.0)


@dataclass(frozen=True)
class CupConfig:
    axial_stiffness: float = field(3000.0, "bellows axial stiffness [N/m]")
    bending_stiffness: float = field(20.0, "bellows bending stiffness [N·m/rad]")
    diameter_mm: float = field(18.0, "cup lip diameter [mm]")
    length_mm: float = field(50.0, "cup length from the sensor face to the lip [mm]")
    seal_tilt_deg: float = field(8.0, "the seal breaks beyond this cup-to-part tilt [deg]")
    seal_force_n: float = field(40.0, "the seal breaks beyond this pull-off force [N]")

    def __post_init__(self) -> None:
        check_range("cup.axial_stiffness", self.axial_stiffness, 200.0, 50000.0)
        check_range("cup.bending_stiffness", self.bending_stiffness, 1.0, 500.0)
        check_range("cup.diameter_mm", self.diameter_mm, 5.0, 60.0)
        check_range("cup.length_mm", self.length_mm, 20.0, 150.0)
        check_range("cup.seal_tilt_deg", self.seal_tilt_deg, 1.0, 30.0)
        check_range("cup.seal_force_n", self.seal_force_n, 5.0, 200.0)


@dataclass(frozen=True)
class DemonstratorConfig:
    speed_m_s: float = field(0.08, "mean speed of the hand between via points [m/s]")
    tremor_mm: float = field(0.4, "hand tremor amplitude (std) [mm]")
    tremor_hz: float = field(6.0, "tremor centre frequency [Hz]")
    pause_s: float = field(1.0, "the hand rests this long at the end [s]")

    def __post_init__(self) -> None:
        check_range("demonstrator.speed_m_s", self.speed_m_s, 0.01, 0.5)
        check_range("demonstrator.tremor_mm", self.tremor_mm, 0.0, 5.0)
        check_range("demonstrator.tremor_hz", self.tremor_hz, 0.5, 20.0)
        check_range("demonstrator.pause_s", self.pause_s, 0.0, 10.0)


@dataclass(frozen=True)
class CellConfig:
    """Every parameter of the simulated tending cell."""

    seed: int = field(0, "seed of all the cell's randomness (noise, bias, tremor, human error)")
    hole: HoleConfig = dataclasses.field(default_factory=HoleConfig)
    part: PartConfig = dataclasses.field(default_factory=PartConfig)
    holder: HolderConfig = dataclasses.field(default_factory=HolderConfig)
    pick: PickConfig = dataclasses.field(default_factory=PickConfig)
    base_error: BaseErrorConfig = dataclasses.field(default_factory=BaseErrorConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    ft: FTConfig = dataclasses.field(default_factory=FTConfig)
    cup: CupConfig = dataclasses.field(default_factory=CupConfig)
    demonstrator: DemonstratorConfig = dataclasses.field(default_factory=DemonstratorConfig)

    def __post_init__(self) -> None:
        check_range("seed", self.seed, 0, 2**31 - 1)
        if self.cup.diameter_mm > self.part.diameter_mm + 2.0:
            check_range(
                "cup.diameter_mm (must fit on the part)",
                self.cup.diameter_mm,
                5.0,
                self.part.diameter_mm + 2.0,
            )

    @classmethod
    def load(cls, path: str | Path) -> CellConfig:
        return load_toml(cls, path)

    @classmethod
    def from_dict(cls, data: dict) -> CellConfig:
        return from_dict(cls, data)

    def to_dict(self) -> dict:
        return to_dict(self)

    def to_toml(self) -> str:
        return to_toml(self)

    def replace(self, **sections: object) -> CellConfig:
        """Copy with whole sections or top-level fields replaced."""
        return dataclasses.replace(self, **sections)  # type: ignore[arg-type]
