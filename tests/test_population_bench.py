"""The population bench: paired tasks per drawn cell, per-cell totals, bench.json's shape."""

from __future__ import annotations

import json

import pytest

from tendtree.cli.main import main
from tendtree.experiments.population_bench import ORACLE, population_tasks
from tendtree.experiments.stats import wilson_interval
from tendtree.sim.population import draw_cells
from tendtree.skills.errors import ConfigError


def test_tasks_are_paired_across_leaves_and_carry_their_cell():
    cells = draw_cells(3, 11)
    tasks = population_tasks(
        cells, insertions=["rrrl", "spiral"], groups=["uncertainty"], trials=2, seed=4
    )
    assert len(tasks) == 2 * 3 * 2
    by_leaf = {ins: [t for t in tasks if t.insertion == ins] for ins in ("rrrl", "spiral")}
    for a, b in zip(by_leaf["rrrl"], by_leaf["spiral"], strict=True):
        assert a.cell == b.cell and a.cell_index == b.cell_index and a.skill_cell == b.skill_cell
    for t in tasks:
        drawn = cells[t.cell_index]
        assert t.skill_cell == drawn and t.teaching == ORACLE
        # the trial's cell is the drawn cell, with the trial's own seed and displacement
        assert t.cell.cup == drawn.cup and t.cell.hole == drawn.hole
        assert 2.0 <= sum(x * x for x in t.cell.base_error.offset_mm) ** 0.5 <= 4.0
    assert len({t.cell.seed for t in by_leaf["rrrl"]}) == 6
    with pytest.raises(ConfigError, match="unknown insertion"):
        population_tasks(cells, insertions=["nope"])
    wide = population_tasks(
        cells, insertions=["rrrl"], groups=["uncertainty"], trials=2, seed=4, offset_range_mm=(4, 5)
    )
    for t, w in zip(by_leaf["rrrl"], wide, strict=True):
        assert w.cell.seed == t.cell.seed and w.skill_cell == t.skill_cell
        assert 4.0 <= sum(x * x for x in w.cell.base_error.offset_mm) ** 0.5 <= 5.0


def test_population_bench_cli_writes_rows_with_intervals_and_cells(tmp_path, capsys):
    js = tmp_path / "bench.json"
    rc = main(
        [
            "bench",
            "--population",
            "2",
            "--population-seed",
            "3",
            "--insertion",
            "none",
            "--groups",
            "perfect",
            "--out",
            str(tmp_path / "out"),
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "oracle skill per cell" in text and "worst cells for none" in text
    data = json.loads(js.read_text())
    assert data == json.loads((tmp_path / "out" / "bench.json").read_text())
    (row,) = data["rows"]
    assert row["teaching"] == ORACLE and row["trials"] == 2
    for key in ("successes", "max_force_n", "p95_force_n", "wilson_low", "mean_insert_time_s"):
        assert key in row
    assert (row["wilson_low"], row["wilson_high"]) == pytest.approx(
        wilson_interval(row["successes"], 2)
    )
    assert [c["cell"] for c in row["cells"]] == [0, 1]
    assert sum(c["successes"] for c in row["cells"]) == row["successes"]
    assert max(c["max_force_n"] for c in row["cells"]) == row["max_force_n"]
    cells = data["cells"]
    assert [c["cell"] for c in cells] == [0, 1]
    drawn = draw_cells(2, 3)
    for c, cfg in zip(cells, drawn, strict=True):
        assert c["params"]["cup.bending_stiffness"] == pytest.approx(cfg.cup.bending_stiffness)
        assert c["params"]["seed"] == cfg.seed
        assert set(c["results"]) == {"none/perfect"}
    assert data["population"]["population_seed"] == 3
    assert data["population"]["ranges"]["hole.friction"] == [0.3, 1.0]


def test_worst_cells_and_cells_behind_read_the_per_cell_totals():
    from tendtree.experiments.population_bench import cells_behind, worst_cells

    def res(k, n, f):
        return {"successes": k, "trials": n, "max_force_n": f}

    report = [
        {
            "cell": 0,
            "results": {"rrrl/uncertainty": res(2, 2, 9.0), "spiral/uncertainty": res(2, 2, 20.0)},
        },
        {
            "cell": 1,
            "results": {"rrrl/uncertainty": res(1, 2, 12.0), "spiral/uncertainty": res(2, 2, 25.0)},
        },
        {
            "cell": 2,
            "results": {"rrrl/uncertainty": res(1, 2, 14.0), "spiral/uncertainty": res(0, 2, 30.0)},
        },
    ]
    # fewest successes first, the larger force first among equals
    assert [w[0] for w in worst_cells(report, "rrrl")] == [2, 1, 0]
    assert worst_cells(report, "spiral", top=1) == [(2, 0, 2, 30.0)]
    assert cells_behind(report, "rrrl", "spiral") == [1]
    assert cells_behind(report, "spiral", "rrrl") == [2]


def test_a_bad_policy_checkpoint_is_refused_before_any_trial(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    out = tmp_path / "out"
    rc = main(["bench", "--population", "1", "--policy", str(bad), "--out", str(out)])
    assert rc == 2
    assert "bad.pt" in capsys.readouterr().err
    assert not (out / "bench.json").exists()


def test_the_policy_reaches_the_rrrl_trials_only(monkeypatch):
    from tendtree.experiments import bench_trials

    cells = draw_cells(1, 0)
    tasks = population_tasks(
        cells, insertions=["rrrl", "spiral"], groups=["perfect"], policy="/x/p.pt"
    )
    assert {t.policy for t in tasks} == {"/x/p.pt"}
    seen = []

    def fake_tend(*args, **kwargs):  # records what the trial asks of tend_in_sim
        seen.append((args[2], kwargs.get("leaf")))
        raise StopIteration

    monkeypatch.setattr(bench_trials, "tend_in_sim", fake_tend)
    monkeypatch.setattr(bench_trials, "_task_skill", lambda task, prepared: None)
    for t in tasks:
        with pytest.raises(StopIteration):
            bench_trials.BenchTrials()(bench_trials.Prepared({}, {}), bench_trials.task_spec(t))
    assert seen == [("rrrl", {"policy_path": "/x/p.pt"}), ("spiral", None)]


def test_selected_cells_keep_their_index_and_trials():
    cells = draw_cells(5, 11)
    whole = population_tasks(cells, insertions=["spiral"], groups=["uncertainty"], trials=2)
    some = population_tasks(
        cells, insertions=["spiral"], groups=["uncertainty"], trials=2, only=[3, 1, 3]
    )
    assert [t.cell_index for t in some] == [3, 3, 1, 1]
    for t in some:  # the same trial as in the bench of all five cells
        same = [w for w in whole if w.label == t.label]
        assert len(same) == 1 and same[0].cell == t.cell and same[0].skill_cell == t.skill_cell
    for bad in ([5], [], [-1]):
        with pytest.raises(ConfigError, match="not in the population of 5 cells"):
            population_tasks(cells, insertions=["spiral"], only=bad)


def test_bench_cells_option_benches_only_those_cells(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["bench", "--population", "3", "--population-seed", "3", "--insertion", "none"]
    argv += ["--groups", "perfect", "--cells", "2", "--out", str(out)]
    assert main(argv) == 0
    data = json.loads((out / "bench.json").read_text())
    (row,) = data["rows"]
    assert row["trials"] == 1 and [c["cell"] for c in row["cells"]] == [2]
    assert data["population"]["cells_benched"] == [2]
    assert [c["results"] != {} for c in data["cells"]] == [False, False, True]
    capsys.readouterr()
    assert main([*argv[:-4], "--cells", "3", "--out", str(tmp_path / "o2")]) == 2
    assert "not in the population of 3 cells (0-2)" in capsys.readouterr().err
    assert main(["bench", "--cells", "1", "--out", str(tmp_path / "o3")]) == 2
    assert "--cells selects cells of a --population" in capsys.readouterr().err
