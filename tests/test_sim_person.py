"""The simulated demonstrator hears the robot's feedback and reacts after its reaction time."""

from __future__ import annotations

import pytest

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CameraConfig, CellConfig, DemonstratorConfig
from tendtree.sim.operator import SimOperator
from tendtree.skills import operator as op


def person(**kw: object) -> tuple[SimCell, SimOperator]:
    cfg = CellConfig(
        camera=CameraConfig(width=160, height=120),
        demonstrator=DemonstratorConfig(speed_m_s=0.2, **kw),  # type: ignore[arg-type]
    )
    cell = SimCell(cfg)
    who = SimOperator(cell)
    who.request(op.DEMONSTRATE)
    return cell, who


def run(cell: SimCell, who: SimOperator, seconds: float) -> None:
    for _ in range(int(round(seconds / cell.dt))):
        cell.step()
        who.step()


def test_the_person_slows_down_stops_and_comes_back_after_their_reaction_time():
    cell, who = person(reaction_s=0.3, slow_down_factor=0.6, min_pace=0.5)
    demo = cell.demonstrator
    assert demo is not None
    run(cell, who, 0.2)
    who.notify(op.SLOW_DOWN)
    run(cell, who, 0.29)
    assert demo.pace_target == 1.0  # not yet: 0.3 s to react
    run(cell, who, 0.02)
    assert demo.pace_target == pytest.approx(0.6)
    who.notify(op.SLOW_DOWN)
    run(cell, who, 0.31)
    assert demo.pace_target == pytest.approx(0.5)  # never below min_pace
    who.notify(op.LOST_PART)
    run(cell, who, 0.31 + 2.0)  # stopped: the pace has eased to zero
    assert demo.pace_target == 0.0 and demo.pace < 1e-3
    tau = demo.tau(cell.time)
    run(cell, who, 1.0)
    assert demo.tau(cell.time) - tau < 1e-3  # the hand stands still
    who.notify(op.RESUMED)
    run(cell, who, 0.31 + 2.0)
    assert demo.pace_target == pytest.approx(0.5) and demo.pace == pytest.approx(0.5, abs=1e-3)
    assert [m for _, m in who.notes] == [op.SLOW_DOWN, op.SLOW_DOWN, op.LOST_PART, op.RESUMED]


def test_a_person_who_does_not_stop_when_told_the_part_is_lost():
    cell, who = person(stops_when_lost=False)
    who.notify(op.LOST_PART)
    run(cell, who, 1.0)
    assert cell.demonstrator is not None and cell.demonstrator.pace_target == 1.0
    with pytest.raises(ValueError, match="unknown feedback"):
        who.notify("hurry up")
