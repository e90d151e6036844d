"""Figures of an episode log: every figure is written as a PNG with the expected axes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status

from tendtree.behaviours import keys
from tendtree.cli.main import main
from tendtree.episodes.plots import (
    fig_contact_force,
    fig_ibvs_error,
    fig_rrrl,
    fig_trajectory,
    fig_wrench,
    plot_episode,
)
from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.writer import EpisodeLogger
from tendtree.trees.runner import run_tree

NS = "/plots"


class FakeCell:
    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot

    @property
    def holder_wrench_filtered(self) -> np.ndarray:
        return np.array([0.0, 0.0, max(0.0, 10.0 * (self.robot.time - 0.5)), 0.0, 0.0, 0.0])

    def robot_contact_force(self) -> float:
        return 0.0


class FakeRobot:
    def __init__(self) -> None:
        self.time = 0.0
        self.cell = FakeCell(self)

    def sync(self) -> None:
        self.time = round(self.time + 0.002, 9)

    def stop(self) -> None:
        pass

    def wrench(self) -> np.ndarray:
        return np.array([np.sin(8 * self.time), 0.5, -2.0 * self.time, 0.01, 0.0, -0.01])

    def tcp_pose(self) -> np.ndarray:
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        T[:3, 3] = [0.45 + 0.05 * self.time, 0.25 * self.time, 0.2 - 0.1 * self.time]
        return T

    def joint_positions(self) -> np.ndarray:
        return np.zeros(6)


class Phase(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, n: int, *, ibvs: bool = False, rl: bool = False) -> None:
        super().__init__(name=name)
        self.n, self.ibvs, self.rl, self.k = n, ibvs, rl, 0
        self.bb = self.attach_blackboard_client(name=name, namespace=NS)
        for key in (keys.IBVS_ERROR_PX, keys.STEP_LOG, keys.BASE_T_DFP):
            self.bb.register_key(key, access=Access.WRITE)

    def initialise(self) -> None:
        self.k = 0
        if self.rl:
            self.bb.set(keys.STEP_LOG, [])

    def update(self) -> Status:
        self.k += 1
        if self.ibvs and self.k % 15 == 0:
            self.bb.set(keys.IBVS_ERROR_PX, 40.0 * np.exp(-self.k / 100))
        if self.rl and self.k % 50 == 0:
            self.bb.get(keys.STEP_LOG).append(
                {"action": self.k // 50 % 4, "alpha": float(self.k < 200), "state": np.ones(6)}
            )
        if self.k >= self.n:
            if self.ibvs:
                T = np.eye(4)
                T[:3, 3] = [0.5, 0.25, 0.1]
                self.bb.set(keys.BASE_T_DFP, T)
            return Status.SUCCESS
        return Status.RUNNING


@pytest.fixture
def episode(tmp_path: Path) -> EpisodeLog:
    root = py_trees.composites.Sequence(
        name="Tend",
        memory=True,
        children=[Phase("Follow", 250, ibvs=True), Phase("Insert", 300, rl=True)],
    )
    log = EpisodeLogger(
        tmp_path / "ep",
        {"run": {"command": "tend", "seed": 1, "options": {"insertion": "rrrl"}}},
        namespace=NS,
    )
    res = run_tree(root, FakeRobot(), timeout_s=5.0, namespace=NS, post_tick=[log.on_tick])
    log.close(res)
    return EpisodeLog.open(tmp_path / "ep")


def _labels(fig) -> list[tuple[str, str]]:  # noqa: ANN001
    return [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes if ax.get_label() != "<colorbar>"]


def test_figures_have_the_expected_axes(episode: EpisodeLog) -> None:
    assert _labels(fig_wrench(episode)) == [
        ("", "wrist force [N]"),
        ("time [s]", "wrist torque [N·m]"),
    ]
    f = fig_contact_force(episode)
    assert _labels(f) == [("time [s]", "force [N]")]
    legend = [t.get_text() for t in f.legends[0].get_texts()]
    assert legend[:2] == ["wrist |F| (sensor, incl. inertia)", "holder contact |F| (ground truth)"]
    line = f.axes[0].lines[1]  # the holder curve is the logged ground truth
    assert np.max(line.get_ydata()) == pytest.approx(
        10 * (episode.streams["holder_wrench"].t[-1] - 0.5)
    )
    ib = fig_ibvs_error(episode)
    assert _labels(ib) == [("time [s]", "feature error [px]")]
    assert ib.axes[0].get_yscale() == "log"
    tr = fig_trajectory(episode)
    assert _labels(tr)[:2] == [("x [mm]", "y [mm]"), ("time [s]", "z [mm]")]
    assert "DFP" in [t.get_text() for t in tr.axes[0].get_legend().get_texts()]
    rl = fig_rrrl(episode)
    assert _labels(rl) == [("", "action index"), ("time [s]", "α (1: RL in region)")]
    # the phases are shaded and named on the top time axis
    texts = [t.get_text() for t in fig_wrench(episode).axes[0].texts]
    assert texts == ["Follow", "Insert"]


def test_plot_episode_writes_pngs(episode: EpisodeLog, tmp_path: Path) -> None:
    written = plot_episode(episode, tmp_path / "plots")
    assert sorted(written) == ["contact_force", "ibvs_error", "rrrl", "trajectory", "wrench"]
    for path in written.values():
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_missing_data_gives_no_figure(tmp_path: Path) -> None:
    root = py_trees.behaviours.Success(name="Nothing")
    log = EpisodeLogger(tmp_path / "ep", {"run": {}}, namespace=NS)
    log.close(run_tree(root, FakeRobot(), timeout_s=1.0, namespace=NS, post_tick=[log.on_tick]))
    ep = EpisodeLog.open(tmp_path / "ep")
    assert fig_ibvs_error(ep) is None and fig_rrrl(ep) is None
    assert sorted(plot_episode(ep, tmp_path / "p")) == ["contact_force", "trajectory", "wrench"]


def test_cli_plot(episode: EpisodeLog, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "plot", str(episode.path), "--out", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    assert "wrench" in out and (tmp_path / "figs" / "trajectory.png").stat().st_size > 20_000
    assert main(["log", "summary", str(episode.path)]) == 0
    out = capsys.readouterr().out
    assert "tend (rrrl), seed 1" in out and "SUCCESS" in out and "decisions  6 " in out
