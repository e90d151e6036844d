"""One way to declare a config's rules: field metadata checked in one place, one error style
naming the key (the TOML path when read from a file)."""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
from dataclasses import dataclass
from typing import ClassVar

import pytest

import tendtree
from tendtree.sim.config import CellConfig, HoleConfig
from tendtree.skills.config_io import Config, check_value, field, field_bounds, from_dict
from tendtree.skills.errors import ConfigError
from tendtree.trees.teaching import TeachingConfig

PACKAGES = ("skills", "behaviours", "trees", "sim", "experiments")


def config_classes() -> list[type]:
    found: dict[str, type] = {}
    for pkg in PACKAGES:
        mod = importlib.import_module(f"tendtree.{pkg}")
        for info in pkgutil.walk_packages(mod.__path__, f"tendtree.{pkg}."):
            if info.name.endswith("__main__"):
                continue
            m = importlib.import_module(info.name)
            for obj in vars(m).values():
                if (
                    isinstance(obj, type)
                    and obj.__name__.endswith("Config")
                    and dataclasses.is_dataclass(obj)
                    and obj.__module__ == m.__name__
                ):
                    found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[k] for k in sorted(found)]


@dataclass(frozen=True)
class Sample(Config):
    SECTION: ClassVar[str] = "sample"

    length_m: float = field(0.1, "a length [m]", unit="m", bounds=(0.0, 1.0))
    count: int = field(3, "a count", positive=True)
    mode: str = field("a", "a mode", choices=("a", "b"))
    pair_mm: tuple[float, float] = field((1.0, 2.0), "two lengths [mm]", unit="mm", bounds=(0, 5))


@dataclass(frozen=True)
class Outer(Config):
    SECTION: ClassVar[str] = ""

    inner: Sample = field(default_factory=Sample)


def test_every_config_class_derives_from_config_and_its_defaults_are_valid() -> None:
    classes = config_classes()
    assert len(classes) >= 25  # the cell's sections, the UR backend's, the leaves', the trees'
    for cls in classes:
        assert issubclass(cls, Config), f"{cls.__module__}.{cls.__name__}"
        cls()  # the defaults keep every rule


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"length_m": 1.5}, "sample.length_m = 1.5 is outside [0.0, 1.0] m"),
        ({"length_m": float("nan")}, "sample.length_m must be finite, got nan"),
        ({"length_m": "x"}, "sample.length_m must be a number, got 'x'"),
        ({"count": 0}, "sample.count = 0 must be > 0"),
        ({"count": 2.5}, "sample.count must be an integer, got 2.5"),
        ({"count": True}, "sample.count must be an integer, got True"),
        ({"mode": "c"}, "sample.mode = 'c' is not one of a, b"),
        ({"pair_mm": (1.0, 7.0)}, "sample.pair_mm[1] = 7.0 is outside [0, 5] mm"),
    ],
)
def test_each_rule_has_one_message_naming_the_key(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError) as e:
        Sample(**kwargs)
    assert str(e.value) == message


def test_a_file_gets_its_full_dotted_path() -> None:
    with pytest.raises(ConfigError) as e:
        from_dict(Outer, {"inner": {"pair_mm": [1.0, 9.0]}})
    assert str(e.value) == "inner.pair_mm[1] = 9.0 is outside [0, 5] mm"
    with pytest.raises(ConfigError, match=r"^hole\.clearance_mm = 9\.0 is outside \[0\.2, 5\.0\]"):
        CellConfig.from_dict({"hole": {"clearance_mm": 9.0}})
    with pytest.raises(ConfigError, match=r"^follow\.ibvs\.gain_zero \(λ0 = 0\.1\) must be >="):
        from_dict(TeachingConfig, {"follow": {"ibvs": {"gain_zero": 0.1}}})
    with pytest.raises(ConfigError, match=r"^unknown key 'follow\.qd'"):
        from_dict(TeachingConfig, {"follow": {"qd": 0.1}})


def test_rules_between_fields_raise_in_the_same_style() -> None:
    with pytest.raises(ConfigError) as e:
        CellConfig.from_dict({"cup": {"diameter_mm": 30.0}})
    assert str(e.value).startswith("cup.diameter_mm = 30.0 does not fit on the part")
    with pytest.raises(ConfigError) as e:
        CellConfig.from_dict({"part": {"diameter_mm": 10.0}})
    assert str(e.value) == "part.marker_mm = 13.0 is more than 7.2 mm for a 10.0 mm part"


def test_bounds_are_data_a_bench_can_draw_from() -> None:
    b = field_bounds(HoleConfig)
    assert b["clearance_mm"] == (0.2, 5.0) and b["segments"] == (12, 96)
    assert HoleConfig(clearance_mm=0.2) == HoleConfig().replace(clearance_mm=0.2)


def test_function_arguments_use_the_same_helper() -> None:
    with pytest.raises(ConfigError, match=r"^dt = 0\.0 is outside \[1e-06, 1\.0\] s$"):
        check_value("dt", 0.0, bounds=(1e-6, 1.0), unit="s")
    check_value("dt", 0.002, bounds=(1e-6, 1.0), unit="s")


def test_the_package_is_one_namespace() -> None:
    assert tendtree.__name__ == "tendtree"
