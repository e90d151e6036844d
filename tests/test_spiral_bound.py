"""The force-bounded spiral (tendtree.skills.spiral_bound, the ``gentle-spiral`` leaf): its
commands alone, its registration and chain, and a search it rescues in MuJoCo within the bound."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.behaviours.insert_spiral import InsertGentleSpiral, InsertSpiral
from tendtree.behaviours.insertion_leaves import (
    default_insertions,
    insertion_chain,
    insertion_names,
    make_insertion_leaf,
)
from tendtree.experiments.bench import trial_cell
from tendtree.experiments.tend_sim import tend_in_sim
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.oracle import oracle_skill
from tendtree.sim.population import draw_cells
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.spiral import SpiralConfig
from tendtree.skills.spiral_bound import ForceBoundedSpiral, SpiralForceBound


@pytest.fixture(scope="module")
def oracle():
    return oracle_skill(SimCell(CellConfig()))


def test_the_lateral_force_pulls_toward_the_set_point_saturated_and_the_press_is_kept():
    bound = SpiralForceBound(lateral_force_n=7.0, lateral_gain_n_m=8000.0, press_force_n=5.0)
    search = ForceBoundedSpiral(SpiralConfig(), bound, t_start=10.0, depth_m=0.001)
    t = 13.0
    target = np.asarray(search.spiral.offset(t))
    near = search.step(t, target - np.array([0.0005, 0.0]), 0.001)  # 0.5 mm behind: 4 N
    np.testing.assert_allclose(near[:2], [4.0, 0.0], atol=1e-9)
    assert near[2] == 5.0 and not np.any(near[3:])
    far = search.step(t, target - np.array([0.0, 0.004]), 0.001)  # 4 mm behind: saturated
    np.testing.assert_allclose(far[:2], [0.0, 7.0], atol=1e-9)
    assert not search.dropped


def test_a_drop_below_the_searched_depth_stops_the_lateral_force_and_seats():
    bound = SpiralForceBound(drop_m=0.001, settle_time_s=0.5, seat_force_n=10.0)
    search = ForceBoundedSpiral(SpiralConfig(), bound, t_start=0.0, depth_m=0.0)
    # the cup's spring compresses after contact: the searched-at depth is the deepest then
    search.step(0.2, np.zeros(2), 0.0015)
    assert search.search_depth_m == pytest.approx(0.0015)
    search.step(1.0, np.zeros(2), 0.0024)  # 0.9 mm deeper: still on the top
    assert not search.dropped
    w = search.step(1.1, np.array([0.003, 0.0]), 0.0026)  # 1.1 mm deeper: in the mouth
    assert search.dropped
    np.testing.assert_allclose(w, [0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    # once in, it stays so: no lateral force even far from the set point
    np.testing.assert_allclose(search.step(2.0, np.array([-0.004, 0.0]), 0.002), w)


@pytest.mark.parametrize(
    ("t", "xy", "depth"),
    [
        (float("nan"), (0.0, 0.0), 0.0),
        (1.0, (float("nan"), 0.0), 0.0),
        (1.0, (0.0, 0.0), float("inf")),
    ],
)
def test_a_non_finite_reading_is_refused_not_commanded(t, xy, depth):
    search = ForceBoundedSpiral(SpiralConfig(), SpiralForceBound(), t_start=0.0, depth_m=0.0)
    with pytest.raises(SensorError, match="non-finite"):
        search.step(t, np.array(xy), depth)


def test_bad_bounds_and_times_are_refused():
    with pytest.raises(ConfigError, match="lateral_force_n"):
        SpiralForceBound(lateral_force_n=-1.0)
    with pytest.raises(ConfigError, match="press_force_n"):
        SpiralForceBound(press_force_n=50.0)
    with pytest.raises(ConfigError, match="finite"):
        ForceBoundedSpiral(SpiralConfig(), SpiralForceBound(), t_start=float("nan"), depth_m=0.0)


def test_gentle_spiral_is_a_registered_leaf_and_a_chains_fallback():
    assert "gentle-spiral" in insertion_names()
    # a bench or the demo runs the paper's rows unless told otherwise
    assert default_insertions() == ("none", "spiral", "rrrl")
    assert insertion_chain("rrrl+gentle-spiral") == ("rrrl", "gentle-spiral")
    leaf = make_insertion_leaf("gentle-spiral", namespace="/gentle_leaf")
    assert isinstance(leaf, InsertGentleSpiral) and leaf.leaf_name == "gentle-spiral"
    assert (
        leaf.bound == SpiralForceBound() and leaf.press_force_n == SpiralForceBound().press_force_n
    )
    firm = SpiralForceBound(press_force_n=8.0)
    assert make_insertion_leaf("gentle-spiral", namespace="/g2", bound=firm).press_force_n == 8.0
    plain = make_insertion_leaf("spiral", namespace="/plain_leaf")
    assert isinstance(plain, InsertSpiral) and plain.bound is None and plain.leaf_name == "spiral"


def test_the_chains_fallback_is_the_bounded_spiral(oracle) -> None:
    """The press at the taught pose fails (holder 2 mm off); the tree backs off and the
    force-bounded spiral seats the part in MuJoCo."""
    cell = CellConfig(base_error=BaseErrorConfig(offset_mm=(0.0, 2.0)))
    seen: dict[str, dict] = {}

    def record(tree, _robot) -> None:
        for node in tree.root.iterate():
            if isinstance(node, InsertGentleSpiral) and node.bounded is not None:
                seen["bounded"] = {"dropped": node.bounded.dropped, "bound": node.bound}

    res = tend_in_sim(
        oracle, cell, "none+gentle-spiral", namespace="/gentle_chain", post_tick=[record]
    )
    assert res.success and res.tree_success, res.reason
    assert seen["bounded"]["bound"] == SpiralForceBound() and seen["bounded"]["dropped"]
    assert res.max_holder_force_n < 15.0


def test_the_bound_holds_where_the_plain_spiral_drags_the_part() -> None:
    """Drawn cell 43 of population 8181 (part 12.4 mm, friction 0.75, 0.79 mm clearance), its
    trial 1 of the population bench, where the plain spiral peaked at 34 N (the part dragged
    against the bore's wall after it dropped in): the bounded spiral seats it below 12 N."""
    cell = draw_cells(44, 8181)[43]
    trial = trial_cell(cell, "uncertainty", 0, 43 * 5 + 1)
    res = tend_in_sim(oracle_skill(SimCell(cell)), trial, "gentle-spiral", namespace="/gentle_43")
    assert res.success, res.reason
    assert res.max_holder_force_n < 12.0
