"""The web view's server: the replay document, the files it serves (and does not), the access
token, the Host check, read-only routes, the stop route and the live feed."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from tendtree.episodes.reader import EpisodeLog
from tendtree.episodes.writer import EpisodeLogger
from tendtree.skills.errors import ConfigError
from tendtree.trees.runner import run_tree
from tendtree.view.capture import TickCapture
from tendtree.view.replay_doc import replay_document
from tendtree.view.security import COOKIE, new_token
from tendtree.view.server import ASSETS, LiveFeed, make_app

NS = "/viewsrv"
LOCAL = "http://127.0.0.1"
#: The test client's WebSockets name the host "testserver" unless told.
WS = {"Host": "127.0.0.1:8710"}


class Robot:
    def __init__(self) -> None:
        self.time = 0.0
        self.period = 0.002

    def sync(self) -> None:
        self.time = round(self.time + 0.002, 9)

    def stop(self) -> None:
        pass

    def wrench(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.time, 0.0, 0.0, 0.0])

    def tcp_pose(self) -> np.ndarray:
        return np.eye(4)

    def joint_positions(self) -> np.ndarray:
        return np.zeros(6)


class Grip(py_trees.behaviour.Behaviour):
    """Fails at its 30th tick with a reason on the blackboard, as the project's leaves do."""

    def __init__(self) -> None:
        super().__init__(name="Grip")
        self.bb = self.attach_blackboard_client(name="Grip", namespace=NS)
        self.bb.register_key("failure_reason", access=Access.WRITE)
        self.n = 0

    def update(self) -> Status:
        self.n += 1
        if self.n < 30:
            return Status.RUNNING
        self.feedback_message = "no seal"
        self.bb.set("failure_reason", "Grip: no seal on the part")
        return Status.FAILURE


@pytest.fixture
def failed_log(tmp_path: Path) -> Path:
    root = py_trees.composites.Sequence(
        name="Root", memory=True, children=[py_trees.behaviours.Success(name="Ready"), Grip()]
    )
    log = EpisodeLogger(tmp_path / "ep", {"run": {"command": "unit"}}, namespace=NS)
    res = run_tree(root, Robot(), timeout_s=5.0, namespace=NS, post_tick=[log.on_tick])
    log.close(res)
    return tmp_path / "ep"


def test_the_replay_document_points_at_the_failing_leaf_and_its_reason(failed_log: Path) -> None:
    doc = replay_document(EpisodeLog.open(failed_log))
    assert [n["name"] for n in doc["nodes"]] == ["Root", "Ready", "Grip"]
    assert doc["outcome"] == "FAILURE" and doc["ticks"] == 30
    assert doc["failure"] == {
        "i": 29,
        "t": pytest.approx(0.058),
        "node": 2,
        "name": "Grip",
        "path": "Root > Grip",
        "message": "no seal",
        "reason": "Grip: no seal on the part",
    }
    assert doc["status"][0][:2] == [0, 0.0] and doc["status"][-1][2] == {
        "0": "FAILURE",
        "2": "FAILURE",
    }
    assert doc["streams"]["wrench"]["columns"] == ["fx", "fy", "fz", "tx", "ty", "tz"]
    assert [b[2] for b in doc["bb"]] == [f"{NS}/failure_reason"]


def client(app: object) -> TestClient:
    return TestClient(app, base_url=LOCAL)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "path",
    [
        "/assets/../pyproject.toml",
        "/assets/..%2F..%2Fpyproject.toml",
        "/assets/%2e%2e/%2e%2e/pyproject.toml",
        "/assets/%2e%2e%2f__init__.py",
        "/assets/../__init__.py",
        "/assets//etc/passwd",
        "/assets/episode.jsonl",
        "/episode.jsonl",
        "/assets/",
        "/assets/app.js/..",
        "/..%2f..%2fetc%2fpasswd",
        "/static/app.js",
    ],
)
def test_nothing_is_served_but_the_page_s_own_files(failed_log: Path, path: str) -> None:
    app = make_app(replay=replay_document(EpisodeLog.open(failed_log)))
    with client(app) as c:
        r = c.get(path)
        assert r.status_code == 404, (path, r.text[:80])
        assert "[project]" not in r.text and "root:" not in r.text and "header" not in r.text


def test_the_page_s_files_are_served(failed_log: Path) -> None:
    app = make_app(replay=replay_document(EpisodeLog.open(failed_log)))
    with client(app) as c:
        for name, media in ASSETS.items():
            r = c.get(f"/assets/{name}")
            assert r.status_code == 200 and r.headers["content-type"] == media
            assert "://" not in r.text  # no CDN, no remote file: works offline
        assert "<title>tendtree view</title>" in c.get("/").text
        assert c.get("/api/session").json() == {"mode": "replay", "title": "ep"}
        assert c.get("/api/replay").json()["failure"]["name"] == "Grip"


def test_the_replay_is_read_only(failed_log: Path) -> None:
    app = make_app(replay=replay_document(EpisodeLog.open(failed_log)))
    with client(app) as c:
        assert c.post("/api/stop", headers={"X-Tendtree-Stop": "1"}).status_code == 404
        for method in ("POST", "PUT", "DELETE", "PATCH"):
            assert c.request(method, "/api/replay").status_code == 405
            assert c.request(method, "/").status_code == 405
        with pytest.raises(WebSocketDisconnect) as e, c.websocket_connect("/ws", headers=WS) as ws:
            ws.receive_text()
        assert e.value.reason == "a replay has no live feed"


def test_on_loopback_other_host_names_are_refused(failed_log: Path) -> None:
    app = make_app(replay=replay_document(EpisodeLog.open(failed_log)))
    with client(app) as c:
        assert c.get("/api/session", headers={"Host": "localhost:8710"}).status_code == 200
        r = c.get("/api/session", headers={"Host": "attacker.example:8710"})
        assert r.status_code == 403 and "127.0.0.1 only" in r.text


def test_another_address_needs_the_printed_token(failed_log: Path) -> None:
    assert new_token("127.0.0.1") is None and new_token("localhost") is None
    token = new_token("0.0.0.0")
    assert token and len(token) >= 20 and token != new_token("0.0.0.0")
    app = make_app(replay=replay_document(EpisodeLog.open(failed_log)), token=token, loopback=False)
    with TestClient(app, base_url="http://robot-pc.lan") as c:  # type: ignore[arg-type]
        for path in ("/", "/api/session", "/api/replay", "/assets/app.js"):
            assert c.get(path).status_code == 403
        assert c.get("/api/replay", params={"token": token + "x"}).status_code == 403
        assert c.get("/api/replay", headers={"X-Tendtree-Token": token}).status_code == 200
        page = c.get("/", params={"token": token})
        assert page.status_code == 200
        assert page.cookies.get(COOKIE) == token  # the page's own requests carry it from now on
        assert c.get("/api/session").status_code == 200
        c.cookies.clear()
        assert c.get("/api/session").status_code == 403
        with pytest.raises(WebSocketDisconnect) as e, c.websocket_connect("/ws") as ws:
            ws.receive_text()
        assert e.value.code == 1008 and "token" in e.value.reason


def live_app(**kw: object) -> tuple[object, TickCapture, LiveFeed]:
    cap = TickCapture()
    feed = LiveFeed(cap, "unit")
    return make_app(live=feed, **kw), cap, feed  # type: ignore[arg-type]


def test_stop_needs_its_header_and_asks_the_capture_to_stop() -> None:
    app, cap, _ = live_app()
    with client(app) as c:
        r = c.post("/api/stop")  # what a form on another site could send
        assert r.status_code == 400 and not cap.stop_requested
        assert c.get("/api/stop").status_code == 405
        assert c.post("/api/stop", headers={"X-Tendtree-Stop": "1"}).json() == {"stopping": True}
        assert cap.stop_requested


def test_the_live_feed_sends_the_tree_the_frames_and_the_end() -> None:
    app, cap, feed = live_app()
    root = py_trees.composites.Sequence(
        name="Root", memory=True, children=[py_trees.behaviours.Success(name="Ready"), Grip()]
    )
    cap.attach(root)
    cap.tree_changed.clear()
    with client(app) as c, c.websocket_connect("/ws", headers=WS) as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and [n["name"] for n in hello["nodes"]] == [
            "Root",
            "Ready",
            "Grip",
        ]
        camera = np.zeros((480, 640, 3), np.uint8)
        assert cap.push({"type": "tick", "i": 7, "t": 0.014, "status": "RSR", "camera": camera})
        frame = ws.receive_json()
        assert frame["i"] == 7 and frame["status"] == "RSR"
        import base64

        import cv2

        jpeg = cv2.imdecode(np.frombuffer(base64.b64decode(frame["camera"]), np.uint8), 1)
        assert jpeg.shape == (180, 240, 3)  # thinned for the page
        cap.push_final({"type": "end", "status": "FAILURE", "reason": "x", "t": float("nan")})
        end = ws.receive_json()
        assert end == {"type": "end", "status": "FAILURE", "reason": "x", "t": None}
        assert feed.delivered()


def test_the_app_shows_one_thing() -> None:
    with pytest.raises(ConfigError):
        make_app()


def test_the_view_command_refuses_what_is_not_one_episode(
    failed_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tendtree.cli.main import main

    assert main(["view", str(tmp_path / "nothing")]) == 2
    assert "no episode log here" in capsys.readouterr().err
    (tmp_path / "two").mkdir()
    for name in ("0000-a", "0001-b"):
        (tmp_path / "two" / name).mkdir()
        (tmp_path / "two" / name / "episode.jsonl").write_text(
            (failed_log / "episode.jsonl").read_text()
        )
    assert main(["view", str(tmp_path / "two")]) == 2
    assert "holds 2 episodes (0000-a, 0001-b): give one of them" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["view", str(failed_log), "--port", "70000"])
    assert "--port" in capsys.readouterr().err


def test_a_slow_page_drops_its_own_frames_and_a_gone_page_is_forgotten() -> None:
    import asyncio

    from tendtree.view.server import CLIENT_QUEUE

    _, cap, feed = live_app()
    slow: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
    fast: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
    feed.clients |= {slow, fast}
    for k in range(CLIENT_QUEUE + 5):
        feed.broadcast(f"frame {k}")
        fast.get_nowait()  # this page keeps up
    assert slow.qsize() == CLIENT_QUEUE and feed.client_drops == 5
    assert fast.empty()

    app, cap, feed = live_app()
    with client(app) as c:
        with c.websocket_connect("/ws", headers=WS) as ws:
            assert ws.receive_json()["type"] == "hello"
            assert len(feed.clients) == 1
        for _ in range(20):  # the page went away: the next frame finds its socket closed
            cap.push({"type": "tick", "i": 0, "t": 0.0, "status": ""})
            time.sleep(0.05)
            if not feed.clients:
                break
        assert feed.clients == set()
