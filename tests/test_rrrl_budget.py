"""The RRRL leaf's execution budget (``RRRLConfig.max_decisions``) on drawn cells, tree level in
MuJoCo: searches the breakers keep moving seat after the training length k_max = 50; the push
tabu (``RRRLConfig.push_reliefs``) ends a push the budget does not."""

from __future__ import annotations

from typing import Any

import pytest

from tendtree.behaviours.rrrl_insert import MAX_DECISIONS, leaf_search_config
from tendtree.experiments.bench import trial_cell
from tendtree.experiments.tend_sim import TrialResult, tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.population import draw_cells
from tendtree.skills.rrrl.shipped import load_default_policy


def _trial(population: int, cell_index: int, trial: int, **overrides: Any) -> TrialResult:
    """Trial ``trial`` of drawn cell ``cell_index`` (bench seed 0, uncertainty group), as
    ``tendtree bench --population-seed population`` runs it, with the leaf's settings changed."""
    cell = draw_cells(cell_index + 1, population)[cell_index]
    rrrl = leaf_search_config(bore_depth_m=cell.hole.depth_mm * 1e-3, **overrides)
    rrrl = rrrl.with_policy_of(load_default_policy().checkpoint)
    tc = trial_cell(cell, "uncertainty", 0, cell_index * 5 + trial)
    namespace = f"/budget{population}_{cell_index}_{trial}_{len(overrides)}"
    return tend_in_sim(
        oracle_skill(SimCell(cell)), tc, "rrrl", namespace=namespace, leaf={"rrrl": rrrl}
    )


@pytest.mark.slow
def test_the_leafs_budget_seats_a_search_the_training_length_does_not():
    cut = _trial(24680, 97, 4, max_decisions=50)
    assert not cut.success and "no insertion after 50 decisions" in cut.reason
    seated = _trial(24680, 97, 4)
    assert seated.success and seated.insert_time_s > 5.0  # more than 50 decisions of 0.1 s
    assert seated.max_holder_force_n < 15.0
    assert MAX_DECISIONS > 50


@pytest.mark.slow
def test_a_long_search_seats_within_the_leafs_budget():
    # part 15.1 mm, friction 0.88: the part creeps on the holder's top under stall relief for
    # ~120 decisions, then drops in (at decision ~170)
    cut = _trial(24680, 6, 4, max_decisions=150)
    assert not cut.success and "no insertion after 150 decisions" in cut.reason
    seated = _trial(24680, 6, 4)
    assert seated.success and seated.insert_time_s > 15.0
    assert seated.max_holder_force_n < 15.0


def test_the_budget_is_never_shorter_than_the_policys_k_max():
    from dataclasses import replace

    from tendtree.skills.errors import ConfigError

    cfg = leaf_search_config()
    assert cfg.decision_budget == MAX_DECISIONS > cfg.k_max
    long_policy = replace(cfg, k_max=MAX_DECISIONS + 100)  # a policy trained on longer searches
    assert long_policy.decision_budget == MAX_DECISIONS + 100
    assert replace(cfg, max_decisions=0).decision_budget == cfg.k_max
    replace(cfg, max_decisions=30).check_training_length("training")  # 30 < k_max: k_max
    with pytest.raises(ConfigError, match="max_decisions"):
        cfg.check_training_length("training")


def test_a_learning_session_refuses_an_execution_budget(tmp_path):
    from tendtree.skills.errors import ConfigError
    from tendtree.skills.rrrl.session import LearningSession

    with pytest.raises(ConfigError, match="max_decisions = 200 is an execution setting"):
        LearningSession(leaf_search_config(), None, tmp_path / "p.pt")  # type: ignore[arg-type]


@pytest.mark.slow
def test_the_push_tabu_ends_a_push_the_budget_does_not():
    # population 31415 cell 29 t0 (part 19.6 mm): ~280 decisions of one action under stall
    # relief without the push tabu; the leaf (push tabu off) stops at its budget
    pushed = _trial(31415, 29, 0, push_reliefs=0)
    assert not pushed.success and "no insertion after" in pushed.reason
    broken = _trial(31415, 29, 0, push_reliefs=4)
    assert broken.success and broken.insert_time_s < 10.0
    assert broken.max_holder_force_n < 15.0
