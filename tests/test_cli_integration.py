"""The commands work together: a logged tend episode summarises and replays, the bench compares
teaching methods and logs every trial (in worker processes too), the action-set comparison and
the demo run end to end."""

from __future__ import annotations

import csv
import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest

from tendtree.cli.main import main
from tendtree.episodes.observe import bench_trial_log
from tendtree.episodes.reader import EpisodeLog, find_episodes
from tendtree.episodes.replay import replay_episode
from tendtree.experiments.bench import run_bench
from tendtree.experiments.table2 import markdown_table, row_label
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.skills.errors import ConfigError
from tendtree.skills.taught_skill import save

SMALL = CellConfig(camera=CameraConfig(width=320, height=240))


@pytest.fixture(scope="module")
def cell_toml(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("cell") / "cell.toml"
    p.write_text(SMALL.to_toml())
    return p


@pytest.fixture(scope="module")
def skill_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    skill = oracle_skill(SimCell(SMALL))
    img = np.full((skill.intrinsics.height, skill.intrinsics.width, 3), 128, np.uint8)
    return save(skill, tmp_path_factory.mktemp("skill") / "oracle", img, img)


def test_logged_tend_episode_summarises_and_replays(
    skill_dir: Path, cell_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logs, js = tmp_path / "logs", tmp_path / "tend.json"
    rc = main(
        [
            "tend",
            "--skill",
            str(skill_dir),
            "--cell",
            str(cell_toml),
            "--insertion",
            "spiral",
            "--offset-mm",
            "2.5",
            "1.0",
            "--log",
            str(logs),
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    doc = json.loads(js.read_text())
    (ep_dir,) = find_episodes(logs)
    assert doc["episode_log"] == str(ep_dir) and ep_dir.name == "0000-tend-spiral"
    ep = EpisodeLog.open(ep_dir)
    assert ep.outcome == "SUCCESS" and ep.run["command"] == "tend"
    assert ep.run["options"] == {"insertion": "spiral", "timeout_s": 120.0}
    assert ep.run["cell"]["base_error"]["offset_mm"] == [2.5, 1.0]
    assert ep.ticks == doc["ticks"] > 1000
    assert ep.duration_s == pytest.approx(doc["episode_time_s"])
    assert ep.end["metrics"]["max_holder_force_n"] == pytest.approx(doc["max_holder_force_n"])
    capsys.readouterr()
    assert main(["log", "summary", str(logs)]) == 0
    out = capsys.readouterr().out
    assert "tend (spiral), seed 0" in out and "outcome    SUCCESS" in out
    assert main(["log", "replay", str(ep_dir)]) == 0
    assert capsys.readouterr().out.startswith(f"REPRODUCED: {ep_dir}")
    rep = replay_episode(ep_dir)
    assert rep.reproduced and rep.transitions >= 10
    assert set(rep.stream_deviation) >= {"wrench", "tcp", "holder_wrench"}
    assert all(v == 0.0 for v in rep.stream_deviation.values()), rep.stream_deviation


def test_bench_logs_every_trial_in_worker_processes(skill_dir: Path, tmp_path: Path) -> None:
    res = run_bench(
        skill_dir,
        SMALL,
        insertions=["none"],
        groups=["perfect", "uncertainty"],
        trials=1,
        seed=4,
        workers=2,
        observe=functools.partial(bench_trial_log, str(tmp_path / "logs")),
    )
    eps = {p.name[5:]: p for p in find_episodes(tmp_path / "logs")}
    assert sorted(eps) == ["none-perfect-000", "none-uncertainty-000"]
    for task, r in res:
        ep = EpisodeLog.open(eps[f"none-{task.group}-000"])
        assert ep.outcome == ("SUCCESS" if r.tree_success else "FAILURE")
        assert ep.run["skill_dir"] == str(skill_dir.resolve())
        assert ep.run["cell"]["seed"] == r.seed and ep.reason == r.reason
    rep = replay_episode(eps["none-uncertainty-000"])
    assert rep.reproduced, rep.text()
    assert rep.replayed.outcome == "FAILURE"  # 2-4 mm off and no search: the press fails
    with pytest.raises(ConfigError, match="saved directories"):
        run_bench(
            oracle_skill(SimCell(SMALL)),
            SMALL,
            insertions=["none"],
            groups=["perfect"],
            trials=1,
            observe=functools.partial(bench_trial_log, str(tmp_path / "x")),
        )


def test_bench_compares_teaching_methods(
    cell_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, js = tmp_path / "out", tmp_path / "bench.json"
    rc = main(
        [
            "bench",
            "--cell",
            str(cell_toml),
            "--teaching",
            "ibvs,pendant",
            "--trials",
            "1",
            "--insertion",
            "none",
            "--groups",
            "perfect",
            "--workers",
            "1",
            "--out",
            str(out),
            "--json",
            str(js),
            "--log",
            str(tmp_path / "logs"),
        ]
    )
    assert rc == 0
    doc = json.loads(js.read_text())
    assert [(r["teaching"], r["insertion"], r["group"], r["trials"]) for r in doc["rows"]] == [
        ("ibvs", "none", "perfect", 1),
        ("pendant", "none", "perfect", 1),
    ]
    assert doc["teaching"] == ["ibvs", "pendant"]
    assert [r["teaching"] for r in doc["table1"]] == ["ibvs", "pendant"]
    t1 = {r["teaching"]: r for r in doc["table1"]}
    # IBVS teaching is contact-free; the pendant operator presses the part into the holder
    assert t1["ibvs"]["max_force_n_max"] < 3.0 < t1["pendant"]["max_force_n_max"]
    assert t1["pendant"]["time_s_min"] > t1["ibvs"]["time_s_min"]
    table = (out / "table.md").read_text()
    assert re.search(r"^\| Only IBVS \| [01]/1 \|", table, re.M)
    assert re.search(
        r"^\| Only teach-pendant \| [01]/1 \| .* \| 55 % / 17 %, 15 N \|$", table, re.M
    )
    assert "| Our method | 1 (1) |" in (out / "table1.md").read_text()
    with open(out / "trials.csv") as f:
        assert [r["teaching"] for r in csv.DictReader(f)] == ["ibvs", "pendant"]
    names = sorted(p.name[5:] for p in find_episodes(tmp_path / "logs"))
    assert names == ["ibvs-none-perfect-000", "pendant-none-perfect-000"]
    for method in ("ibvs", "pendant"):
        assert (out / "skills" / method / "skill.json").is_file()
    printed = capsys.readouterr().out
    assert "Table I: teaching" in printed and "Table II: execution" in printed


def test_row_labels_follow_the_paper() -> None:
    assert row_label("pendant", "spiral") == "Teach-pendant + spiral searching"
    assert row_label("hand-guiding", "none") == "Only hand-guiding"
    assert row_label("ibvs", "rrrl") == "IBVS + RRRL (ours)"
    assert row_label("skill", "spiral") == "Taught pose + spiral searching"
    rows = [
        {
            "teaching": t,
            "insertion": i,
            "group": g,
            "successes": 1,
            "trials": 2,
            "max_force_n": 12.0,
            "mean_insert_time_s": 1.0,
        }
        for t in ("hand-guiding", "ibvs")
        for i in ("spiral", "rrrl")
        for g in ("perfect", "uncertainty")
    ]
    lines = markdown_table(rows).splitlines()
    assert [ln.split(" | ")[0] for ln in lines[2:]] == [
        "| Hand-guiding + spiral searching",
        "| Hand-guiding + RRRL",
        "| IBVS + spiral searching",
        "| IBVS + RRRL (ours)",
    ]
    assert lines[2].endswith("| 1/2 | 1/2 | 12.0 N | 1.0 s | 51 % / 33 %, 35 N |")
    assert lines[3].endswith("| – |")  # no paper figure for hand-guiding + RRRL


def test_bench_actions_prints_the_three_sets_beside_the_paper(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    js = tmp_path / "actions.json"
    assert main(["bench", "--actions", "--trials", "3", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    rows = [
        ln
        for ln in out.splitlines()
        if re.match(r"^(operational_space_6d|fz_plus_one_axis|paper_4) ", ln)
    ]
    assert len(rows) == 3
    assert [ln.split()[0] for ln in rows] == ["operational_space_6d", "fz_plus_one_axis", "paper_4"]
    assert [re.search(r"(\d+) %", ln).group(1) for ln in rows] == ["32", "60", "69"]
    doc = json.loads(js.read_text())
    assert [(r["trials"], r["paper_rate"]) for r in doc["action_sets"]] == [
        (3, 0.32),
        (3, 0.60),
        (3, 0.69),
    ]
    assert (doc["steps"], doc["amplitude_n"], doc["seed"]) == (20, 10.0, 2021)


def test_demo_runs_end_to_end(
    cell_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, js = tmp_path / "demo", tmp_path / "demo.json"
    rc = main(
        [
            "demo",
            "--trials",
            "1",
            "--cell",
            str(cell_toml),
            "--workers",
            "1",
            "--out",
            str(out),
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert "camera 320x240" in printed and "teaching time" in printed
    doc = json.loads(js.read_text())
    assert doc["teach_metrics"]["success"] and doc["teach_metrics"]["max_contact_force_n"] < 3.0
    assert doc["teaching"] == ["ibvs"]
    assert [(r["teaching"], r["insertion"], r["group"]) for r in doc["rows"]] == [
        ("ibvs", i, g) for i in ("none", "spiral", "rrrl") for g in ("perfect", "uncertainty")
    ]
    rrrl = {r["group"]: r for r in doc["rows"] if r["insertion"] == "rrrl"}
    assert rrrl["perfect"]["successes"] == 1
    for name in ("table.md", "trials.csv", "forces.png", "bench.json"):
        assert (out / name).stat().st_size > 0
    assert "| IBVS + RRRL (ours) | 1/1 |" in printed
    assert f"Outputs in {out}/" in printed


def _swapped_policy(path: Path, rows: list[int]) -> Path:
    """The shipped policy's network with its output rows reordered: another policy."""
    import torch

    from tendtree.skills.rrrl.shipped import default_policy_file

    payload = torch.load(str(default_policy_file()), weights_only=True)
    for k in ("net.4.weight", "net.4.bias"):
        payload["state_dict"][k] = payload["state_dict"][k][rows].clone()
    torch.save(payload, path)
    return path


def test_tend_with_another_policy_logs_it_and_replays_with_it(
    skill_dir: Path, cell_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = _swapped_policy(tmp_path / "other.pt", [1, 0, 2, 3])
    base = ["tend", "--skill", str(skill_dir), "--cell", str(cell_toml), "--insertion", "rrrl"]
    base += ["--offset-mm", "2.5", "1.0"]
    runs = {}
    for name, extra in (("shipped", []), ("other", ["--policy", str(other)])):
        js, logs = tmp_path / f"{name}.json", tmp_path / f"logs-{name}"
        main([*base, *extra, "--json", str(js), "--log", str(logs)])
        runs[name] = (json.loads(js.read_text()), find_episodes(logs)[0])
    (shipped, _), (doc, ep_dir) = runs["shipped"], runs["other"]
    assert (doc["insert_time_s"], doc["max_wrist_force_n"]) != (
        shipped["insert_time_s"],
        shipped["max_wrist_force_n"],
    )
    opts = EpisodeLog.open(ep_dir).run["options"]
    assert opts["policy"] == str(other.resolve()) and len(opts["policy_sha256"]) == 64
    capsys.readouterr()
    assert main(["log", "replay", str(ep_dir)]) == 0  # with the logged policy, not the shipped
    assert capsys.readouterr().out.startswith(f"REPRODUCED: {ep_dir}")
    _swapped_policy(other, [2, 0, 1, 3])  # the file rewritten with other weights
    assert main(["log", "replay", str(ep_dir)]) == 2
    assert "changed since the episode was logged" in capsys.readouterr().err
    other.unlink()
    assert main(["log", "replay", str(ep_dir)]) == 2
    assert "the policy checkpoint" in capsys.readouterr().err


def test_bench_trial_logs_record_the_policy_and_replay_with_it(
    skill_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = _swapped_policy(tmp_path / "other.pt", [1, 0, 2, 3])
    logs = tmp_path / "logs"
    argv = ["bench", "--skill", str(skill_dir), "--insertion", "rrrl", "--groups", "uncertainty"]
    argv += ["--trials", "1", "--policy", str(other), "--log", str(logs)]
    assert main([*argv, "--out", str(tmp_path / "out")]) in (0, 1)
    (ep_dir,) = find_episodes(logs)
    assert EpisodeLog.open(ep_dir).run["options"]["policy"] == str(other.resolve())
    capsys.readouterr()
    assert main(["log", "replay", str(ep_dir)]) == 0
    assert capsys.readouterr().out.startswith(f"REPRODUCED: {ep_dir}")


def test_a_policy_is_refused_before_running_if_bad_or_unused(
    skill_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    logs = tmp_path / "logs"
    rc = main(["tend", "--skill", str(skill_dir), "--policy", str(bad), "--log", str(logs)])
    assert rc == 2 and "bad.pt" in capsys.readouterr().err
    assert not logs.exists() or not find_episodes(logs)
    good = _swapped_policy(tmp_path / "good.pt", [0, 1, 2, 3])
    argv = ["--skill", str(skill_dir), "--policy", str(good), "--insertion", "spiral"]
    assert main(["tend", *argv]) == 2
    assert "no rrrl leaf in --insertion spiral" in capsys.readouterr().err
    assert main(["bench", *argv, "--out", str(tmp_path / "out")]) == 2
    assert "no rrrl leaf" in capsys.readouterr().err
    assert not (tmp_path / "out" / "bench.json").exists()


def test_a_tend_with_the_default_chain_replays_and_a_bad_chain_is_refused(
    skill_dir: Path, cell_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logs = tmp_path / "logs"
    argv = ["tend", "--skill", str(skill_dir), "--cell", str(cell_toml), "--offset-mm", "2.5"]
    assert main([*argv, "1.0", "--log", str(logs)]) == 0  # tend's default: rrrl+gentle-spiral
    (ep_dir,) = find_episodes(logs)
    assert EpisodeLog.open(ep_dir).run["options"]["insertion"] == "rrrl+gentle-spiral"
    capsys.readouterr()
    assert main(["log", "replay", str(ep_dir)]) == 0
    assert capsys.readouterr().out.startswith(f"REPRODUCED: {ep_dir}")
    head = ep_dir / "episode.jsonl"
    lines = head.read_text().splitlines()
    first = json.loads(lines[0])
    first["run"]["options"]["insertion"] = "rrrl+wiggle"
    head.write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    assert main(["log", "replay", str(ep_dir)]) == 2
    err = capsys.readouterr().err
    assert "run.options.insertion" in err and "unknown insertion 'wiggle'" in err
