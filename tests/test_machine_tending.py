"""The machine-tending tree: its structure and wiring offline, the shipped example cell, and
(slow) whole episodes in the two-station cell judged by ground truth at every step."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tendtree.behaviours import keys
from tendtree.behaviours.namespace import tree_namespace
from tendtree.behaviours.wiring import key_uses, missing_inputs
from tendtree.experiments.machine_tending import (
    displaced,
    example_cell,
    example_tree,
    machine_tending_in_sim,
    teach_skills,
)
from tendtree.sim.config import CellConfig
from tendtree.skills.errors import ConfigError
from tendtree.trees.machine_tending import step_names

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "machine-tending.toml"


def test_the_shipped_example_cell_is_the_one_the_bench_uses():
    assert CellConfig.load(EXAMPLE) == example_cell()


def test_the_tree_has_its_five_steps_and_every_input_has_a_writer():
    tree = example_tree()
    names = [n.name for n in tree.iterate()]
    for step in step_names():
        assert names.count(step) == 1
    assert tree_namespace(tree) == "/machine_tending"
    assert missing_inputs(tree) == []
    uses = {u.key.rsplit("/", 1)[-1]: u for u in key_uses(tree)}
    # the re-picks read where the insertions left the part; the place reads its target
    assert "Pick" in uses[keys.PART_GRASP].readers
    assert {"RRRL insert (A)", "RRRL insert (B)", "Place"} <= set(uses[keys.PART_GRASP].writers)


def test_each_station_gets_its_own_displacement_of_2_to_4_mm():
    cfg, offsets = displaced(example_cell(), seed=5)
    assert set(offsets) == {"A", "B"}
    for o in offsets.values():
        assert 2.0 <= float(np.hypot(*o)) <= 4.0
    assert offsets["A"] != offsets["B"]
    assert cfg.base_error.offset_mm == offsets["A"] and cfg.station[0].offset_mm == offsets["B"]


def test_a_cell_without_a_second_station_is_refused():
    with pytest.raises(ConfigError, match="needs a cell with a second station"):
        example_tree(CellConfig())


@pytest.mark.slow
def test_an_episode_gets_every_step_right_under_base_errors():
    cfg = example_cell()
    skills = teach_skills(cfg)
    cell_cfg, offsets = displaced(cfg, seed=4)
    res = machine_tending_in_sim(cell_cfg, skills, "rrrl", offsets_mm=offsets)
    assert res.success, (res.truth, res.reason)
    assert all(res.steps.values()) and res.tree_success and res.reason == ""
    assert max(res.max_force_n.values()) <= 15.0


@pytest.mark.slow
def test_bench_task_machine_tending_writes_its_row(tmp_path: Path) -> None:
    from tendtree.cli.main import main

    out = tmp_path / "b.json"
    assert main(["bench", "--task", "machine-tending", "--trials", "1", "--out", str(tmp_path),
                 "--json", str(out)]) == 0  # fmt: skip
    row = json.loads(out.read_text())["rows"][0]
    assert row["trials"] == 1 and row["task"] == "machine-tending"
    assert set(row["steps"]) == set(step_names())
    assert row["successes"] == min(row["steps"].values())
    assert row["max_force_n"] > 0.0
