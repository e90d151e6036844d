"""Training sweeps: seeds and grids parsed and checked, the summary and the curves over seeds,
and a small sweep end to end through the local engine (deterministic, resumable)."""

from __future__ import annotations

import argparse
import json

import pytest

from tendtree.cli.main import main
from tendtree.cli.options import seed_list
from tendtree.experiments.train_sweep import (
    curves,
    grid_axis,
    grid_points,
    markdown,
    point_label,
    running_rate,
    summarize,
)
from tendtree.skills.errors import ConfigError


def test_seed_lists_take_ranges_and_lists_in_order():
    assert seed_list("0-3") == [0, 1, 2, 3]
    assert seed_list("5,0-2,1") == [5, 0, 1, 2]
    for bad, why in (("3-1", "is empty"), ("a", "not an integer"), ("0,", "not an integer")):
        with pytest.raises(argparse.ArgumentTypeError, match=why):
            seed_list(bad)


def test_grid_axes_are_learner_fields_with_typed_values_and_points_are_their_product():
    assert grid_axis("lr=1e-3,3e-4") == ("lr", [1e-3, 3e-4])
    assert grid_axis("batch_size=32,64") == ("batch_size", [32, 64])
    points = grid_points([grid_axis("lr=1e-3,3e-4"), grid_axis("gamma=0.5,0.9")])
    assert points == [
        {"lr": 1e-3, "gamma": 0.5},
        {"lr": 1e-3, "gamma": 0.9},
        {"lr": 3e-4, "gamma": 0.5},
        {"lr": 3e-4, "gamma": 0.9},
    ]
    assert [point_label(p) for p in points[:2]] == ["lr=0.001,gamma=0.5", "lr=0.001,gamma=0.9"]
    assert grid_points([]) == [{}] and point_label({}) == "default"
    with pytest.raises(ConfigError, match="'lrate' is not a numeric learner parameter"):
        grid_axis("lrate=1")
    with pytest.raises(ConfigError, match="'x' is not a int"):
        grid_axis("batch_size=x")
    with pytest.raises(ConfigError, match="give NAME=V1,V2"):
        grid_axis("lr")
    with pytest.raises(ConfigError, match="gamma"):  # the learner's own bounds
        grid_points([grid_axis("gamma=1.5")])
    with pytest.raises(ConfigError, match="names lr more than once"):
        grid_points([grid_axis("lr=1e-3"), grid_axis("lr=1e-4")])


def rows():
    def row(cfg, seed, greedy, success):
        return {
            "key": f"{cfg}/seed={seed}",
            "config": cfg,
            "seed": seed,
            "success": success,
            "final_success_rate": sum(success) / len(success),
            "greedy_successes": greedy,
            "greedy_trials": 4,
            "greedy_max_force_n": 10.0,
        }

    return [
        row("lr=0.001", 0, 4, [0, 1, 1]),
        row("lr=0.001", 1, 2, [0, 0, 1]),
        row("lr=0.0003", 0, 1, [0, 0, 0]),
        {"key": "lr=0.0003/seed=1", "error": "failed 3 time(s); last: boom"},
    ]


def test_summary_gives_mean_min_max_over_seeds_and_counts_errors():
    s = summarize(rows())
    assert [x["config"] for x in s] == ["lr=0.001", "lr=0.0003"]
    assert s[0]["seeds"] == [0, 1] and s[0]["greedy_success"] == [1.0, 0.5]
    assert (s[0]["greedy_success_mean"], s[0]["greedy_success_min"]) == (0.75, 0.5)
    assert s[0]["greedy_success_max"] == 1.0 and s[0]["errors"] == 0
    assert s[1]["seeds"] == [0] and s[1]["errors"] == 1
    table = markdown(s)
    assert "| lr=0.001 | 2 | 75 % | 50 % | 100 % | 0:100 1:50 | 50 % | 0 |" in table


def test_curves_are_running_rates_with_mean_and_band_over_seeds():
    assert running_rate([1, 0, 1, 1], window=2) == [1.0, 0.5, 0.5, 1.0]
    c = curves(rows())["configs"]["lr=0.001"]
    assert c["seeds"] == {"0": [0.0, 0.5, 2 / 3], "1": [0.0, 0.0, 1 / 3]}
    assert c["mean"] == pytest.approx([0.0, 0.25, 0.5])
    assert c["min"] == [0.0, 0.0, 1 / 3] and c["max"] == [0.0, 0.5, 2 / 3]


def sweep_args(out, *extra):
    return ["train", "--seeds", "0-1", "--episodes", "2", "--eval", "1", *extra, "--out", str(out)]


def test_a_local_sweep_writes_the_summary_and_curves_and_is_deterministic(tmp_path, capsys):
    assert main(sweep_args(tmp_path / "a")) == 0
    out = capsys.readouterr().out
    assert "| default | 2 |" in out
    for name in ("summary.md", "sweep.json", "curves.json", "curves.png", "trials.jsonl"):
        assert (tmp_path / "a" / name).is_file(), name
    doc = json.loads((tmp_path / "a" / "sweep.json").read_text())
    assert [r["key"] for r in doc["rows"]] == ["default/seed=0", "default/seed=1"]
    assert all(len(r["success"]) == 2 and r["greedy_trials"] == 1 for r in doc["rows"])
    # resuming a finished sweep runs nothing and gives the same rows
    assert main(sweep_args(tmp_path / "x", "--resume", str(tmp_path / "a"))[:-2]) == 0
    again = json.loads((tmp_path / "a" / "sweep.json").read_text())
    assert again["rows"] == doc["rows"] and again["finished_before"] == 2
    # other options are refused, naming them
    assert main(["train", "--seeds", "0-2", "--resume", str(tmp_path / "a")]) == 2
    assert "seeds [0, 1] (now [0, 1, 2])" in capsys.readouterr().err


def test_sweep_options_that_do_not_apply_are_refused(tmp_path, capsys):
    assert main(["train", "--workers", "2", "--out", str(tmp_path / "p.pt")]) == 2
    assert "apply to sweeps" in capsys.readouterr().err
    assert main(["train", "--seeds", "0", "--randomise", "--out", str(tmp_path / "s")]) == 2
    assert "--randomise do(es) not apply to sweeps" in capsys.readouterr().err
