"""The teaching tree end to end in the simulated cell (camera noise and tremor on)."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest

from tendtree.behaviours import keys
from tendtree.behaviours.ibvs_follow import IbvsFollow, IbvsFollowConfig
from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.sim.config import (
    CameraConfig,
    CellConfig,
    CupConfig,
    DemonstratorConfig,
    HolderConfig,
    PartConfig,
)
from tendtree.skills import operator as op
from tendtree.skills import taught_skill
from tendtree.trees.teaching import MarkerSpec, TeachingConfig, teaching_tree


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


def check_tracking_quality(m: dict) -> None:
    # the bounds for a person's speeds
    assert m["dfp_error_mm"] <= 0.5 and m["dfp_error_deg"] <= 0.3
    assert m["max_contact_force_n"] < 1.0 and m["max_robot_contact_force_n"] < 1e-6
    assert m["collision_free"] and m["within_limits"]


def fast(speed: float, seed: int = 5) -> CellConfig:
    return small(seed=seed, demonstrator=DemonstratorConfig(speed_m_s=speed))


def law(name: str) -> TeachingConfig:
    return TeachingConfig(follow=IbvsFollowConfig(law=name))


def test_tracking_law_keeps_up_with_a_person_at_025_m_s():
    res = teach_in_sim(fast(0.25), config=law("feedforward"))
    assert res.success, res.run.reason
    check_tracking_quality(res.metrics)
    assert res.metrics["ibvs_max_error_px"] < 15.0  # the marker stays near its RF1 place
    assert 5.0 < res.metrics["teach_time_s"] < 15.0
    assert events(res) == []  # nothing to tell: no lag, no loss, no push


def test_proportional_law_loses_the_part_at_020_m_s():
    # the failure: v/λ of lag carries the marker out of the image
    res = teach_in_sim(fast(0.20), config=law("proportional"))
    assert not res.success
    assert "features lost" in res.run.reason
    assert res.metrics["ibvs_max_error_px"] > 50.0
    assert events(res)[0] == op.SLOW_DOWN  # the person was told before it was lost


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


def events(res) -> list[str]:
    return [m for _, m in res.run.blackboard.get(keys.IBVS_EVENTS) or []]


@pytest.mark.parametrize(
    ("speed", "seed"),
    [(0.20, 5), (0.25, 0)],  # at 0.25 m/s seed 0 lost the part when coasting in camera axes
)
def test_a_hand_in_the_view_for_1_5_s_the_robot_waits_and_resumes(speed, seed):
    res = teach_in_sim(fast(speed, seed), occlude=(3.0, 1.5))  # mid-demonstration
    assert res.success, res.run.reason
    check_tracking_quality(res.metrics)
    said = events(res)
    assert said[:2] == [op.LOST_PART, op.RESUMED] and set(said[2:]) <= {op.SLOW_DOWN}
    t_lost, t_back = (t for t, _ in res.run.blackboard.get(keys.IBVS_EVENTS)[:2])
    assert 1.2 < t_back - t_lost < 1.4  # told 0.2 s into the occlusion, back when it ended


def test_a_hand_in_the_view_for_10_s_fails_with_its_reason_and_touches_nothing():
    cams: list[tuple[float, np.ndarray]] = []  # the camera while the follower runs
    res = teach_in_sim(
        fast(0.20),
        occlude=(3.0, 10.0),
        post_tick=[lambda _t, r: cams.append((r.time, r.tcp_pose() @ r.tcp_T_cam()))],
    )
    assert not res.success
    assert "IBVS follow: features lost" in res.run.reason
    assert "waited 3 s" in res.run.reason and "not seen for 3.0" in res.run.reason
    assert events(res) == [op.LOST_PART]
    assert res.metrics["max_contact_force_n"] <= 5.0  # the person stopped when told
    # after the prediction the camera backed away along its optical axis, then held
    cfg = IbvsFollowConfig()
    t_told = res.run.blackboard.get(keys.IBVS_EVENTS)[0][0]
    t_search = t_told - cfg.lost_notice_s + cfg.predict_s
    start = next(T for t, T in cams if t >= t_search + 0.05)  # decelerated from the coast
    end = cams[-1][1]
    back = -start[:3, 2] @ (end[:3, 3] - start[:3, 3])
    assert 0.8 * cfg.search_backoff_m < back < 1.2 * cfg.search_backoff_m
    assert np.linalg.norm(end[:3, 3] - cams[-100][1][:3, 3]) < 1e-4  # at rest at the end


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_dfp_accuracy_over_seeds(seed):
    res = teach_in_sim(small(seed=seed))
    assert res.success, res.run.reason
    check_quality(res.metrics)


def pushed_into_the_cup(yield_on_contact: bool, lead_s: float | None = None):
    # a person who does not stop when told: with the marker hidden from the lift on, the robot
    # soon holds and the hand carries the part up into the cup
    cfg = small(seed=5, demonstrator=DemonstratorConfig(speed_m_s=0.20, stops_when_lost=False))
    follow = IbvsFollowConfig(yield_on_contact=yield_on_contact)
    if lead_s is not None:
        follow = follow.replace(yield_lead_s=lead_s)
    return teach_in_sim(cfg, occlude=(0.3, 10.0), config=TeachingConfig(follow=follow))


def test_the_arm_gives_way_when_the_hand_pushes_the_part_into_the_cup():
    res = pushed_into_the_cup(True)
    assert not res.success and "features lost" in res.run.reason
    assert events(res) == [op.LOST_PART, op.YIELDING]  # the tree reports the push
    assert res.metrics["max_robot_contact_force_n"] < 11.5  # 10.1 N measured; 495 N held stiff
    assert res.metrics["max_wrist_reading_n"] < 10.0
    # reacting on the reading itself (no prediction over the wrist filter's delay): later
    lagging = pushed_into_the_cup(True, lead_s=0.0)
    assert events(lagging) == [op.LOST_PART, op.YIELDING]
    peak, lagging_peak = (
        r.metrics["max_robot_contact_force_n"] for r in (res, lagging)
    )  # measured 10.1 vs 12.7 N
    assert peak < 0.9 * lagging_peak


@pytest.mark.slow
def test_held_stiff_the_same_push_is_hundreds_of_newtons():
    res = pushed_into_the_cup(False)
    assert op.YIELDING not in events(res)
    assert res.metrics["max_robot_contact_force_n"] > 100.0
