"""The live web view on the UR backend: the tending tree ticked through the real ur_rtde client
against the simulated controller, watched over the view's own WebSocket, stopped through its
stop route (what the STOP button posts); the arm is at rest afterwards."""

from __future__ import annotations

import json
import threading
import time
import urllib.request
from typing import Any

import pytest

pytest.importorskip("rtde_control")
websockets_sync = pytest.importorskip("websockets.sync.client")

NS = "/viewur"


def test_the_live_view_follows_a_ur_run_and_its_stop_leaves_the_arm_at_rest() -> None:
    from tendtree.behaviours.insertion import InsertionConfig
    from tendtree.behaviours.namespace import clear_namespace
    from tendtree.experiments.ursim_session import idle_speed, ursim_session
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import CameraConfig, CellConfig
    from tendtree.sim.oracle import oracle_skill
    from tendtree.trees.runner import run_tree
    from tendtree.trees.structure import walk
    from tendtree.trees.tending import tending_tree
    from tendtree.view.live import LiveView

    cfg = CellConfig(camera=CameraConfig(width=160, height=120))
    skill = oracle_skill(SimCell(cfg))
    frames: list[dict[str, Any]] = []
    pressed: dict[str, float] = {}
    with ursim_session(cfg, camera=False) as s:
        root = tending_tree(
            skill, "none", namespace=NS, insert=InsertionConfig(bore_depth_m=s.geometry.bore_depth)
        )
        replay = [n.name for _, _, n in walk(root)].index("Replay trajectory")
        view = LiveView("tend via ur_rtde", port=0, quiet=True)
        ws_url = view.url.replace("http://", "ws://") + "ws"

        def page() -> None:  # what the page does: read frames, press STOP while replaying
            with websockets_sync.connect(ws_url, open_timeout=10) as ws:
                for text in ws:
                    msg = json.loads(text)
                    frames.append(msg)
                    if msg["type"] == "end":
                        return
                    if msg["type"] == "tick" and msg["status"][replay] == "R" and not pressed:
                        pressed["t"] = float(msg["t"])
                        req = urllib.request.Request(
                            view.url + "api/stop", method="POST", headers={"X-Tendtree-Stop": "1"}
                        )
                        with urllib.request.urlopen(req, timeout=5) as r:
                            assert json.loads(r.read()) == {"stopping": True}

        reader = threading.Thread(target=page, daemon=True)
        reader.start()
        time.sleep(0.2)
        try:
            run = run_tree(root, s.robot, timeout_s=60.0, namespace=NS, post_tick=view.hooks)
        finally:
            clear_namespace(NS)
            view.close(run if "run" in locals() else None)
        speed = idle_speed(s.robot)
        reader.join(10)
    assert run.reason == "stopped: STOP pressed in the web view"
    assert pressed and run.duration_s - pressed["t"] < 0.5  # stopped within a few ticks
    assert speed < 0.05  # [rad/s] the arm is at rest
    hello = next(m for m in frames if m["type"] == "hello" and m["nodes"])
    assert [n["name"] for n in hello["nodes"]] == [n.name for _, _, n in walk(root)]
    ticks = [m for m in frames if m["type"] == "tick"]
    assert len({m["status"] for m in ticks}) >= 2  # the statuses changed while it ticked
    wrench = [row for m in ticks for row in m["samples"].get("wrench", [])]
    assert wrench and all(len(row) == 7 for row in wrench)  # t and the 6-D wrench over RTDE
    assert "holder_wrench" not in ticks[-1]["samples"]  # no simulator in this process
    assert frames[-1]["type"] == "end" and frames[-1]["reason"] == run.reason
