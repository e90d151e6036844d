"""Shared fixtures: headless rendering, a clean py_trees blackboard for every test, Ctrl-C
handled even when the runner started pytest with SIGINT ignored."""

from __future__ import annotations

import os
import signal

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


def pytest_configure(config: pytest.Config) -> None:
    """A runner that starts pytest in the background (``cmd &`` in a non-interactive shell)
    hands it SIGINT ignored, and every child inherits that: the Ctrl-C tests (a held signal
    during a row's write, an interrupted bench) need Python's own handler, in the children too
    (a handled signal is reset to the default on exec, an ignored one stays ignored)."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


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
