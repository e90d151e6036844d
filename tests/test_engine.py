"""The execution engine: rows of pure trial functions, retries of dead workers and failing
trials (bounded, then an error row), plain-data checks, the streamed and resumed output folder."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from tendtree.experiments.engine import (
    InlineEngine,
    ProcessEngine,
    check_plain,
    make_engine,
    run_trials,
)
from tendtree.experiments.trial_store import RUN_JSON, TRIALS_JSONL, TrialStore
from tendtree.skills.errors import ConfigError, TendtreeError


class Polynomial:
    """A pure trial: ``scale * x**2``, after ``sleep_s``; ``die_once``/``raise`` fail on
    purpose (the first run only, when a marker file does not exist yet)."""

    def prepare(self, context: dict[str, Any]) -> float:
        return float(context["scale"])

    def __call__(self, scale: float, spec: dict[str, Any]) -> dict[str, Any]:
        time.sleep(spec.get("sleep_s", 0.0))
        marker = spec.get("die_once")
        if marker and not os.path.exists(marker):
            Path(marker).write_text("died")
            os._exit(3)
        if spec.get("raise"):
            raise RuntimeError(f"trial {spec['key']} always fails")
        return {"key": spec["key"], "y": scale * spec["x"] ** 2, "pid": os.getpid()}


def specs(n: int, **extra: Any) -> list[dict[str, Any]]:
    return [{"key": f"t{i:02d}", "x": float(i), **extra} for i in range(n)]


def rows_by_index(it: Any) -> dict[int, dict[str, Any]]:
    return dict(it)


def test_inline_and_process_engines_give_the_same_rows_whatever_the_order_they_finish_in():
    ss = specs(6)
    inline = rows_by_index(run_trials(Polynomial(), {"scale": 0.5}, ss, InlineEngine()))
    procs = rows_by_index(run_trials(Polynomial(), {"scale": 0.5}, ss, ProcessEngine(2)))
    assert sorted(inline) == sorted(procs) == list(range(6))
    for i in range(6):
        assert inline[i]["y"] == procs[i]["y"] == 0.5 * i**2
    assert {r["pid"] for r in inline.values()} == {os.getpid()}
    assert len({r["pid"] for r in procs.values()}) == 2  # two workers shared the trials


def test_a_worker_killed_mid_trial_is_replaced_and_its_trial_run_again():
    class KillFirst(ProcessEngine):
        killed: list[int] = []

        def wait(self) -> Any:
            if not self.killed:
                time.sleep(1.0)  # the trials sleep 2 s: the kill lands inside one
                w = next(w for w in self._workers if w.busy == 0)
                os.kill(w.proc.pid, signal.SIGKILL)
                self.killed.append(w.proc.pid)
            return super().wait()

    engine = KillFirst(2)
    rows = rows_by_index(run_trials(Polynomial(), {"scale": 2.0}, specs(3, sleep_s=2.0), engine))
    assert len(engine.killed) == 1
    assert sorted(rows) == [0, 1, 2]
    assert [rows[i]["y"] for i in range(3)] == [0.0, 2.0, 8.0]
    assert rows[0]["pid"] != engine.killed[0]  # a new worker ran it
    assert engine.worker_pids() == []  # closed: no worker left


def test_a_worker_that_dies_once_is_retried_and_one_that_always_fails_becomes_an_error_row(
    tmp_path,
):
    ss = specs(2)
    ss[0]["die_once"] = str(tmp_path / "died")
    ss[1]["raise"] = True
    rows = rows_by_index(run_trials(Polynomial(), {"scale": 1.0}, ss, ProcessEngine(1)))
    assert (tmp_path / "died").read_text() == "died"
    assert rows[0] == {"key": "t00", "y": 0.0, "pid": rows[0]["pid"]}
    assert set(rows[1]) == {"key", "error"}
    assert rows[1]["error"].startswith("failed 3 time(s); last: RuntimeError: trial t01")


def test_death_of_the_worker_counts_as_an_attempt_and_is_named_in_the_error_row(tmp_path):
    ss = [{"key": "d", "x": 1.0, "die_once": str(tmp_path / "m")}]
    rows = rows_by_index(run_trials(Polynomial(), {"scale": 1.0}, ss, ProcessEngine(1), attempts=1))
    assert rows[0]["error"] == "failed 1 time(s); last: worker process died (exit code 3)"


def test_finished_trials_are_not_run_again():
    ss = specs(4)
    done = {"t01": {"key": "t01", "y": -1.0}, "t03": {"key": "t03", "y": -3.0}}
    rows = rows_by_index(run_trials(Polynomial(), {"scale": 1.0}, ss, InlineEngine(), done=done))
    assert sorted(rows) == [0, 2]


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ([{"key": "a"}, {"key": "a"}], "two trial specs have the key 'a'"),
        ([{"x": 1}], "trial spec 0 has no 'key'"),
        ([{"key": "a", "x": float("nan")}], "spec 'a'.x = nan"),
        ([{"key": "a", "x": (1, 2)}], "spec 'a'.x is a tuple"),
        ([{"key": "a", "x": {1: 2}}], "key 1 is not a string"),
    ],
)
def test_specs_that_are_not_plain_data_are_refused_before_anything_runs(bad, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        list(run_trials(Polynomial(), {"scale": 1.0}, bad, InlineEngine()))


def test_check_plain_accepts_json_data():
    check_plain({"a": [1, 2.5, "x", None, True, {"b": []}]}, "x")


def test_engine_names_are_checked():
    with pytest.raises(ConfigError, match="unknown engine 'slurm'"):
        make_engine("slurm")
    with pytest.raises(ConfigError, match="--address names a Ray cluster"):
        make_engine("local", address="127.0.0.1:6379")
    assert isinstance(make_engine("local", workers=1), InlineEngine)
    assert isinstance(make_engine("local", workers=2), ProcessEngine)


def test_store_streams_rows_drops_a_torn_line_and_refuses_other_options_on_resume(tmp_path):
    store = TrialStore(tmp_path, "bench", {"trials": 4, "seed": 0})
    assert store.open("S", "C") == {}
    store.append({"key": "a", "y": 1})
    assert (tmp_path / TRIALS_JSONL).read_text() == '{"key": "a", "y": 1}\n'  # flushed
    store.append({"key": "b", "y": 2})
    store.close()
    with open(tmp_path / TRIALS_JSONL, "a") as f:
        f.write('{"key": "c", "y"')  # the interrupt cut this line short
    again = TrialStore(tmp_path, "bench", {"trials": 4, "seed": 0}, resume=True)
    assert again.open("S", "C") == {"a": {"key": "a", "y": 1}, "b": {"key": "b", "y": 2}}
    again.append({"key": "c", "y": 3})
    again.finish([{"key": k, "y": v} for k, v in (("a", 1), ("b", 2), ("c", 3))])
    lines = (tmp_path / TRIALS_JSONL).read_text().splitlines()
    assert [json.loads(x)["key"] for x in lines] == ["a", "b", "c"]

    with pytest.raises(ConfigError, match=r"trials 4 \(now 5\); seed 0 \(now 1\)"):
        TrialStore(tmp_path, "bench", {"trials": 5, "seed": 1}, resume=True).open("S", "C")
    with pytest.raises(ConfigError, match="the trials differ"):
        TrialStore(tmp_path, "bench", {"trials": 4, "seed": 0}, resume=True).open("X", "C")
    with pytest.raises(ConfigError, match="holds a 'bench' run, not a 'train' run"):
        TrialStore(tmp_path, "train", {"trials": 4, "seed": 0}, resume=True).open("S", "C")
    assert json.loads((tmp_path / RUN_JSON).read_text())["options"] == {"trials": 4, "seed": 0}


def test_resuming_a_folder_with_no_run_says_so(tmp_path):
    with pytest.raises(TendtreeError, match="no run.json there, so no run to resume"):
        TrialStore(tmp_path, "bench", {}, resume=True).open("S", "C")


def test_a_ctrl_c_during_a_row_write_leaves_the_row_in_both_files(tmp_path, monkeypatch) -> None:
    from tendtree.experiments.trial_store import TRIALS_CSV, TRIALS_JSONL, TrialStore

    store = TrialStore(tmp_path / "run", "bench", {"trials": 2})
    store.stream_csv(["key", "v"], lambda row: {"key": row["key"], "v": row["v"]})
    store.open("specs", "context")
    write_csv = store._write_csv

    def interrupted_between_the_files(row):  # the signal lands after trials.jsonl has the row
        os.kill(os.getpid(), signal.SIGINT)
        write_csv(row)

    monkeypatch.setattr(store, "_write_csv", interrupted_between_the_files)
    with pytest.raises(KeyboardInterrupt):
        store.append({"key": "a", "v": 1})
    store.close()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    jsonl = (tmp_path / "run" / TRIALS_JSONL).read_text().splitlines()
    csv_lines = (tmp_path / "run" / TRIALS_CSV).read_text().splitlines()
    assert [json.loads(x)["key"] for x in jsonl] == ["a"]
    assert csv_lines == ["key,v", "a,1"]
