"""The bad-input campaign of the hardening issue, case by case, through the command line.

Every case must end in the project's own clear error (exit status 2 and a message that says
what is wrong), never a traceback, a hang, a silently wrong result or lost data. The loaders'
own cases (skill bounds, checkpoints, episode records, the simulated controller's sockets) are
in test_taught_skill.py, test_rrrl_checkpoint.py, test_episode_log.py, test_fuzz_loaders.py,
test_ursim_hardening.py and test_ur_driver.py; this module replays the cases a user meets at
the command line.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tendtree.cli.main import main
from tendtree.episodes.format import EVENTS_FILE, FORMAT_NAME, FORMAT_VERSION


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit status and stderr of ``tendtree argv`` (argparse errors exit through SystemExit)."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = int(e.code or 0)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


@pytest.fixture(scope="module")
def bad_toml(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("toml") / "cell.toml"
    p.write_bytes(b"\xff\xfe[hole]\nclearance_mm = 0.5\n")
    return p


@pytest.fixture(scope="module")
def episode(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A minimal complete episode log (header, one status change, an end)."""
    d = tmp_path_factory.mktemp("log") / "0000-tend"
    d.mkdir()
    records = [
        {"type": "header", "format": FORMAT_NAME, "version": FORMAT_VERSION, "run": {}},
        {"type": "tree", "nodes": [{"id": 0, "parent": -1, "name": "Root", "type": "Sequence"}]},
        {"type": "status", "i": 0, "t": 0.0, "changed": {"0": "RUNNING"}},
        {"type": "end", "status": "SUCCESS", "ticks": 1, "duration_s": 0.002, "reason": ""},
    ]
    (d / EVENTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in records))
    return d


CLI_CASES = {
    # item 3: a NaN tolerance passed everything
    "replay --stream-tol nan": (["log", "replay", "x", "--stream-tol", "nan"], "stream-tol"),
    # item 5: arguments accepted that did nothing
    "teach --occlude -5 -1": (["teach", "--out", "o", "--occlude", "-5", "-1"], "--occlude"),
    "train --eval -1": (["train", "--eval", "-1"], "--eval"),
    "ursim --force-limit nan": (["ursim", "--force-limit", "nan"], "--force-limit"),
    # item 9: resource exhaustion before validation
    "bench --trials 1e9": (["bench", "--trials", "1000000000"], "--trials"),
    "bench --workers 1000": (["bench", "--workers", "1000"], "--workers"),
    # item 10: tracebacks
    "bench --groups ''": (["bench", "--groups", ""], "--groups"),
    "bench --insertion ''": (["bench", "--insertion", ""], "--insertion"),
    "bench --seed -5": (["bench", "--seed", "-5"], "--seed"),
    "ursim --rtde-port 70000": (["ursim", "--rtde-port", "70000"], "--rtde-port"),
    "tend --json DIR": (["tend", "--skill", "s", "--json", "."], "is a folder"),
    "train --out DIR": (["train", "--out", "."], "is a folder"),
    "teach --out a file": (["teach", "--out", __file__], "not a folder"),
}


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_bad_options_are_refused_before_any_work(case: str, capsys) -> None:
    argv, where = CLI_CASES[case]
    code, err = run(argv, capsys)
    assert code == 2 and where in err, err


@pytest.mark.parametrize("command", ["cell", "doctor", "teach", "ursim"])
def test_toml_that_is_not_utf8_is_a_clear_error(command: str, bad_toml: Path, capsys) -> None:
    argv = [command, "--cell", str(bad_toml)] + (["--out", "o"] if command == "teach" else [])
    code, err = run(argv, capsys)
    assert code == 2 and "not UTF-8" in err, err


def test_a_bore_too_deep_for_its_holder_is_refused_by_tendtree_cell(tmp_path, capsys) -> None:
    p = tmp_path / "cell.toml"
    p.write_text("[hole]\ndepth_mm = 60.0\n[holder]\nheight_mm = 40.0\n")
    code, err = run(["cell", "--cell", str(p)], capsys)
    assert code == 2 and "hole.depth_mm = 60.0 does not fit in the holder" in err, err


def test_replay_never_writes_into_an_existing_episode(episode: Path, capsys) -> None:
    before = (episode / EVENTS_FILE).read_bytes()
    code, err = run(["log", "replay", str(episode), "--out", str(episode)], capsys)
    assert code == 2 and "not empty" in err, err
    assert (episode / EVENTS_FILE).read_bytes() == before  # nothing appended


def test_truncated_stream_chunk_is_a_clear_error(episode: Path, tmp_path, capsys) -> None:
    d = tmp_path / "ep"
    shutil.copytree(episode, d)
    np.savez(d / "streams-0000.npz", **{"wrench.t": np.zeros(3), "wrench.v": np.zeros((3, 6))})
    raw = (d / "streams-0000.npz").read_bytes()
    (d / "streams-0000.npz").write_bytes(raw[: len(raw) // 2])
    code, err = run(["log", "summary", str(d)], capsys)
    assert code == 2 and "streams-0000.npz: unreadable stream chunk" in err, err


def test_chunks_of_mismatched_shapes_are_a_clear_error(episode: Path, tmp_path, capsys) -> None:
    d = tmp_path / "ep"
    shutil.copytree(episode, d)
    np.savez(d / "streams-0000.npz", **{"wrench.t": np.zeros(3), "wrench.v": np.zeros((3, 6))})
    np.savez(d / "streams-0001.npz", **{"wrench.t": np.zeros(2), "wrench.v": np.zeros((2, 4))})
    code, err = run(["log", "summary", str(d)], capsys)
    assert code == 2 and "4 columns here, 6 in the earlier chunks" in err, err


@pytest.mark.parametrize(
    ("record", "message"),
    [
        ({"type": "status", "i": 3, "t": 0.1}, "needs 'changed'"),
        ({"type": "status", "i": 3, "t": 0.1, "changed": {"0": "EXPLODED"}}, "statuses"),
        ({"type": "end", "status": "SUCCESS", "ticks": "many", "reason": ""}, "needs 'ticks'"),
        ({"type": "tree", "nodes": [{"id": 5}]}, "tree node 0"),
    ],
)
def test_well_formed_records_with_wrong_fields_are_refused(
    episode: Path, tmp_path, capsys, record: dict, message: str
) -> None:
    d = tmp_path / "ep"
    shutil.copytree(episode, d)
    lines = (d / EVENTS_FILE).read_text().splitlines()
    lines.insert(2, json.dumps(record))
    (d / EVENTS_FILE).write_text("\n".join(lines) + "\n")
    code, err = run(["log", "summary", str(d)], capsys)
    assert code == 2 and message in err, err


def test_deeply_nested_json_in_a_log_is_refused(episode: Path, tmp_path, capsys) -> None:
    d = tmp_path / "ep"
    shutil.copytree(episode, d)
    with (d / EVENTS_FILE).open("a") as f:
        f.write('{"type": "bb", "value": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
        f.write(json.dumps({"type": "x"}) + "\n")  # the deep line is not the last one
    code, err = run(["log", "summary", str(d)], capsys)
    assert code == 2 and "nested too deeply" in err, err


def test_replay_options_from_the_header_are_validated(episode: Path, tmp_path, capsys) -> None:
    d = tmp_path / "ep"
    shutil.copytree(episode, d)
    lines = (d / EVENTS_FILE).read_text().splitlines()
    header = json.loads(lines[0])
    header["run"] = {
        "command": "tend",
        "cell": {},
        "skill_dir": str(tmp_path),
        "options": {"insertion": "spiral", "timeout_s": "long", "force_every": 0},
    }
    lines[0] = json.dumps(header)
    (d / EVENTS_FILE).write_text("\n".join(lines) + "\n")
    code, err = run(["log", "replay", str(d)], capsys)
    assert code == 2 and "run.options." in err, err


def test_tend_json_into_a_folder_leaves_no_stray_file(tmp_path, capsys) -> None:
    code, _ = run(["tend", "--skill", str(tmp_path), "--json", str(tmp_path)], capsys)
    assert code == 2
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def oracle_skill_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CellConfig
    from tendtree.sim.oracle import oracle_skill
    from tendtree.skills import taught_skill

    cell = SimCell(CellConfig())
    skill = oracle_skill(cell)
    img = np.zeros((skill.intrinsics.height, skill.intrinsics.width, 3), np.uint8)
    return taught_skill.save(skill, tmp_path_factory.mktemp("skill") / "skill", img, img)


def test_a_skill_that_cannot_be_executed_fails_the_bench(
    oracle_skill_dir: Path, tmp_path, capsys
) -> None:
    # the holder and the pick place swapped: the taught path runs into the holder's box
    cell = tmp_path / "moved.toml"
    cell.write_text(
        "[holder]\nposition_m = [0.45, -0.15, 0.0]\n[pick]\nposition_m = [0.45, 0.25, 0.0]\n"
    )
    argv = ["bench", "--skill", str(oracle_skill_dir), "--cell", str(cell), "--trials", "1"]
    argv += ["--insertion", "none", "--groups", "perfect", "--out", str(tmp_path / "out")]
    # the skill records its cell: another one is refused before any trial, naming what differs
    code, err = run(argv, capsys)
    assert code == 2 and "was taught in another cell" in err, err
    assert "holder.position_m" in err and "pick.position_m" in err
    # a skill that records no loadable cell (as before cells were recorded) is tried in the
    # cell given, and no trial gets far
    import dataclasses

    from tendtree.skills import taught_skill

    skill, rf1, rf2 = taught_skill.load(oracle_skill_dir)
    old_style = {k: skill.metadata[k] for k in ("robot", "tool", "teaching_method")}
    bare = dataclasses.replace(skill, metadata=old_style | {"cell": {"seed": 0}})
    bare_dir = taught_skill.save(bare, tmp_path / "bare", rf1, rf2)
    argv[2] = str(bare_dir)
    code, err = run(argv, capsys)
    assert code == 2 and "no trial reached the insertion" in err, err
