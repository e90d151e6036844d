"""Teaching baselines: teach-pendant and hand-guiding leaves, their operator models, Table I."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from tendtree.behaviours.hand_guide_teach import HandGuideTeach
from tendtree.behaviours.pendant_teach import PendantTeach
from tendtree.experiments import table1
from tendtree.experiments.teach_sim import teach
from tendtree.sim.config import CameraConfig, CellConfig
from tendtree.skills import operator_models as om
from tendtree.skills import taught_skill
from tendtree.skills.errors import ConfigError
from tendtree.trees.guided_teaching import guided_teaching_tree
from tendtree.trees.teaching import MarkerSpec
from tendtree.trees.teaching_methods import TEACHING_METHODS


def small() -> CellConfig:
    return CellConfig(camera=CameraConfig(width=320, height=240))


# --- pure models ------------------------------------------------------------------------------
def test_freedrive_dead_band_gain_and_speed_limit():
    cfg = om.FreedriveConfig(gain=0.002, breakaway_n=2.0, max_speed=0.25)
    assert np.all(om.freedrive_velocity(np.array([1.5, 0.0, 0.0]), 0.5, cfg) == 0.0)
    v = om.freedrive_velocity(np.array([0.0, 0.0, -12.0]), 0.5, cfg)
    np.testing.assert_allclose(v, [0.0, 0.0, -0.002 * 10.0])  # (12 − 2) N beyond the dead band
    fast = om.freedrive_velocity(np.array([1000.0, 0.0, 0.0]), 0.5, cfg)
    assert math.isclose(float(np.linalg.norm(fast)), 0.25)


def test_freedrive_resistance_rises_near_the_reach_boundary():
    cfg = om.FreedriveConfig()
    f = np.array([20.0, 0.0, 0.0])
    inside, mid, edge = (
        float(np.linalg.norm(om.freedrive_velocity(f, r, cfg))) for r in (0.5, 0.775, 0.85)
    )
    assert inside > mid > edge
    assert math.isclose(om.boundary_factor(0.5, cfg), 1.0)
    assert math.isclose(om.boundary_factor(0.775, cfg), 1.0 - 0.5 * (1.0 - cfg.boundary_gain))
    assert math.isclose(om.boundary_factor(2.0, cfg), cfg.boundary_gain)
    # the UR5e shoulder sits d1 above the base
    assert math.isclose(om.reach_of(np.array([0.3, 0.4, om.UR5E_SHOULDER_Z])), 0.5)


def test_observe_move_press_plan():
    cfg = om.PendantOperatorConfig(press_sd_s=0.0)
    rng = np.random.default_rng(0)
    cmd, hold = om.plan_press(np.array([0.002, -0.03, 0.0]), cfg, rng, axes=(0, 1))
    assert (cmd.axis, cmd.direction, cmd.speed) == (1, -1, cfg.coarse_speed)  # largest error first
    assert math.isclose(hold, 0.03 / cfg.coarse_speed)
    cmd, hold = om.plan_press(np.array([0.002, 0.0, 0.0]), cfg, rng, axes=(0, 1))
    assert (cmd.axis, cmd.direction, cmd.speed) == (0, 1, cfg.fine_speed)
    assert math.isclose(hold, 0.002 / cfg.fine_speed)
    tiny = om.plan_press(np.array([0.0003, 0.0, 0.0]), cfg, rng, axes=(0, 1), tol=1e-4)
    assert tiny is not None and tiny[1] == cfg.min_press_s  # a tap at least
    assert om.plan_press(np.array([1e-4, -2e-4, 0.5]), cfg, rng, axes=(0, 1)) is None
    np.testing.assert_allclose(om.JogCommand(2, -1, 0.01).twist(), [0, 0, -0.01, 0, 0, 0])


def test_models_are_seeded_and_validated():
    a = [om.alignment_bias(np.random.default_rng(3), 1.5e-3) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert a[0][2] == 0.0 and np.all(np.abs(a[0]) <= 4.5e-3)
    assert om.draw_time(np.random.default_rng(0), 0.25, 10.0) >= 0.05  # never instantaneous
    f = om.hand_force(np.array([1.0, 0.0, 0.0]), np.zeros(3), om.HandGuideOperatorConfig(), 20.0)
    # the guiding part gets what the push leaves: 40 − 20 N; the total never exceeds 40 N
    assert math.isclose(f[0], 20.0) and math.isclose(f[2], -20.0)
    assert float(np.linalg.norm(f)) <= 40.0
    with pytest.raises(ConfigError, match="push_force_n"):
        om.HandGuideOperatorConfig(push_force_n=80.0)
    with pytest.raises(ConfigError, match="direction"):
        om.JogCommand(0, 0, 0.01)
    with pytest.raises(ConfigError, match="unknown teaching method"):
        teach("telepathy", small(), 0)


def test_guided_tree_swaps_the_guide_leaf():
    marker = MarkerSpec(7, 0.013)
    for leaf in (PendantTeach(), HandGuideTeach()):
        root = guided_teaching_tree(marker, leaf, method="x")
        names = [c.name for c in root.children]
        assert names[0].startswith("Define grasp") and names[-1] == "Save taught skill"
        assert (
            root.memory is True and "Pick" in names and names.index("Release") > names.index("Pick")
        )
        par = next(c for c in root.children if c.name == "Guide and record")
        assert par.children[0] is leaf
        assert "Guide and record" in py_trees.display.ascii_tree(root)
    assert set(TEACHING_METHODS) == {"ibvs", "pendant", "hand-guiding"}


# --- the leaves in the simulated cell ---------------------------------------------------------
def check_artefact(res, method: str, path) -> taught_skill.TaughtSkill:
    assert res.success, res.run.reason
    skill, rf1, rf2 = taught_skill.load(path)
    assert skill.metadata["teaching_method"] == method
    np.testing.assert_allclose(skill.base_T_dfp, res.skill.base_T_dfp)
    assert rf1.shape == (240, 320, 3) and rf2.shape == (240, 320, 3)
    assert skill.rf1_corners.shape == (4, 2) and skill.rf2_corners.shape == (4, 2)
    # the robot carried the part: the recorded TCP path is the part's path, ending at the DFP
    np.testing.assert_allclose(skill.tcp_T_cam @ skill.cam_T_obj, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(
        skill.trajectory.base_T_tcp[-1][:3, 3], skill.base_T_dfp[:3, 3], atol=5e-4
    )
    m = res.metrics
    assert m["collision_free"] and m["within_limits"]
    return skill


def test_pendant_teaching_produces_a_valid_skill(tmp_path):
    res = teach("pendant", small(), 2, tmp_path / "pendant")
    check_artefact(res, "pendant", tmp_path / "pendant")
    m = res.metrics
    assert m["attempts"] >= 1 and m["presses"] >= 5  # observe–move: discrete presses
    assert 20.0 < m["teach_time_s"] < 300.0
    # the part was lowered onto the holder by a stiff robot: the holder felt it, the cup deformed
    assert m["max_holder_force_n"] > 3.0
    assert m["dfp_error_xyz_mm"][2] < -0.5  # recorded too deep: the compressed cup
    assert m["dfp_error_mm"] > 0.5


def test_hand_guiding_produces_a_valid_skill(tmp_path):
    res = teach("hand-guiding", small(), 1, tmp_path / "hand")
    skill = check_artefact(res, "hand-guiding", tmp_path / "hand")
    m = res.metrics
    assert 5.0 < m["teach_time_s"] < 120.0
    assert m["max_hand_force_n"] <= om.HandGuideOperatorConfig().max_force_n + 1e-9
    # the trajectory climbs over the box: replay needs a path above the pre-insertion pose
    z = skill.trajectory.base_T_tcp[:, 2, 3]
    assert z.max() - skill.base_T_dfp[2, 3] > 0.1


def test_harder_push_gives_a_larger_dfp_offset():
    """The cup's elasticity: pushing harder compresses it more, and the pose read from the
    joints at the confirm is deeper (ground truth: the pose that seats the part)."""
    offsets, forces = [], []
    for push in (8.0, 25.0):
        person = om.HandGuideOperatorConfig(push_force_n=push)
        res = teach("hand-guiding", small(), 1, person=person)
        assert res.success, res.run.reason
        offsets.append(res.metrics["dfp_error_xyz_mm"][2])
        forces.append(res.metrics["max_holder_force_n"])
    soft, hard = offsets
    assert hard < soft < 0.0  # both too deep, the harder push deeper
    # the axial deformation grows by about the extra force over the bellows' stiffness
    k = small().cup.axial_stiffness
    assert soft - hard == pytest.approx((25.0 - 8.0) / k * 1e3, rel=0.3)
    assert forces[1] > forces[0] + 10.0


# --- Table I ----------------------------------------------------------------------------------
def test_table1_rows_have_the_expected_shape():
    runs = [
        {
            "success": True,
            "teach_time_s": 30.0 + s,
            "max_contact_force_n": 10.0 + s,
            "dfp_error_mm": 1.0,
            "dfp_error_xyz_mm": [0.0, 0.0, -1.0],
            "attempts": 1,
        }
        for s in range(3)
    ] + [{"success": False}]
    r = table1.row("pendant", runs)
    assert tuple(r) == table1.FIELDS
    assert r["runs"] == 4 and r["successes"] == 3
    assert (r["time_s_min"], r["time_s_max"], r["max_force_n_max"]) == (30.0, 32.0, 12.0)
    assert r["paper_time_s"] == "60–120" and r["paper_max_force_n"] == "15–50"
    md = table1.to_markdown([r])
    assert "Teach-pendant" in md and "30–32 s" in md and "60–120 s" in md
    csv_text = table1.to_csv([r])
    assert csv_text.splitlines()[0].split(",") == list(table1.FIELDS)


def test_table1_measures_a_method(tmp_path):
    rows, runs = table1.measure(small(), ["hand-guiding"], [1])
    assert len(rows) == 1 and len(runs) == 1
    r = rows[0]
    assert tuple(r) == table1.FIELDS and r["successes"] == 1
    assert r["time_s_min"] == r["time_s_max"] == runs[0]["teach_time_s"]
    out = table1.write(rows, runs, tmp_path)
    assert (out / "table1.md").is_file() and (out / "table1.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("method", ["pendant", "hand-guiding"])
def test_baselines_over_seeds(method):
    """Every seed teaches a loadable skill; the DFP is recorded too deep (the pressed cup)."""
    for seed in range(5):
        res = teach(method, small(), seed)
        assert res.success, (seed, res.run.reason)
        assert res.metrics["dfp_error_xyz_mm"][2] < -0.5
