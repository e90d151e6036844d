"""UR backend configuration and the camera calibration file: validation and round trips."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.robot import CameraIntrinsics
from tendtree.skills.transforms import make_T, rot_x
from tendtree.skills.ur.calibration import CameraCalibration
from tendtree.skills.ur.config import URConfig


def test_defaults_are_safe() -> None:
    cfg = URConfig()
    assert cfg.limits.enforce
    assert cfg.limits.max_joint_speed <= 1.05
    assert cfg.limits.max_force <= 30.0
    assert cfg.wrench.sign == -1.0
    assert cfg.connection.stall_timeout_s < 0.1


def test_toml_round_trip(tmp_path) -> None:
    cfg = URConfig.from_dict(
        {"connection": {"host": "10.0.0.2"}, "suction": {"output": "standard", "pin": 3}}
    )
    p = tmp_path / "ur.toml"
    p.write_text(cfg.to_toml())
    back = URConfig.load(p)
    assert back.connection.host == "10.0.0.2"
    assert back.suction.output_bit == 3
    assert back.base_dir == str(tmp_path)
    assert back.resolve("calibration.toml") == tmp_path / "calibration.toml"
    assert "[limits]" in cfg.to_toml() and "rad/s" in cfg.to_toml()


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"limits": {"max_force": 500.0}}, "limits.max_force"),
        ({"limits": {"max_joint_speed": 5.0}}, "limits.max_joint_speed"),
        ({"suction": {"output": "tool", "pin": 2}}, "suction.pin"),
        ({"suction": {"output": "analog"}}, "suction.output"),
        ({"servo": {"gain": 50.0}}, "servo.gain"),
        ({"wrench": {"sign": 0.5}}, "wrench.sign"),
        ({"connection": {"stall_timeout_s": 0.5}}, "connection.stall_timeout_s"),
        ({"connection": {"hots": "x"}}, "connection.hots"),
    ],
)
def test_bad_values_name_the_key(data, key) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        URConfig.from_dict(data)


def test_io_bits() -> None:
    cfg = URConfig()
    assert cfg.suction.output_bit == 16  # tool DO0 is bit 16 of actual_digital_output_bits
    assert cfg.suction.vacuum_bit == 16
    none = URConfig.from_dict({"suction": {"vacuum_input": "none"}})
    assert none.suction.vacuum_bit is None


def test_calibration_round_trip(tmp_path) -> None:
    T = make_T(rot_x(0.45), [0.0, 0.05, -0.045])
    intr = CameraIntrinsics(640, 480, 625.3, 625.3, 319.5, 239.5)
    cal = CameraCalibration(intr, T, (0.01, -0.02, 0.0, 0.0, 0.0), "http://x/stream.mjpg", "test")
    p = cal.save(tmp_path / "cal.toml")
    back = CameraCalibration.load(p)
    assert back.intrinsics == intr
    np.testing.assert_allclose(back.tcp_T_cam, T, atol=1e-15)
    assert back.distortion == (0.01, -0.02, 0.0, 0.0, 0.0)
    assert back.source == "http://x/stream.mjpg"


def test_calibration_errors(tmp_path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("[intrinsics]\nwidth = 640\n")
    with pytest.raises(ConfigError, match="missing key"):
        CameraCalibration.load(p)
    with pytest.raises(ConfigError, match="cannot read"):
        CameraCalibration.load(tmp_path / "absent.toml")
    with pytest.raises(ConfigError, match="rigid"):
        CameraCalibration(CameraIntrinsics(8, 8, 1.0, 1.0, 4.0, 4.0), np.eye(4) * 2)


@pytest.mark.parametrize("field_name", ["task_frame", "wrench", "limits"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
@pytest.mark.parametrize("enforce", [True, False])
def test_force_mode_refuses_non_finite_commands(field_name: str, bad: float, enforce: bool) -> None:
    """A NaN compares False with every limit: it must not slip through to forceMode."""
    from tendtree.skills.errors import ForceLimitError
    from tendtree.skills.robot import ForceModeCommand
    from tendtree.skills.ur.robot import URRobot

    robot = URRobot(URConfig.from_dict({"limits": {"enforce": enforce}}))
    fields = {
        "task_frame": np.eye(4),
        "selection": np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
        "wrench": np.array([1.0, 0.0, 5.0, 0.0, 0.0, 0.0]),
        "limits": np.array([0.01, 0.01, 0.02, 0.1, 0.1, 0.1]),
    }
    robot._check_force_limits(ForceModeCommand(**fields))  # the finite command passes
    fields[field_name] = fields[field_name].copy()
    fields[field_name].flat[0] = bad
    with pytest.raises(ForceLimitError, match="finite"):
        robot._check_force_limits(ForceModeCommand(**fields))
