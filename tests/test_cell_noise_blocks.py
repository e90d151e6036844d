"""The holder sensor's noise drawn in blocks gives the per-period draws bit for bit: the same
filtered holder wrench every period, and the same random stream for whoever reads the cell's
generator between periods (the demonstrator) or replaces it (the insertion env)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from tendtree.sim import cell as cell_module
from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig, FTConfig


def _run(block: int, periods: int, reads: tuple[int, ...], monkeypatch) -> tuple[str, list]:
    """Step a cell ``periods`` periods with ``block`` rows drawn at once; at the periods in
    ``reads`` draw one number from ``cell.rng``. Returns the sha1 of every period's filtered
    holder wrench and qpos, and the numbers drawn (the last one after the run)."""
    monkeypatch.setattr(cell_module, "HOLDER_NOISE_BLOCK", block)
    cell = SimCell(CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.2)))
    h = hashlib.sha1()
    drawn = []
    for i in range(periods):
        if i in reads:
            drawn.append(cell.rng.standard_normal())
        cell.step()
        h.update(np.array(cell._holder_filtered).tobytes())
        h.update(cell.data.qpos.tobytes())
    drawn.append(cell.rng.standard_normal())
    return h.hexdigest(), drawn


@pytest.mark.parametrize("reads", [(), (7, 300, 301, 555), (0, 512, 1023)])
def test_holder_noise_in_blocks_equals_one_draw_per_period(reads, monkeypatch):
    # a block of one row is one draw of six values per period (the former code path)
    per_period = _run(1, 1100, reads, monkeypatch)
    blocks = _run(512, 1100, reads, monkeypatch)
    assert blocks == per_period
    assert len(set(per_period[1])) == len(per_period[1])  # real draws, not a constant


def test_a_stream_read_mid_block_would_differ_without_the_rewind(monkeypatch):
    """The check above can fail: a generator read while rows are drawn ahead, without going
    back, gives another number."""
    monkeypatch.setattr(cell_module, "HOLDER_NOISE_BLOCK", 512)
    cell = SimCell(CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.2)))
    for _ in range(10):
        cell.step()
    ahead = cell._rng.bit_generator.state
    rewound = cell.rng.bit_generator.state
    assert ahead != rewound


def test_a_replaced_generator_starts_a_fresh_stream(monkeypatch):
    """The env gives every episode a new generator: the rows drawn ahead from the old one are
    dropped, and the next period draws its six values from the new one."""
    monkeypatch.setattr(cell_module, "HOLDER_NOISE_BLOCK", 512)
    cell = SimCell(CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.2)))
    for _ in range(20):
        cell.step()  # a block drawn from the old generator, partly used
    cell.rng = np.random.default_rng(99)
    cell.step()
    expected = np.random.default_rng(99)
    expected.standard_normal(6)
    assert cell.rng.bit_generator.state == expected.bit_generator.state


def _wrench_hash(cell: SimCell, periods: int) -> str:
    h = hashlib.sha1()
    for _ in range(periods):
        cell.step()
        h.update(np.array(cell._holder_filtered).tobytes())
    return h.hexdigest()


def test_blocks_equal_the_per_period_code_path_and_the_noise_reaches_the_wrench():
    cfg = CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.2))
    per_period = SimCell(cfg)
    per_period._holder_blocks = False  # the one-draw-a-period branch
    reference = _wrench_hash(per_period, 1100)
    assert _wrench_hash(SimCell(cfg), 1100) == reference
    quiet = CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.0))
    assert _wrench_hash(SimCell(quiet), 1100) != reference


def test_a_snapshot_restored_mid_block_continues_the_same_stream():
    from tendtree.sim.insertion_env import _SimState
    from tendtree.sim.sim_robot import SimRobot

    cell = SimCell(CellConfig(seed=5, ft=FTConfig(holder_noise_n=0.2)))
    robot = SimRobot(cell)
    for _ in range(100):
        cell.step()  # a block drawn, 100 of its rows used
    snap = _SimState(robot)
    first = _wrench_hash(cell, 600)  # past the block's end: a second block drawn
    snap.restore(robot)
    assert _wrench_hash(cell, 600) == first
