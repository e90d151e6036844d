"""The teaching tree end to end in the simulated cell (camera noise and tremor on)."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest

from tendtree.behaviours.ibvs_follow import IbvsFollow
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.sim.config import CameraConfig, CellConfig, CupConfig, HolderConfig, PartConfig
from tendtree.skills import taught_skill
from tendtree.trees.teaching import MarkerSpec, teaching_tree


def small(**kw) -> CellConfig:
    return CellConfig(camera=CameraConfig(width=320, height=240), **kw)


def check_quality(m: dict) -> None:
    assert m["dfp_error_mm"] <= 1.0 and m["dfp_error_deg"] <= 0.5
    assert (
        m["max_contact_force_n"] < 1.0
    )  # the robot touches nothing; the holder feels the part set down
    assert m["max_robot_contact_force_n"] < 1e-6
    assert m["collision_free"] and m["within_limits"]
    assert m["ibvs_final_error_px"] < 1.0


def test_tree_structure_and_swappable_follower():
    root = teaching_tree(MarkerSpec(7, 0.012))
    names = [c.name for c in root.children]
    assert names[0].startswith("Define grasp") and names[-1] == "Save taught skill"
    assert "Follow and record" in names and root.memory is True
    mine = IbvsFollow(marker_id=7, marker_side_m=0.012, name="My follower")
    swapped = teaching_tree(MarkerSpec(7, 0.012), follow=mine)
    par = next(c for c in swapped.children if c.name == "Follow and record")
    assert par.children[0] is mine
    assert "Follow and record" in py_trees.display.ascii_tree(root)


def test_teach_default_cell_end_to_end(tmp_path):
    res = teach_in_sim(small(), out_dir=tmp_path / "skill")
    assert res.success, res.run.reason
    m = res.metrics
    check_quality(m)
    assert 10.0 < m["teach_time_s"] < 40.0  # paper: 23–30 s with people
    assert m["samples"] > 5000  # 500 Hz recording
    skill, rf1, rf2 = taught_skill.load(tmp_path / "skill")
    np.testing.assert_allclose(skill.base_T_dfp, res.skill.base_T_dfp)
    assert rf1.shape == (240, 320, 3) and rf2.shape == (240, 320, 3)


def test_teach_other_cell():
    # a wider part, its holder elsewhere and turned by 25° (the robot must rotate to follow)
    cfg = small(
        part=PartConfig(diameter_mm=30.0, marker_mm=18.0),
        holder=HolderConfig(position_m=(0.40, 0.32, 0.0), yaw_deg=25.0),
    )
    res = teach_in_sim(cfg)
    assert res.success, res.run.reason
    check_quality(res.metrics)


@pytest.mark.slow
def test_teach_small_part_full_resolution():
    # a 10 mm marker is ~26 px wide at 320×240: its corners limit the angle to ~1°; at 640×480
    # the default accuracy holds
    cfg = CellConfig(
        part=PartConfig(diameter_mm=16.0, marker_mm=10.0),
        holder=HolderConfig(position_m=(0.40, 0.32, 0.0), yaw_deg=25.0),
        cup=CupConfig(diameter_mm=14.0),
    )
    res = teach_in_sim(cfg)
    assert res.success, res.run.reason
    check_quality(res.metrics)


def test_occluded_marker_fails_with_reason_and_robot_holds_still():
    cfg = small()
    res = teach_in_sim(cfg, occlude=(4.0, 2.0))  # hidden 2 s, far beyond the 0.5 s grace period
    assert not res.success
    assert "IBVS follow" in res.run.reason and "features lost" in res.run.reason
    # the failure came within grace + one camera frame after the marker vanished
    assert "not seen for 0.5" in res.run.reason or "not seen for 0.6" in res.run.reason


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_dfp_accuracy_over_seeds(seed):
    res = teach_in_sim(small(seed=seed))
    assert res.success, res.run.reason
    check_quality(res.metrics)
