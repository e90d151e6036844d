"""Extraction, placing and the part-pose estimate in the simulated cell (real contacts, the
real suction seal), judged by ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.behaviours.extract import ExtractConfig
from tendtree.behaviours.place import PlaceConfig
from tendtree.experiments.extract_place import extraction_trial, placing_trial
from tendtree.skills.errors import ConfigError
from tendtree.skills.part_estimate import CupCompliance, part_grasp_estimate
from tendtree.skills.transforms import make_T, rot_x


def test_a_part_seated_in_a_displaced_holder_is_picked_again_and_pulled_out():
    res = extraction_trial(3)
    assert res.success, res.reason
    assert res.tree_success and res.reason == ""
    assert res.max_wrist_force_n < 12.0 + 3.0  # the pull force plus noise, no jam
    assert res.max_holder_force_n < 5.0
    assert res.still_after_m < 1e-4


def test_a_seized_part_fails_as_jammed_and_the_robot_is_left_still():
    res = extraction_trial(3, jam=True)
    assert not res.success and not res.tree_success
    assert res.reason.startswith("Pull it out: jammed: the part rose")
    assert "no further within 1.0 s" in res.reason
    assert res.max_wrist_force_n < ExtractConfig().max_force_n
    assert res.still_after_m < 5e-4  # no force mode left running: it would move 20 mm/s


def test_a_part_is_set_down_at_its_target_and_its_pose_estimated_to_a_millimetre():
    res = placing_trial(2)
    assert res.success, res.reason
    assert res.estimate_error_m < 1e-3
    assert res.max_wrist_force_n < PlaceConfig().press_force_n + 2.0


def test_the_estimate_undoes_the_cups_bending_and_takes_the_references_height():
    T = make_T(rot_x(np.pi), [0.4, 0.1, 0.3])  # tool down: tool x = base x, tool y = -base y
    c = CupCompliance(lateral_m_per_n=3e-4, axial_m_per_n=1e-4)
    w = np.array([10.0, 0.0, 5.0, 0.0, 0.0, 0.0])  # pushing +x (base) and down
    est = part_grasp_estimate(T, w, c)
    # the part lags 3 mm behind the push; pressed 5 N the bellows are 0.5 mm shorter
    np.testing.assert_allclose(est[:3, 3], [0.4 - 3e-3, 0.1, 0.3 + 5e-4], atol=1e-12)
    ref = make_T(rot_x(np.pi), [0.41, 0.09, 0.25])
    est_ref = part_grasp_estimate(T, w, c, reference=ref)
    np.testing.assert_allclose(est_ref[:3, 3], [0.4 - 3e-3, 0.1, 0.25], atol=1e-12)
    np.testing.assert_allclose(est_ref[:3, :3], ref[:3, :3])


def test_bad_extract_and_place_configs_name_the_key():
    with pytest.raises(ConfigError, match="extract.max_force_n"):
        ExtractConfig(pull_force_n=20.0, max_force_n=15.0)
    with pytest.raises(ConfigError, match="place.contact_force_n"):
        PlaceConfig(press_force_n=4.0, contact_force_n=5.0)
