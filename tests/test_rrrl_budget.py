"""The RRRL leaf's execution budget (``RRRLConfig.max_decisions``) in the simulated cell: a
search the breakers keep moving seats after the training length k_max = 50."""

from __future__ import annotations

import pytest

from tendtree.behaviours.rrrl_insert import MAX_DECISIONS, leaf_search_config
from tendtree.experiments.bench import trial_cell
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.population import draw_cells
from tendtree.skills.rrrl.shipped import load_default_policy


def _trial(max_decisions: int):
    """Trial 4 of drawn cell 97 of population 24680 (bench seed 0, uncertainty group)."""
    cell = draw_cells(98, 24680)[97]
    rrrl = leaf_search_config(
        max_decisions=max_decisions, bore_depth_m=cell.hole.depth_mm * 1e-3
    ).with_policy_of(load_default_policy().checkpoint)
    tc = trial_cell(cell, "uncertainty", 0, 97 * 5 + 4)
    return tend_in_sim(
        oracle_skill(SimCell(cell)),
        tc,
        "rrrl",
        namespace=f"/budget{max_decisions}",
        leaf={"rrrl": rrrl},
    )


@pytest.mark.slow
def test_the_leafs_budget_seats_a_search_the_training_length_does_not():
    cut = _trial(50)
    assert not cut.success and "no insertion after 50 decisions" in cut.reason
    seated = _trial(MAX_DECISIONS)
    assert seated.success and seated.insert_time_s > 5.0  # more than 50 decisions of 0.1 s
    assert seated.max_holder_force_n < 15.0
