"""Building trees for a real robot loads no simulator: importing any module of the tree library
leaves MuJoCo and ``tendtree.sim`` out of ``sys.modules`` (each in a fresh interpreter, so the
imports of other tests cannot hide one)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

TREES = Path(__file__).resolve().parent.parent / "trees"
MODULES = sorted(
    "tendtree.trees" + ("" if p.stem == "__init__" else f".{p.stem}") for p in TREES.glob("*.py")
)

PROBE = """
import importlib, json, sys
importlib.import_module({module!r})
loaded = sorted(sys.modules)
print(json.dumps({{
    "mujoco": [m for m in loaded if m == "mujoco" or m.startswith("mujoco.")],
    "sim": [m for m in loaded if m == "tendtree.sim" or m.startswith("tendtree.sim.")],
    "above": [m for m in loaded if m.split(".")[:2] in (
        ["tendtree", "experiments"], ["tendtree", "episodes"], ["tendtree", "cli"])],
    "rrrl_leaf": "tendtree.behaviours.rrrl_insert" in sys.modules,
}}))
"""


def loaded_by(module: str) -> dict[str, object]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(module=module)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_tree_library_has_modules() -> None:
    assert "tendtree.trees.tending" in MODULES and "tendtree.trees.teaching" in MODULES


@pytest.mark.parametrize("module", MODULES)
def test_importing_a_tree_module_loads_no_simulator(module: str) -> None:
    got = loaded_by(module)
    assert got["mujoco"] == [], f"{module} loads MuJoCo"
    assert got["sim"] == [], f"{module} loads the simulator"
    assert got["above"] == [], f"{module} loads a layer above the tree library"


def test_the_tending_tree_loads_the_rrrl_leaf_only_when_built() -> None:
    assert loaded_by("tendtree.trees.tending")["rrrl_leaf"] is False


def test_the_probe_sees_the_simulator_when_it_is_loaded() -> None:
    got = loaded_by("tendtree.sim.cell")
    assert "mujoco" in got["mujoco"] and "tendtree.sim.cell" in got["sim"]
