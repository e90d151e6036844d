"""``tendtree run`` and ``tendtree show --arg``: any factory with its arguments, the cell's
ground truth, and no callable run that is not a tree factory."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from tendtree.cli.main import main

FACTORIES = """
import py_trees
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.retreat import Retreat


def lift(distance_mm: float, cell_config=None) -> py_trees.behaviour.Behaviour:
    assert cell_config is not None  # tendtree run passes the cell
    tree = py_trees.composites.Sequence(name="Lift", memory=True, children=[
        Retreat(distance_m=distance_mm / 1e3, namespace="/mine")])
    return tag_namespace(tree, "/mine")


def stuck(times: int = 1) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Selector(name="Stuck", memory=True, children=[
        py_trees.behaviours.Failure(name=f"Try {i}") for i in range(times)])
"""


@pytest.fixture
def factories(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "user_trees.py").write_text(textwrap.dedent(FACTORIES))
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_run_ticks_a_users_factory_with_its_arguments_and_reports_ground_truth(
    factories: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = factories / "run.json"
    code = main(["run", "user_trees:lift", "--arg", "distance_mm=20", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data["success"] and data["reason"] == "" and data["status"] == "SUCCESS"
    assert 0.3 < data["duration_s"] < 3.0  # 20 mm at 50 mm/s plus settling
    truth = data["ground_truth"]
    assert truth["released"] and not truth["held"]
    assert not truth["stations"]["A"]["in_bore"] and truth["slot"] is None
    assert "SUCCESS" in capsys.readouterr().out


def test_run_reports_a_failure_and_exits_1(factories: Path, capsys) -> None:  # noqa: ANN001
    assert main(["run", "user_trees:stuck", "--arg", "times=2"]) == 1
    assert "FAILURE: Try 0: failure" in capsys.readouterr().out  # the first, not recovered


@pytest.mark.parametrize("command", ["run", "show"])
def test_a_callable_that_is_not_a_tree_factory_is_never_called(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "called"
    assert main([command, "os:system", "--arg", f"command=touch {marker}"]) == 2
    assert "is not a tree factory" in capsys.readouterr().err
    assert not marker.exists()


def test_show_takes_arguments_and_names_a_missing_or_bad_one(
    factories: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["show", "user_trees:stuck", "--arg", "times=3", "--format", "ascii"]) == 0
    assert capsys.readouterr().out.count("--> Try") == 3
    assert main(["show", "user_trees:lift"]) == 2
    assert "needs arguments without defaults (distance_mm)" in capsys.readouterr().err
    assert main(["show", "user_trees:stuck", "--arg", "times=many"]) == 2
    assert "--arg times='many' is not a int" in capsys.readouterr().err
    assert main(["show", "user_trees:stuck", "--arg", "speed=1"]) == 2
    assert "unknown argument(s) speed" in capsys.readouterr().err


def test_run_on_a_ur_that_does_not_answer_fails_cleanly(
    factories: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ur = factories / "ur.toml"
    ur.write_text(
        '[connection]\nhost = "192.0.2.1"\nconnect_retries = 1\nconnect_timeout_s = 1.0\n'
    )  # TEST-NET-1: nothing answers there
    assert main(["run", "user_trees:stuck", "--ur", str(ur)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tendtree run: error:") and "192.0.2.1" in err
