"""``tendtree show``: every shipped tree renders offline; pictures mark the swap slots."""

from __future__ import annotations

import textwrap
from pathlib import Path

import py_trees
import pytest

from tendtree.cli.main import main
from tendtree.skills.errors import ConfigError
from tendtree.trees.catalogue import build_tree, shipped_trees
from tendtree.trees.show import dot_source, have_graphviz, render
from tendtree.trees.structure import tree_structure, walk

needs_dot = pytest.mark.skipif(not have_graphviz(), reason="Graphviz 'dot' is not installed")


@pytest.mark.parametrize("name", sorted(shipped_trees()))
def test_every_shipped_tree_renders_ascii(name: str) -> None:
    root = build_tree(name)
    text = render(root, "ascii")
    names = [n.name for _, _, n in walk(root)]
    assert len(names) >= 5
    for n in names:
        assert n in text
    assert "swap slot" in text  # each shipped tree has a replaceable leaf


def test_teaching_slots_and_structure() -> None:
    root = build_tree("teaching")
    nodes = tree_structure(root)
    assert nodes[0]["name"] == "Teach" and nodes[0]["kind"] == "sequence" and nodes[0]["memory"]
    slots = {n["slot"]: n["name"] for n in nodes if "slot" in n}
    assert slots == {"follow": "IBVS follow", "define_grasp": "Define grasp pose (DGP)"}
    follow = next(n for n in nodes if n["name"] == "IBVS follow")
    assert nodes[follow["parent"]]["name"] == "Follow and record"
    assert nodes[follow["parent"]]["policy"] == "SuccessOnSelected"
    # pre-order ids: parents come before their children, in child order
    assert [n["id"] for n in nodes] == list(range(len(nodes)))
    assert all(n["parent"] < n["id"] for n in nodes)


def test_dot_marks_slots() -> None:
    dot = dot_source(build_tree("teaching"), title="teaching")
    slot_lines = [ln for ln in dot.splitlines() if "swap slot" in ln]
    assert len(slot_lines) == 2 and all("dashed" in ln for ln in slot_lines)
    assert any("follow=" in ln and "IBVS follow" in ln for ln in slot_lines)
    assert dot.count("->") == len(tree_structure(build_tree("teaching"))) - 1


def test_tending_insertion_is_the_slot() -> None:
    for ins, cls in (("spiral", "InsertSpiral"), ("none", "InsertTaughtPose")):
        nodes = tree_structure(build_tree("tending", insertion=ins))
        (slot,) = [n for n in nodes if "slot" in n]
        assert slot["slot"] == "insertion" and slot["type"].endswith(cls)


@needs_dot
def test_png_and_svg(tmp_path: Path) -> None:
    root = build_tree("teaching")
    png = Path(render(root, "png", tmp_path / "t.png", title="teaching"))
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    svg = render(root, "svg", tmp_path / "t.svg")
    assert "<svg" in svg and "IBVS follow" in svg and (tmp_path / "t.svg").read_text() == svg


def test_user_factory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "my_trees.py").write_text(
        textwrap.dedent(f"""
        import py_trees
        from py_trees.behaviour import Behaviour

        def tiny() -> py_trees.behaviour.Behaviour:
            return py_trees.composites.Selector(name="Tiny", memory=False, children=[
                py_trees.behaviours.Failure(name="Try"), py_trees.behaviours.Success(name="Ok")])

        def as_tree() -> py_trees.trees.BehaviourTree:
            return py_trees.trees.BehaviourTree(tiny())

        def not_a_tree() -> Behaviour:
            return 3

        def unannotated():
            open({str(tmp_path / "called")!r}, "w").close()
            return tiny()

        def needs_args(skill, station="a") -> Behaviour:
            return tiny()
    """)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "[o] Tiny" in render(build_tree("my_trees:tiny"), "ascii")
    assert "[o] Tiny" in render(build_tree("my_trees:as_tree"), "ascii")
    with pytest.raises(ConfigError, match="returned int, not a py_trees behaviour"):
        build_tree("my_trees:not_a_tree")
    with pytest.raises(ConfigError, match="has no callable 'nope'"):
        build_tree("my_trees:nope")
    with pytest.raises(ConfigError, match="cannot import 'no_such_module_xyz'"):
        build_tree("no_such_module_xyz:f")
    with pytest.raises(ConfigError, match="needs arguments without defaults \\(skill\\)"):
        build_tree("my_trees:needs_args")
    # a callable that does not declare a behaviour is refused without being called
    with pytest.raises(ConfigError, match="'unannotated' is not a tree factory.*not called"):
        build_tree("my_trees:unannotated")
    assert not (tmp_path / "called").exists()


def test_show_never_calls_a_function_that_is_not_a_tree_factory(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import os

    calls: list[object] = []
    monkeypatch.setattr(os, "system", lambda *a: calls.append(a) or 0)
    assert main(["show", "os:system"]) == 2
    assert "'system' is not a tree factory" in capsys.readouterr().err
    assert main(["show", "shutil:rmtree"]) == 2
    assert "'rmtree' is not a tree factory" in capsys.readouterr().err
    assert calls == []


def test_errors() -> None:
    with pytest.raises(ConfigError, match="unknown tree 'nope'; known: .*teaching"):
        build_tree("nope")
    with pytest.raises(ConfigError, match="--insertion must be one of"):
        build_tree("teaching", insertion="magic")
    with pytest.raises(ConfigError, match="--format must be one of"):
        render(build_tree("teaching"), "jpeg")
    if have_graphviz():
        with pytest.raises(ConfigError, match="png needs --out"):
            render(build_tree("teaching"), "png")


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "teaching", "--format", "ascii"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("{-} Teach") and "swap slot  follow=" in out
    assert main(["show", "--list"]) == 0
    assert "teaching" in capsys.readouterr().out.split()
    assert main(["show", "nope"]) == 2
    assert "unknown tree 'nope'" in capsys.readouterr().err
    assert main(["show", "teaching", "--format", "dot", "--out", str(tmp_path / "t.dot")]) == 0
    assert (tmp_path / "t.dot").read_text().startswith("digraph tree {")


def test_rendering_needs_no_robot() -> None:
    """Trees are built offline: nothing is set up, every node is INVALID."""
    root = build_tree("teaching")
    assert all(n.status is py_trees.common.Status.INVALID for _, _, n in walk(root))
