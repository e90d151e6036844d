"""Policy checkpoints: round trip to identical greedy actions, and rejection of bad files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from tendtree.skills.errors import ArtefactError, SensorError
from tendtree.skills.rrrl.actions import (
    OPERATIONAL_SPACE_6D,
    PAPER_4,
    WrenchNormaliser,
)
from tendtree.skills.rrrl.checkpoint import (
    FORMAT_VERSION,
    Policy,
    load_checkpoint,
    save_checkpoint,
)
from tendtree.skills.rrrl.dqn import DoubleDQN

NORMALISER = WrenchNormaliser.from_scales(force_n=10.0, torque_nm=0.5)


@pytest.fixture
def agent() -> DoubleDQN:
    return DoubleDQN(6, 4, seed=11)


@pytest.fixture
def saved(tmp_path: Path, agent: DoubleDQN) -> Path:
    return save_checkpoint(
        tmp_path / "policies" / "rrrl.pt",
        agent,
        action_set=PAPER_4,
        normaliser=NORMALISER,
        radius_d_m=0.006,
        amplitude_n=10.0,
        k_max=50,
        training={"episodes": 200, "success_rate": np.float64(0.93), "curve": np.arange(3)},
        cell={"hole": "round", "clearance_mm": 0.5, "offset_mm": (2, 4), "seen": None},
    )


def _wrenches(n: int = 400) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.normal(size=(n, 6)) * np.array([8, 8, 8, 0.5, 0.5, 0.5]) + [0, 0, 10, 0, 0, 0]


def test_round_trip_gives_the_same_greedy_actions(saved: Path, agent: DoubleDQN) -> None:
    policy = Policy.from_file(saved, expected_action_set="paper_4", expected_state_size=6)
    wrenches = _wrenches()
    actions = [policy.act(w) for w in wrenches]
    assert actions == [agent.greedy(NORMALISER(w)) for w in wrenches]
    assert len(set(actions)) >= 3  # the comparison covers several actions, not one constant
    q = agent.q_values(NORMALISER(wrenches[0]))
    np.testing.assert_array_equal(policy.q_values(wrenches[0]), q)
    assert policy(wrenches[1]) == actions[1]
    np.testing.assert_array_equal(policy.command(2), [-10.0, 10.0, 10.0, 0.0, 0.0, 0.0])


def test_metadata_round_trip(saved: Path) -> None:
    ckpt = load_checkpoint(saved)
    assert ckpt.action_set is PAPER_4
    assert ckpt.state_size == 6 and ckpt.hidden_sizes == (64, 64)
    assert ckpt.normaliser == NORMALISER
    assert (ckpt.amplitude_n, ckpt.radius_d_m, ckpt.k_max) == (10.0, 0.006, 50)
    assert ckpt.training == {"episodes": 200, "success_rate": 0.93, "curve": [0, 1, 2]}
    assert ckpt.cell == {"hole": "round", "clearance_mm": 0.5, "offset_mm": [2, 4], "seen": None}


def test_file_holds_only_plain_data_and_tensors(saved: Path) -> None:
    raw = torch.load(saved, weights_only=True)
    assert raw["format_version"] == FORMAT_VERSION
    assert raw["action_set"] == {"name": "paper_4", "wrenches": PAPER_4.wrenches.tolist()}

    def walk(x: Any) -> None:
        if isinstance(x, dict):
            assert all(isinstance(k, str) for k in x)
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        else:
            assert x is None or isinstance(x, (torch.Tensor, str, int, float, bool)), type(x)

    walk(raw)
    assert not list(saved.parent.glob(".*tmp*"))  # the atomic write left no temporary file


def _rewrite(path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    raw = torch.load(path, weights_only=True)
    change(raw)
    torch.save(raw, path)
    return path


def _set(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    return lambda raw: raw.__setitem__(key, value)


def _nan_weight(raw: dict[str, Any]) -> None:
    raw["state_dict"]["net.2.bias"][3] = float("nan")


def _wrong_shape(raw: dict[str, Any]) -> None:
    raw["state_dict"]["net.0.weight"] = torch.zeros(64, 5)


def _missing(raw: dict[str, Any]) -> None:
    del raw["k_max"]
    del raw["normaliser"]


def _altered_wrenches(raw: dict[str, Any]) -> None:
    raw["action_set"]["wrenches"][0][2] = -1.0


def _overflowing_weights(raw: dict[str, Any]) -> None:
    # finite, but the forward pass overflows float32 to inf
    for key in ("net.0.weight", "net.2.weight", "net.4.weight"):
        raw["state_dict"][key].fill_(1e30)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_set("format_version", 2), "format version 2"),
        (_missing, r"missing keys \['normaliser', 'k_max'\]"),
        (_nan_weight, "'net.2.bias' contains NaN"),
        (_wrong_shape, r"'net.0.weight' has shape \(64, 5\), expected \(64, 6\)"),
        (_altered_wrenches, "other wrenches"),
        (_set("format", "something.else"), "not a tendtree RRRL policy"),
        (_set("radius_d_m", -1.0), "radius_d_m must be > 0"),
        (_set("hidden_sizes", [64, 32]), "shape"),
        (_set("normaliser", {"scale": [1.0] * 6}), "bad normaliser"),
        (_overflowing_weights, r"Q-values reach inf .* the weights overflow"),
        (_set("hidden_sizes", [400_000_000]), "checked before any network is built"),
        (_set("hidden_sizes", [8] * 9), "checked before any network is built"),
        (_set("state_size", 10**9), r"'state_size' must be an integer in \[1, 256\]"),
        (_set("amplitude_n", 1e9), r"'amplitude_n' = 1000000000.0 is outside"),
        (_set("radius_d_m", 3.0), r"'radius_d_m' = 3.0 is outside"),
        (_set("k_max", 10**7), r"'k_max' must be an integer in \[1, 1000\]"),
    ],
)
def test_rejects_malformed_checkpoints(
    saved: Path, change: Callable[[dict[str, Any]], None], message: str
) -> None:
    _rewrite(saved, change)
    with pytest.raises(ArtefactError, match=message):
        load_checkpoint(saved)


def test_rejects_unexpected_action_set_and_state_size(saved: Path) -> None:
    with pytest.raises(ArtefactError, match="action set 'paper_4', expected 'fz_plus_one_axis'"):
        load_checkpoint(saved, expected_action_set="fz_plus_one_axis")
    with pytest.raises(ArtefactError, match="expected 'operational_space_6d'"):
        Policy.from_file(saved, expected_action_set=OPERATIONAL_SPACE_6D)
    with pytest.raises(ArtefactError, match="state size is 6, expected 12"):
        load_checkpoint(saved, expected_state_size=12)


def test_rejects_truncated_garbage_missing_and_unsafe_files(saved: Path, tmp_path: Path) -> None:
    data = saved.read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtefactError, match="truncated or corrupt"):
        load_checkpoint(truncated)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint" * 64)
    with pytest.raises(ArtefactError, match="truncated or corrupt"):
        load_checkpoint(garbage)
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(ArtefactError, match="truncated or corrupt"):
        load_checkpoint(empty)
    with pytest.raises(ArtefactError, match="no policy checkpoint"):
        load_checkpoint(tmp_path / "absent.pt")
    unsafe = tmp_path / "unsafe.pt"
    torch.save({"format": "tendtree.rrrl.policy", "extra": np.zeros(3)}, unsafe)
    with pytest.raises(ArtefactError, match="refusing to unpickle"):
        load_checkpoint(unsafe)


def test_save_rejects_inconsistent_or_unplain_input(tmp_path: Path, agent: DoubleDQN) -> None:
    path = tmp_path / "x.pt"
    with pytest.raises(ArtefactError, match="4 outputs but action set 'operational_space_6d'"):
        save_checkpoint(path, agent, action_set=OPERATIONAL_SPACE_6D, normaliser=NORMALISER,
                        radius_d_m=0.006)  # fmt: skip
    with pytest.raises(ArtefactError, match=r"training\.when: object is not plain data"):
        save_checkpoint(path, agent, action_set=PAPER_4, normaliser=NORMALISER, radius_d_m=0.006,
                        training={"when": object()})  # fmt: skip
    with pytest.raises(ArtefactError, match="radius_d_m"):
        save_checkpoint(path, agent, action_set=PAPER_4, normaliser=NORMALISER, radius_d_m=0.0)
    assert not path.exists()


def test_policy_rejects_nan_wrench(saved: Path) -> None:
    policy = Policy.from_file(saved)
    with pytest.raises(SensorError, match="NaN"):
        policy.act(np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        policy.act(np.zeros(5))
