"""Shared fixtures: headless rendering, a clean py_trees blackboard for every test."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _clean_blackboard():
    """py_trees' blackboard is a process-wide singleton: clear it around every test."""
    try:
        import py_trees
    except ImportError:  # pragma: no cover
        yield
        return
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture
def small_cell_config():
    """The default cell at reduced camera resolution (fast rendering in tests)."""
    from tendtree.sim.config import CameraConfig, CellConfig

    return CellConfig(camera=CameraConfig(width=320, height=240))


@pytest.fixture(autouse=True)
def _restore_action_set_registry():
    """Tests may register custom RRRL action sets: give every test the built-in registry."""
    from tendtree.skills.rrrl import actions

    saved = dict(actions._REGISTRY)
    yield
    actions._REGISTRY.clear()
    actions._REGISTRY.update(saved)
