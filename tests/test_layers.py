"""The layers import only downwards (docs/architecture.md): every import of every module, also
the ones inside functions, is read with ``ast`` and checked against the allowed edges."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Each layer and the tendtree layers it may import (itself included).
ALLOWED = {
    "skills": {"skills"},
    "behaviours": {"skills", "behaviours"},
    "trees": {"skills", "behaviours", "trees"},
    "sim": {"skills", "sim"},
    "experiments": {"skills", "behaviours", "trees", "sim", "experiments"},
    "episodes": {"skills", "behaviours", "trees", "sim", "experiments", "episodes"},
    "view": {"skills", "behaviours", "trees", "sim", "experiments", "episodes", "view"},
    "testing": {"skills", "behaviours", "trees", "sim", "experiments", "testing"},
    "cli": {"skills", "behaviours", "trees", "sim", "experiments", "episodes", "view", "cli"},
}
#: Third-party packages a layer must not import: skills has no behaviour trees, the leaves
#: and the tree library know no simulator and no UR client (the backend in skills.ur does).
FORBIDDEN = {
    "skills": {"py_trees", "mujoco"},
    "behaviours": {"mujoco", "rtde_control", "rtde_receive", "rtde_io"},
    "trees": {"mujoco", "rtde_control", "rtde_receive", "rtde_io"},
}
#: Explicit exceptions, each with its reason: (module, imported layer or package).
EXCEPTIONS: dict[tuple[str, str], str] = {}


def modules(layer: str) -> list[Path]:
    return sorted((ROOT / layer).rglob("*.py"))


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement in the file, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            out.append((node.lineno, node.module or ""))
            if node.module == "tendtree":  # from tendtree import trees
                out += [(node.lineno, f"tendtree.{a.name}") for a in node.names]
    return out


def violations(layer: str) -> list[str]:
    bad = []
    for path in modules(layer):
        rel = path.relative_to(ROOT).as_posix()
        for line, name in imports(path):
            parts = name.split(".")
            if parts[0] == "tendtree" and len(parts) > 1:
                target, ok = parts[1], parts[1] in ALLOWED[layer]
            else:
                target, ok = parts[0], parts[0] not in FORBIDDEN.get(layer, set())
            if not ok and (rel, target) not in EXCEPTIONS:
                bad.append(f"{rel}:{line} imports {name}")
    return bad


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layer_imports_only_what_it_may(layer: str) -> None:
    assert modules(layer), f"no modules found in {layer}/"
    assert violations(layer) == []


def test_the_checker_sees_imports_inside_functions(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text(
        "import numpy\n\ndef g():\n    from tendtree.sim.cell import SimCell\n    import mujoco\n"
    )
    assert [n for _, n in imports(f)] == ["numpy", "tendtree.sim.cell", "mujoco"]


def test_every_layer_is_a_mapped_package() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    for layer in ALLOWED:
        assert f'"tendtree.{layer}" = "{layer}"' in text
