"""Every loader and parser against malformed and extreme input (Hypothesis).

The only allowed outcome of bad input is the project's own error type (ArtefactError for
artefacts, ConfigError for configurations) with a message that names what is wrong; the
simulated controller's parsers answer every message (a reply line, an RTDE package) and never
raise. The default run uses a small example budget per loader; the ``slow`` variants run
10 000 examples each (``python -m pytest -m slow tests/test_fuzz_loaders.py``).
"""

from __future__ import annotations

import io
import json
import os
import socket
import struct
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tendtree.episodes.format import EVENTS_FILE, FORMAT_NAME, FORMAT_VERSION
from tendtree.episodes.reader import EpisodeLog
from tendtree.sim.config import CellConfig
from tendtree.skills import taught_skill
from tendtree.skills.errors import ArtefactError, ConfigError
from tendtree.skills.rrrl.checkpoint import load_checkpoint
from tendtree.skills.ur.config import URConfig

DEFAULT_EXAMPLES = 40
SLOW_EXAMPLES = int(os.environ.get("TENDTREE_FUZZ_EXAMPLES", "10000"))

# --- values a malicious or broken file may hold ---------------------------------------------------
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e300, -1e300, 1e-300, 2**31, 2**63, "", "nan", "x" * 300]),
    st.text(max_size=20),
)
json_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=8), inner, max_size=6)
    ),
    max_leaves=20,
)


def _budget(n: int) -> Callable[[Callable[..., None]], Callable[..., None]]:
    return settings(
        max_examples=n,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
        derandomize=n == DEFAULT_EXAMPLES,  # the default run is repeatable
    )


def _paths(doc: Any, prefix: str = "") -> list[str]:
    """Dotted key paths of a nested dict, leaves and inner nodes."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            p = f"{prefix}.{k}" if prefix else str(k)
            out.append(p)
            out += _paths(v, p)
    return out


def _set_path(doc: dict[str, Any], path: list[str | int], value: Any) -> None:
    cur: Any = doc
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value


def _leaf_paths(doc: Any, prefix: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
    if isinstance(doc, dict):
        return [q for k, v in doc.items() for q in _leaf_paths(v, (*prefix, k))] or [prefix]
    if isinstance(doc, list) and doc and len(doc) <= 8:
        return [q for i, v in enumerate(doc) for q in _leaf_paths(v, (*prefix, i))]
    return [prefix]


# --- the taught skill ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def skill_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_taught_skill import make_skill

    d = tmp_path_factory.mktemp("skill") / "skill"
    skill, rf1, rf2 = make_skill(3)
    taught_skill.save(skill, d, rf1, rf2)
    return d


def _copy_skill(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


SKILL_FIELDS = (
    "skill.json",
    "trajectory",
    "rf1",
    "rf2",
    "poses",
    "camera",
    "marker",
    "reference_features",
    "metadata",
    "timestamps",
    "schema",
    "base_T_",
    "tcp_T_cam",
    "cam_T_obj",
    "rf1_corners",
    "rf2_corners",
    "marker_",
    "intrinsics",
)


def _skill_json_property(skill_dir: Path, data: st.DataObject) -> None:
    doc = json.loads((skill_dir / "skill.json").read_text())
    leaves = _leaf_paths(doc)
    for _ in range(data.draw(st.integers(1, 3))):
        path = list(data.draw(st.sampled_from(leaves)))
        if path:
            _set_path(doc, path, data.draw(json_values))
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy_skill(skill_dir, Path(tmp) / "s")
        (d / "skill.json").write_text(json.dumps(doc))
        try:
            taught_skill.load(d)
        except ArtefactError as e:
            assert any(f in str(e) for f in SKILL_FIELDS), str(e)


arrays = st.builds(
    lambda shape, fill, dtype: np.full(shape, fill, dtype=dtype),
    st.lists(st.integers(0, 7), min_size=0, max_size=3).map(tuple),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([np.float64, np.float32, np.int64, np.uint8, np.bool_]),
)


def _trajectory_property(skill_dir: Path, data: st.DataObject) -> None:
    with np.load(skill_dir / "trajectory.npz") as z:
        arrs = {k: z[k] for k in z.files}
    name = data.draw(st.sampled_from(["t", "q", "base_T_tcp", "extra"]))
    if data.draw(st.booleans()):
        arrs[name] = data.draw(arrays)
    else:  # a perturbed copy of the real array
        a = np.array(arrs.get(name, arrs["t"]), dtype=float)
        idx = data.draw(st.integers(0, max(0, a.size - 1)))
        a.flat[idx] = data.draw(st.floats(allow_nan=True, allow_infinity=True))
        arrs[name] = a
    if data.draw(st.booleans()):
        arrs.pop(data.draw(st.sampled_from(["t", "q", "base_T_tcp"])), None)
    with tempfile.TemporaryDirectory() as tmp:
        d = _copy_skill(skill_dir, Path(tmp) / "s")
        np.savez(d / "trajectory.npz", **arrs)
        if data.draw(st.booleans()):  # truncate the archive
            raw = (d / "trajectory.npz").read_bytes()
            (d / "trajectory.npz").write_bytes(raw[: data.draw(st.integers(0, len(raw)))])
        try:
            taught_skill.load(d)
        except ArtefactError as e:
            assert any(f in str(e) for f in SKILL_FIELDS), str(e)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_skill_json_fuzz(skill_dir: Path, data: st.DataObject) -> None:
    _skill_json_property(skill_dir, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_skill_json_fuzz_slow(skill_dir: Path, data: st.DataObject) -> None:
    _skill_json_property(skill_dir, data)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_skill_trajectory_fuzz(skill_dir: Path, data: st.DataObject) -> None:
    _trajectory_property(skill_dir, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_skill_trajectory_fuzz_slow(skill_dir: Path, data: st.DataObject) -> None:
    _trajectory_property(skill_dir, data)


# --- configurations: the cell and the UR backend --------------------------------------------------
def _config_property(cls: type[Any], data: st.DataObject) -> None:
    doc = cls().to_dict()
    keys = [p for p in _paths(doc)]
    for _ in range(data.draw(st.integers(1, 3))):
        if data.draw(st.booleans()) and keys:
            path = data.draw(st.sampled_from(keys)).split(".")
        else:  # an unknown key, somewhere
            path = [
                *data.draw(st.sampled_from(keys)).split(".")[:-1],
                data.draw(st.text(max_size=6)),
            ]
        try:
            _set_path(doc, path, data.draw(json_values))  # type: ignore[arg-type]
        except (KeyError, TypeError, IndexError):
            pass  # the path went through a value that is not a table: that is bad input too
    try:
        cls.from_dict(doc)
    except ConfigError as e:
        text = str(e)
        # the message names a key path of the file, or says the top level is wrong
        assert any(k.split(".")[-1] in text for k in keys) or "section" in text or "key" in text, (
            text
        )


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_cell_config_fuzz(data: st.DataObject) -> None:
    _config_property(CellConfig, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_cell_config_fuzz_slow(data: st.DataObject) -> None:
    _config_property(CellConfig, data)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_ur_config_fuzz(data: st.DataObject) -> None:
    _config_property(URConfig, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_ur_config_fuzz_slow(data: st.DataObject) -> None:
    _config_property(URConfig, data)


@given(
    text=st.one_of(
        st.text(max_size=200), st.binary(max_size=200).map(lambda b: b.decode("latin-1"))
    )
)
@_budget(DEFAULT_EXAMPLES)
def test_cell_toml_text_fuzz(tmp_path: Path, text: str) -> None:
    p = tmp_path / "cell.toml"
    p.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    try:
        CellConfig.load(p)
    except ConfigError as e:
        assert str(p) in str(e) or "." in str(e), str(e)


# --- policy checkpoints ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def checkpoint_raw() -> dict[str, Any]:
    from importlib import resources

    from tendtree.skills.rrrl.shipped import default_policy_file

    with resources.as_file(default_policy_file()) as p:
        return torch.load(p, weights_only=True)


def _checkpoint_property(raw: dict[str, Any], data: st.DataObject) -> None:
    doc = {k: v for k, v in raw.items() if k != "state_dict"}
    doc = json.loads(json.dumps(doc))  # a deep, plain copy
    leaves = _leaf_paths(doc)
    for _ in range(data.draw(st.integers(1, 3))):
        path = list(data.draw(st.sampled_from(leaves)))
        if path:
            _set_path(doc, path, data.draw(json_values))
    doc["state_dict"] = {k: v.clone() for k, v in raw["state_dict"].items()}
    if data.draw(st.booleans()):
        key = data.draw(st.sampled_from(sorted(doc["state_dict"])))
        t = doc["state_dict"][key]
        t.view(-1)[0] = data.draw(st.floats(allow_nan=True, allow_infinity=True, width=32))
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "p.pt"
        torch.save(doc, p)
        try:
            load_checkpoint(p)
        except ArtefactError as e:
            assert str(p) in str(e) or "checkpoint" in str(e), str(e)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_checkpoint_fuzz(checkpoint_raw: dict[str, Any], data: st.DataObject) -> None:
    _checkpoint_property(checkpoint_raw, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_checkpoint_fuzz_slow(checkpoint_raw: dict[str, Any], data: st.DataObject) -> None:
    _checkpoint_property(checkpoint_raw, data)


# --- episode logs: records and stream chunks ------------------------------------------------------
HEADER = {"type": "header", "format": FORMAT_NAME, "version": FORMAT_VERSION, "run": {}}
records = st.one_of(
    st.fixed_dictionaries(
        {"type": st.sampled_from(["tree", "status", "failure", "bb", "step", "end", "chunk", "x"])},
        optional={
            k: json_values
            for k in (
                "i",
                "t",
                "changed",
                "nodes",
                "key",
                "node",
                "status",
                "ticks",
                "reason",
                "duration_s",
                "streams",
            )
        },
    ),
    json_values,
)


def _episode_property(data: st.DataObject) -> None:
    lines = [json.dumps(HEADER)] + [json.dumps(r) for r in data.draw(st.lists(records, max_size=8))]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "ep"
        d.mkdir()
        text = "\n".join(lines) + ("\n" if data.draw(st.booleans()) else "")
        if data.draw(st.booleans()):
            text += data.draw(st.text(max_size=40))
        (d / EVENTS_FILE).write_text(text)
        if data.draw(st.booleans()):
            buf = io.BytesIO()
            np.savez(
                buf,
                **{
                    "wrench.t": data.draw(arrays),
                    "wrench.v": data.draw(arrays),
                },
            )
            raw = buf.getvalue()
            if data.draw(st.booleans()):
                raw = raw[: data.draw(st.integers(0, len(raw)))]
            (d / "streams-0000.npz").write_bytes(raw)
            if data.draw(st.booleans()):
                np.savez(
                    d / "streams-0001.npz",
                    **{"wrench.t": np.zeros(2), "wrench.v": np.zeros((2, 3))},
                )
        try:
            log = EpisodeLog.open(d)
            # what the tools read from a log works on every log the reader accepts
            log.transitions(), log.intervals(), log.outcome, log.reason, log.ticks
            log.duration_s, [log.node_path(n["id"]) for n in log.nodes]
        except ArtefactError as e:
            assert "episode" in str(e) or EVENTS_FILE in str(e) or "streams-" in str(e), str(e)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_episode_log_fuzz(data: st.DataObject) -> None:
    _episode_property(data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_episode_log_fuzz_slow(data: st.DataObject) -> None:
    _episode_property(data)


# --- the simulated controller's parsers: RTDE packages and dashboard lines ------------------------
@pytest.fixture(scope="module")
def rtde_connection():
    from tendtree.sim.ursim.rtde_server import RTDEServer, StateBoard, _Connection

    server = RTDEServer(StateBoard())
    a, b = socket.socketpair()
    b.setblocking(False)
    conn = _Connection(server, a, "fuzz")
    yield conn, b
    a.close()
    b.close()


def _drain(sock: socket.socket) -> bytes:
    out = b""
    try:
        while chunk := sock.recv(65536):
            out += chunk
    except BlockingIOError:
        pass
    return out


def _rtde_property(rtde_connection: Any, data: st.DataObject) -> None:
    conn, peer = rtde_connection
    ptype = data.draw(st.sampled_from([86, 118, 77, 85, 79, 73, 83, 80, 0, 255]))
    payload = data.draw(st.binary(max_size=64))
    conn.handle(ptype, payload)  # must not raise: a malformed package gets a protocol error
    reply = _drain(peer)
    if reply:
        size, kind = struct.unpack(">HB", reply[:3])
        assert size >= 3 and kind in (86, 118, 77, 79, 73, 83, 80)


@given(data=st.data())
@_budget(DEFAULT_EXAMPLES)
def test_rtde_package_fuzz(rtde_connection: Any, data: st.DataObject) -> None:
    _rtde_property(rtde_connection, data)


@pytest.mark.slow
@given(data=st.data())
@_budget(SLOW_EXAMPLES)
def test_rtde_package_fuzz_slow(rtde_connection: Any, data: st.DataObject) -> None:
    _rtde_property(rtde_connection, data)


@pytest.fixture(scope="module")
def dashboard():
    from tendtree.sim.ursim.controller import URController
    from tendtree.sim.ursim.kinematic_arm import KinematicArm

    ctl = URController(KinematicArm())  # servers not started: the parsers only
    return ctl.dashboard


dashboard_lines = st.one_of(
    st.text(max_size=80),
    st.tuples(
        st.sampled_from(["sim ", "sim stall ", "sim protective_stop ", "popup ", "", "sim x "]),
        st.text(max_size=30),
    ).map("".join),
)


def _dashboard_property(dashboard: Any, line: str) -> None:
    reply = dashboard.answer(line)
    assert isinstance(reply, str) and "\n" not in reply


@given(line=dashboard_lines)
@_budget(DEFAULT_EXAMPLES)
def test_dashboard_line_fuzz(dashboard: Any, line: str) -> None:
    _dashboard_property(dashboard, line)


@pytest.mark.slow
@given(line=dashboard_lines)
@_budget(SLOW_EXAMPLES)
def test_dashboard_line_fuzz_slow(dashboard: Any, line: str) -> None:
    _dashboard_property(dashboard, line)


def test_a_zip_bomb_shaped_chunk_is_refused(tmp_path: Path) -> None:
    d = tmp_path / "ep"
    d.mkdir()
    (d / EVENTS_FILE).write_text(json.dumps(HEADER) + "\n")
    with zipfile.ZipFile(d / "streams-0000.npz", "w") as z:
        z.writestr("wrench.t.npy", b"not an npy file")
    with pytest.raises(ArtefactError, match="streams-0000.npz"):
        EpisodeLog.open(d)
