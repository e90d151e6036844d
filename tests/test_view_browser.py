"""The web view in a real headless Chromium (Debian's ``chromium``, driven by Playwright): the
live page of a simulated tending run and the replay page of a failed one.

Skipped, with the reason, only where Chromium or Playwright is not installed (.ci/run installs
both).
"""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists() or importlib.util.find_spec("playwright") is None,
    reason="needs Debian's chromium at /usr/bin/chromium (apt-get install chromium) and "
    "Playwright for Python (pip install -e '.[dev]')",
)
NS = "/viewpage"
STATUSES_JS = (
    "Array.from(document.querySelectorAll('#tree .node')).map(n => n.dataset.status).join(',')"
)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def oracle() -> tuple[Any, Any]:
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CameraConfig, CellConfig
    from tendtree.sim.oracle import oracle_skill

    cfg = CellConfig(camera=CameraConfig(width=160, height=120))
    return cfg, oracle_skill(SimCell(cfg))


def page_of(browser: Any, url: str) -> Any:
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=20_000)
    return page


def test_the_live_page_follows_the_run_and_stop_leaves_the_robot_still(
    browser: Any, oracle: tuple[Any, Any]
) -> None:
    from tendtree.behaviours.insertion import InsertionConfig
    from tendtree.sim.cell import SimCell
    from tendtree.sim.sim_robot import SimRobot
    from tendtree.trees.runner import RunResult, run_tree
    from tendtree.trees.structure import walk
    from tendtree.trees.tending import tending_tree
    from tendtree.view.live import LiveView

    cfg, skill = oracle
    cell = SimCell(cfg)
    robot = SimRobot(cell)
    root = tending_tree(
        skill, "none", namespace=NS, insert=InsertionConfig(bore_depth_m=cell.geometry.bore_depth)
    )
    names = [n.name for _, _, n in walk(root)]
    speeds: list[float] = []
    view = LiveView("tend (test)", port=0, quiet=True)
    out: dict[str, RunResult] = {}

    def tick() -> None:
        out["run"] = run_tree(
            root,
            robot,
            timeout_s=60.0,
            namespace=NS,
            post_tick=[
                *view.hooks,
                lambda t, r: speeds.append(float(np.abs(r.joint_velocities()).max())),
            ],
        )

    ticker = threading.Thread(target=tick)
    page = page_of(browser, view.url)
    try:
        assert page.inner_text("#mode") == "live"
        assert page.is_hidden("#controls") and page.is_visible("#stop")  # no slider when live
        ticker.start()
        page.wait_for_function(f"document.querySelectorAll('#tree .node').length === {len(names)}")
        assert page.locator("#tree .node .name").all_inner_texts() == names
        seen = {page.evaluate(STATUSES_JS)}
        replay = names.index("Replay trajectory")
        page.wait_for_selector(f".node[data-id='{replay}'][data-status='RUNNING']", timeout=60_000)
        seen.add(page.evaluate(STATUSES_JS))
        assert len(seen) >= 2  # the statuses changed while the tree ticked
        assert page.locator(f".node[data-id='{replay}']").get_attribute("class").count("status-R")
        assert float(page.inner_text("#clock")) > 0.0
        assert page.locator("#bb tbody tr").count() >= 3  # the skill's poses at least
        page.click("#stop")
        ticker.join(30)
        assert not ticker.is_alive()
        run = out["run"]
        view.close(run)
        page.wait_for_selector("body[data-ended='FAILURE']", timeout=10_000)
        assert "stopped: STOP pressed in the web view" in page.inner_text("#run-status")
        assert page.is_disabled("#stop")
        assert page.errors == []
    finally:
        view.close()
        page.close()
        ticker.join(30)
    assert run.reason == "stopped: STOP pressed in the web view"
    assert run.duration_s < 50.0
    assert max(speeds[-50:]) > 1e-3  # it was moving (replaying the path) when stopped
    for _ in range(100):  # 0.2 s: the joint servo brings the arm to rest where it was stopped
        robot.sync()
    q0 = robot.joint_positions()
    for _ in range(250):  # 0.5 s more with no command: the robot stays still
        robot.sync()
        assert np.abs(robot.joint_velocities()).max() < 2e-3
    assert np.abs(robot.joint_positions() - q0).max() < 1e-4
    robot.close()


@pytest.fixture(scope="module")
def failed_log(oracle: tuple[Any, Any], tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tendtree.episodes.writer import EpisodeLogger
    from tendtree.experiments.tend_sim import tend_in_sim
    from tendtree.sim.config import BaseErrorConfig

    cfg, skill = oracle
    moved = cfg.replace(base_error=BaseErrorConfig(offset_mm=(3.0, 0.0)))  # no search: fails
    path = tmp_path_factory.mktemp("log") / "0000-tend-none"
    log = EpisodeLogger(path, {"run": {"command": "tend"}}, namespace=NS)
    res = tend_in_sim(skill, moved, "none", namespace=NS, timeout_s=40.0, post_tick=[log.on_tick])
    log.close(res)
    py_trees.blackboard.Blackboard.clear()
    assert not res.success
    return path


def test_the_replay_slider_reaches_the_failing_tick_and_shows_its_reason(
    browser: Any, failed_log: Path
) -> None:
    from tendtree.episodes.reader import EpisodeLog
    from tendtree.view.replay_doc import replay_document
    from tendtree.view.server import ViewServer, make_app

    log = EpisodeLog.open(failed_log)
    doc = replay_document(log)
    failure = doc["failure"]
    assert failure is not None and log.reason.startswith("Insert at taught pose: not inserted")
    with ViewServer(make_app(replay=doc), port=0) as server:
        page = page_of(browser, server.url())
        try:
            assert page.inner_text("#mode") == "replay"
            assert page.is_hidden("#stop") and page.is_visible("#slider")  # nothing to stop
            names = page.locator("#tree .node .name").all_inner_texts()
            assert names == [n["name"] for n in log.nodes]
            assert page.input_value("#slider") == "0"
            assert page.get_attribute("#slider", "max") == str(log.ticks - 1)
            page.click("#btn-next-change")
            first_change = next(r["i"] for r in log.of_type("status") if r["i"] > 0)
            assert page.input_value("#slider") == str(first_change)
            page.click("#btn-next-tick")
            assert page.inner_text("#tick") == str(first_change + 1)
            page.locator("#slider").fill(str(failure["i"] - 1))
            assert page.is_hidden("#failure")
            page.locator("#slider").fill(str(failure["i"]))
            assert page.is_visible("#failure")
            assert page.inner_text("#failure-reason") == log.reason
            assert page.inner_text("#failure-node") == failure["path"]
            page.click("#btn-first")
            page.click("#btn-failure")
            assert page.input_value("#slider") == str(failure["i"])
            failing = page.locator("#tree .node.failing")
            assert failing.count() == 1
            assert failing.locator(".name").inner_text() == failure["name"]
            assert failing.get_attribute("data-status") == "FAILURE"
            reason_rows = page.locator("#bb tbody tr", has_text="failure_reason")
            assert log.reason[:40] in reason_rows.inner_text()  # the blackboard at that tick
            assert page.locator("#plots canvas").count() >= 2  # wrench and holder force
            assert page.errors == []
        finally:
            page.close()


def test_a_view_with_a_token_works_in_the_browser_only_with_it(
    browser: Any, failed_log: Path
) -> None:
    from tendtree.episodes.reader import EpisodeLog
    from tendtree.view.replay_doc import replay_document
    from tendtree.view.security import new_token
    from tendtree.view.server import ViewServer, make_app

    token = new_token("0.0.0.0")
    doc = replay_document(EpisodeLog.open(failed_log))
    app = make_app(replay=doc, token=token, loopback=False)  # as if bound to another address
    with ViewServer(app, port=0) as server:
        page = page_of(browser, server.url(token))  # the address tendtree prints
        try:
            assert page.locator("#tree .node").count() == len(doc["nodes"])
            assert page.errors == []
            stranger = browser.new_page()
            r = stranger.goto(server.url())
            assert r is not None and r.status == 403
            assert "access token" in stranger.inner_text("body")
            stranger.close()
        finally:
            page.close()
