"""The pytest plugin of :mod:`tendtree.testing` (entry point ``pytest11``): fixtures for
testing trees in the simulated cell."""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.oracle import oracle_skill as _oracle_skill
from tendtree.skills.taught_skill import TaughtSkill

#: Oracle skills by cell configuration (teaching one costs a demonstration run).
_SKILLS: dict[str, TaughtSkill] = {}


@pytest.fixture
def cell_config() -> CellConfig:
    """The cell of ``sim_cell`` and ``oracle_skill``: the default; override this fixture for
    another (a conftest or a test module defining ``cell_config``)."""
    return CellConfig()


@pytest.fixture
def sim_cell(cell_config: CellConfig) -> SimCell:
    """A fresh simulated cell of ``cell_config``."""
    return SimCell(cell_config)


@pytest.fixture
def oracle_skill(cell_config: CellConfig) -> TaughtSkill:
    """The ideal taught skill of the first station of ``cell_config`` with every holder where
    the robot believes it (:func:`tendtree.sim.oracle.oracle_skill`), cached per config."""
    perfect = cell_config.replace(
        base_error=type(cell_config.base_error)(),
        station=tuple(s.replace(offset_mm=(0.0, 0.0)) for s in cell_config.station),
    )
    key = perfect.to_toml(docs=False)
    if key not in _SKILLS:
        _SKILLS[key] = _oracle_skill(SimCell(perfect))
    return _SKILLS[key]


@pytest.fixture
def clean_blackboard() -> Iterator[None]:
    """py_trees' process-wide blackboard, cleared before and after the test."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()
