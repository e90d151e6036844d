"""The user test of docs/compose-a-task.md runs as written, with the tendtree.testing plugin
loaded through its pytest11 entry point (a fresh pytest process, as a user's would be)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"


def marked_block(doc: Path, marker: str) -> str:
    """The ```python block right after ``<!-- test: marker -->`` in ``doc``."""
    m = re.search(rf"<!-- test: {marker} -->\s*```python\n(.*?)```", doc.read_text(), re.S)
    assert m, f"{doc.name} has no python block marked {marker!r}"
    return m.group(1)


def test_the_user_test_in_compose_a_task_passes_as_written(tmp_path: Path) -> None:
    code = marked_block(DOCS / "compose-a-task.md", "user-test")
    assert len(code.strip().splitlines()) <= 12  # a user's test is about ten lines
    (tmp_path / "test_user.py").write_text(code)
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_user.py"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed" in proc.stdout


def test_the_wiggle_leaf_of_write_a_leaf_registers_and_keeps_the_contract() -> None:
    from tendtree.behaviours import insertion_leaves, keys
    from tendtree.behaviours.insertion import InsertionLeaf
    from tendtree.behaviours.wiring import key_uses

    code = marked_block(DOCS / "write-a-leaf.md", "wiggle")
    saved = dict(insertion_leaves._REGISTRY)
    try:
        scope: dict[str, object] = {}
        exec(compile(code, "write-a-leaf.md", "exec"), scope)  # noqa: S102 - the doc's code
        leaf = insertion_leaves.make_insertion_leaf("wiggle", namespace="/w")
        assert isinstance(leaf, InsertionLeaf) and leaf.leaf_name == "wiggle"
        uses = {u.key: u for u in key_uses(leaf)}
        assert uses[f"/w/{keys.PRE_INSERT}"].readers == ("Insert with a wiggle",)
        assert uses[f"/w/{keys.INSERTION}"].writers == ("Insert with a wiggle",)
    finally:
        insertion_leaves._REGISTRY.clear()
        insertion_leaves._REGISTRY.update(saved)
