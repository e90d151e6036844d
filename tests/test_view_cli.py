"""``--view`` on the commands: ``tendtree run FACTORY --view`` serves a user's tree live."""

from __future__ import annotations

import socket
import textwrap
import threading
from pathlib import Path
from typing import Any

import pytest
from _view_helpers import free_port, read_frames

from tendtree.cli.main import main

pytest.importorskip("websockets.sync.client")

FACTORY = """
import py_trees
from tendtree.behaviours.namespace import tag_namespace
from tendtree.behaviours.retreat import Retreat


def lift() -> py_trees.behaviour.Behaviour:
    tree = py_trees.composites.Sequence(name="Lift", memory=True, children=[
        Retreat(distance_m=0.02, namespace="/mine")])
    return tag_namespace(tree, "/mine")
"""


def test_run_view_serves_a_users_tree_while_it_ticks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "user_view_trees.py").write_text(textwrap.dedent(FACTORY))
    monkeypatch.syspath_prepend(str(tmp_path))
    port = free_port()
    frames: list[dict[str, Any]] = []
    reader = threading.Thread(target=read_frames, args=(port, frames), daemon=True)
    reader.start()
    code = main(["run", "user_view_trees:lift", "--view", "--view-port", str(port)])
    reader.join(10)
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"web view: http://127.0.0.1:{port}/" in err
    hello = next(m for m in frames if m["type"] == "hello" and m["nodes"])
    assert [n["name"] for n in hello["nodes"]] == ["Lift", "Retreat"]
    ticks = [m for m in frames if m["type"] == "tick"]
    assert ticks and ticks[-1]["status"] == "SS"  # the final frame of a run that finished
    assert frames[-1]["type"] == "end" and frames[-1]["status"] == "SUCCESS"


def test_view_on_a_taken_port_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "user_view_trees.py").write_text(textwrap.dedent(FACTORY))
    monkeypatch.syspath_prepend(str(tmp_path))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["run", "user_view_trees:lift", "--view", "--view-port", str(port)]) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err
