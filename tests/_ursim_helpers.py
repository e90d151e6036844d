"""Shared set-up for the tests that drive the UR backend against the simulated controller."""

from __future__ import annotations

from pathlib import Path

from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.scene import build
from tendtree.skills.transforms import T_to_pose
from tendtree.skills.ur.config import CameraConfig as URCameraConfig
from tendtree.skills.ur.config import ConnectionConfig, ToolConfig, URConfig


def small_cell(tmp: Path) -> tuple[CellConfig, Path]:
    """The default cell with a 160x120 camera (cheap to render), written to a TOML file."""
    cfg = CellConfig(camera=CameraConfig(width=160, height=120))
    path = tmp / "cell.toml"
    path.write_text(cfg.to_toml())
    return cfg, path


def ur_config(cell: CellConfig, info: dict, camera: bool = True) -> URConfig:
    """Backend configuration for the simulated controller: loopback, the cell's TCP and camera."""
    tcp = tuple(float(v) for v in T_to_pose(build(cell)[1].flange_T_tcp))
    return URConfig(
        connection=ConnectionConfig(host="127.0.0.1"),
        tool=ToolConfig(tcp_offset=tcp),  # type: ignore[arg-type]
        camera=URCameraConfig(
            source=info["camera_url"] or "0", calibration=info["calibration"] or "x", enabled=camera
        ),
    )
