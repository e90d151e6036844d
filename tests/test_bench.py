"""The bench end to end: CLI outputs, JSON shape, and the same results with 1 and 2 workers."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from tendtree.cli.main import main
from tendtree.experiments.bench import run_bench, trial_cell
from tendtree.experiments.bench_report import summarize
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import save


@pytest.fixture(scope="module")
def skill():
    return oracle_skill(SimCell(CellConfig()))


@pytest.fixture(scope="module")
def skill_dir(skill, tmp_path_factory):
    img = np.full((skill.intrinsics.height, skill.intrinsics.width, 3), 128, np.uint8)
    return save(skill, tmp_path_factory.mktemp("skill") / "oracle", img, img)


def test_uncertainty_cells_are_displaced_2_to_4_mm_and_paired_across_leaves():
    base = CellConfig()
    offs = [
        np.hypot(*trial_cell(base, "uncertainty", 5, i).base_error.offset_mm) for i in range(50)
    ]
    assert 2.0 <= min(offs) and max(offs) <= 4.0
    assert trial_cell(base, "perfect", 5, 3).base_error.offset_mm == (0.0, 0.0)
    assert trial_cell(base, "perfect", 5, 3).seed == trial_cell(base, "uncertainty", 5, 3).seed


def test_the_uncertainty_range_is_an_option_with_the_same_directions_and_seeds():
    base = CellConfig()
    for i in range(30):
        default = trial_cell(base, "uncertainty", 5, i)
        assert trial_cell(base, "uncertainty", 5, i, (2.0, 4.0)) == default
        wide = trial_cell(base, "uncertainty", 5, i, (4.0, 5.0))
        assert 4.0 <= np.hypot(*wide.base_error.offset_mm) <= 5.0
        assert wide.seed == default.seed
        # the same direction: only the magnitude's range changed
        u, v = np.asarray(default.base_error.offset_mm), np.asarray(wide.base_error.offset_mm)
        assert np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)) == pytest.approx(1.0)
    assert trial_cell(base, "perfect", 5, 3, (4.0, 5.0)).base_error.offset_mm == (0.0, 0.0)
    for bad in [(5.0, 4.0), (-1.0, 2.0), (float("nan"), 1.0), (0.0, 11.0), (1.0,)]:
        with pytest.raises(ConfigError, match="offset range"):
            trial_cell(base, "uncertainty", 5, 0, bad)


def test_bench_cli_offset_range_reaches_the_trials_and_is_recorded(skill_dir, tmp_path, capsys):
    out = tmp_path / "wide"
    js = tmp_path / "wide.json"
    args = ["bench", "--trials", "2", "--insertion", "none", "--groups", "uncertainty"]
    rc = main([*args, "--skill", str(skill_dir), "--offset-mm", "4", "5", "--out", str(out)])
    assert rc == 0
    with open(out / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    mags = [np.hypot(float(r["offset_x_mm"]), float(r["offset_y_mm"])) for r in rows]
    assert len(mags) == 2 and all(4.0 <= m <= 5.0 for m in mags)
    assert json.loads((out / "bench.json").read_text())["offset_range_mm"] == [4.0, 5.0]
    # resuming with another range is refused, naming the option
    again = [*args, "--skill", str(skill_dir), "--resume", str(out), "--json", str(js)]
    assert main(again) == 2
    assert "offset_range_mm" in capsys.readouterr().err
    assert main([*again, "--offset-mm", "4", "5"]) == 0
    assert main([*args, "--skill", str(skill_dir), "--offset-mm", "5", "4"]) == 2
    assert "offset range must be" in capsys.readouterr().err
    assert main(["bench", "--task", "machine-tending", "--offset-mm", "4", "5"]) == 2
    assert "does not apply" in capsys.readouterr().err


def test_short_bench_cli_outputs_and_same_results_with_one_and_two_workers(
    skill, skill_dir, tmp_path
):
    out = tmp_path / "out"
    js = tmp_path / "bench.json"
    rc = main(
        [
            "bench",
            "--trials",
            "1",
            "--seed",
            "4",
            "--insertion",
            "none",
            "--groups",
            "perfect,uncertainty",
            "--workers",
            "2",
            "--skill",
            str(skill_dir),
            "--out",
            str(out),
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    for name in ("table.md", "trials.csv", "forces.png", "bench.json"):
        assert (out / name).stat().st_size > 0
    assert (out / "forces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(js.read_text())
    assert [set(r) for r in doc["rows"]] == [
        {
            "teaching",
            "insertion",
            "group",
            "successes",
            "trials",
            "max_force_n",
            "p95_force_n",
            "wilson_low",
            "wilson_high",
            "mean_insert_time_s",
        }
    ] * 2
    assert {r["teaching"] for r in doc["rows"]} == {"skill"}
    rows = {(r["insertion"], r["group"]): r for r in doc["rows"]}
    assert rows["none", "perfect"]["successes"] == 1
    assert rows["none", "uncertainty"]["successes"] == 0
    assert rows["none", "uncertainty"]["mean_insert_time_s"] is None
    table = (out / "table.md").read_text()
    assert "| Taught pose only (no search) | 1/1 | 0/1 |" in table
    with open(out / "trials.csv") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 2
    # the same seed in this process (one worker) gives the same numbers
    res = run_bench(
        skill,
        CellConfig(),
        insertions=["none"],
        groups=["perfect", "uncertainty"],
        trials=1,
        seed=4,
        workers=1,
    )
    assert summarize(res) == doc["rows"]
    for (_, r), row in zip(res, trials, strict=True):
        assert f"{r.max_holder_force_n:.3f}" == row["max_holder_force_n"]
        assert f"{r.insert_time_s:.3f}" == row["insert_time_s"]
