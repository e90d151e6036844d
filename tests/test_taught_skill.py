"""Taught-skill artefact: round trip, validation of every part, atomic writes."""

from __future__ import annotations

import dataclasses
import io
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tendtree.skills import ur5e
from tendtree.skills.errors import ArtefactError
from tendtree.skills.reference_pose import desired_final_pose, relative_pose
from tendtree.skills.robot import CameraIntrinsics
from tendtree.skills.taught_skill import (
    POSE_FIELDS,
    RF1_PNG,
    RF2_PNG,
    SCHEMA_VERSION,
    SKILL_JSON,
    TRAJECTORY_NPZ,
    TaughtSkill,
    Trajectory,
    from_data,
    load,
    save,
    to_data,
)
from tendtree.skills.transforms import exp6, make_T

INTRINSICS = CameraIntrinsics(width=64, height=48, fx=62.5, fy=62.5, cx=31.5, cy=23.5)


def random_pose(rng: np.random.Generator, scale_m: float = 0.3) -> np.ndarray:
    return exp6(rng.normal(scale=[scale_m, scale_m, scale_m, 1.0, 1.0, 1.0]))


#: The tool of the test skills: the TCP 10 cm out along the flange's z axis.
FLANGE_T_TCP = make_T(p=[0.0, 0.0, 0.1])


def make_skill(seed: int = 0, n: int = 50) -> tuple[TaughtSkill, np.ndarray, np.ndarray]:
    """A skill with random but physically consistent contents: the trajectory's TCP poses are
    the UR5e's forward kinematics of its joints with one tool; the poses lie within reach."""
    rng = np.random.default_rng(seed)
    tcp_T_cam = random_pose(rng, 0.05)
    dgp = random_pose(rng, 0.3)
    dvsp = dgp @ random_pose(rng, 0.05)
    cam_T_obj = relative_pose(tcp_T_cam, dvsp, dgp)
    q = rng.uniform(-3, 3, (n, 6))
    poses = np.stack([ur5e.dh_fk(qk) @ FLANGE_T_TCP for qk in q])
    skill = TaughtSkill(
        base_T_dgp=dgp,
        base_T_dvsp=dvsp,
        cam_T_obj=cam_T_obj,
        base_T_dfp=desired_final_pose(poses[-1], tcp_T_cam, cam_T_obj),
        tcp_T_cam=tcp_T_cam,
        intrinsics=INTRINSICS,
        marker_id=7,
        marker_side_m=0.013,
        rf1_corners=rng.uniform(0, 44, (4, 2)),
        rf2_corners=rng.uniform(0, 44, (4, 2)),
        trajectory=Trajectory(
            t=12.0 + np.cumsum(rng.uniform(0.001, 0.05, n)),
            q=q,
            base_T_tcp=poses,
        ),
        metadata={
            "robot": "ur5e",
            "tool": {"name": "suction cup", "length_mm": 50.0},
            "cell": {"hole_clearance_mm": 0.5, "part_diameter_mm": 20.0},
            "teaching_method": "ibvs",
            "seed": seed,
            "clearance_m": np.float64(0.0005),  # numpy scalars are written as numbers
        },
        timestamps={"dgp": 1.5, "dvsp": 6.25, "rf1": 6.5, "servo_start": 7.0, "rf2": 31.0},
    )
    rf1 = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    rf2 = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    return skill, rf1, rf2


def assert_same(a: TaughtSkill, b: TaughtSkill) -> None:
    for f in dataclasses.fields(TaughtSkill):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb, err_msg=f.name)
        elif isinstance(va, Trajectory):
            for g in ("t", "q", "base_T_tcp"):
                np.testing.assert_array_equal(getattr(va, g), getattr(vb, g), err_msg=g)
        else:
            assert va == vb, f.name


@pytest.fixture
def saved(tmp_path: Path) -> tuple[Path, TaughtSkill, np.ndarray, np.ndarray]:
    skill, rf1, rf2 = make_skill()
    return save(skill, tmp_path / "skill", rf1, rf2), skill, rf1, rf2


def test_round_trip_is_exact(saved: tuple[Path, TaughtSkill, np.ndarray, np.ndarray]) -> None:
    path, skill, rf1, rf2 = saved
    assert sorted(p.name for p in path.iterdir()) == sorted(
        [SKILL_JSON, TRAJECTORY_NPZ, RF1_PNG, RF2_PNG]
    )
    # nothing else left beside the artefact (no temporary directories)
    assert [p.name for p in path.parent.iterdir()] == ["skill"]
    got, g1, g2 = load(path)
    assert_same(got, skill)
    np.testing.assert_array_equal(g1, rf1)
    np.testing.assert_array_equal(g2, rf2)
    assert len(got.trajectory) == 50
    doc = json.loads((path / SKILL_JSON).read_text())
    assert doc["schema_version"] == SCHEMA_VERSION
    assert doc["poses"]["base_T_dfp"] == skill.base_T_dfp.tolist()  # nested lists
    # colour order: the PNG on disk is a normal RGB picture (OpenCV reads it as BGR)
    np.testing.assert_array_equal(cv2.imread(str(path / RF1_PNG))[..., ::-1], rf1)


def test_skill_as_plain_data_round_trips_exactly_through_json_and_is_validated() -> None:
    skill, _, _ = make_skill()
    doc = json.loads(json.dumps(to_data(skill)))  # what travels to a worker
    assert_same(from_data(doc), skill)
    doc["trajectory"]["q"][3][1] = 99.0
    with pytest.raises(ArtefactError, match=r"skill.json: trajectory: .*trajectory.q\[3\]\[1\]"):
        from_data(doc)
    del doc["trajectory"]
    with pytest.raises(ArtefactError, match="missing key 'trajectory'"):
        from_data(doc)


def test_saving_again_replaces_the_artefact(
    saved: tuple[Path, TaughtSkill, np.ndarray, np.ndarray],
) -> None:
    path, _, _, _ = saved
    other, rf1, rf2 = make_skill(seed=1, n=7)
    save(other, path, rf1, rf2)
    got, _, _ = load(path)
    assert_same(got, other)
    assert [p.name for p in path.parent.iterdir()] == ["skill"]


# --- corruption cases --------------------------------------------------------------------------
def edit_json(fn: Callable[[dict[str, Any]], None]) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        doc = json.loads((path / SKILL_JSON).read_text())
        fn(doc)
        (path / SKILL_JSON).write_text(json.dumps(doc))

    return apply


def edit_npz(fn: Callable[[dict[str, np.ndarray]], None]) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        with np.load(path / TRAJECTORY_NPZ) as z:
            arrays = {k: z[k] for k in z.files}
        fn(arrays)
        np.savez(path / TRAJECTORY_NPZ, **arrays)  # type: ignore[arg-type]

    return apply


def truncate(name: str, keep: float = 0.5) -> Callable[[Path], None]:
    def apply(path: Path) -> None:
        data = (path / name).read_bytes()
        (path / name).write_bytes(data[: int(len(data) * keep)])

    return apply


def remove(name: str) -> Callable[[Path], None]:
    return lambda path: (path / name).unlink()


def set_pose(name: str, value: Any) -> Callable[[Path], None]:
    def fn(doc: dict[str, Any]) -> None:
        doc["poses"][name] = value

    return edit_json(fn)


def scaled_rotation(doc: dict[str, Any]) -> None:
    doc["poses"]["cam_T_obj"][0][0] *= 1.1


def nan_pose(path: Path) -> None:
    doc = json.loads((path / SKILL_JSON).read_text())
    doc["poses"]["base_T_dgp"][1][3] = float("nan")
    (path / SKILL_JSON).write_text(json.dumps(doc))  # Python writes the NaN literal


def pickled_npz(path: Path) -> None:
    with np.load(path / TRAJECTORY_NPZ) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["q"] = np.array([object()] * 3, dtype=object)
    np.savez(path / TRAJECTORY_NPZ, **arrays)  # type: ignore[arg-type]


def non_monotonic(a: dict[str, np.ndarray]) -> None:
    a["t"][10] = a["t"][9]


def nan_q(a: dict[str, np.ndarray]) -> None:
    a["q"][3, 2] = np.nan


def non_rigid_traj(a: dict[str, np.ndarray]) -> None:
    a["base_T_tcp"][3, :3, :3] *= 2.0


def write_bytes(name: str, data: bytes) -> Callable[[Path], None]:
    return lambda path: (path / name).write_bytes(data)


def small_png(path: Path) -> None:
    cv2.imwrite(str(path / RF2_PNG), np.zeros((24, 32, 3), np.uint8))


def grey_png(path: Path) -> None:
    cv2.imwrite(str(path / RF1_PNG), np.zeros((48, 64), np.uint8))


CORRUPTIONS: dict[str, tuple[Callable[[Path], None], str]] = {
    "missing skill.json": (remove(SKILL_JSON), "missing skill.json"),
    "missing npz": (remove(TRAJECTORY_NPZ), "missing trajectory.npz"),
    "missing rf1": (remove(RF1_PNG), "missing rf1.png"),
    "missing rf2": (remove(RF2_PNG), "missing rf2.png"),
    "truncated json": (truncate(SKILL_JSON), "skill.json is not valid JSON"),
    "garbage json": (write_bytes(SKILL_JSON, b"{poses: oops"), "skill.json is not valid JSON"),
    "binary json": (write_bytes(SKILL_JSON, b"\xff\xfe\x00"), "skill.json is not UTF-8"),
    "json is a list": (write_bytes(SKILL_JSON, b"[1, 2]"), "top level must be an object"),
    "other schema": (edit_json(lambda d: d.update(schema="x")), "schema is 'x'"),
    "no version": (edit_json(lambda d: d.pop("schema_version")), "missing key 'schema_version'"),
    "future version": (
        edit_json(lambda d: d.update(schema_version=2)),
        "schema_version is 2, this tendtree",
    ),
    "missing pose": (
        edit_json(lambda d: d["poses"].pop("base_T_dfp")),
        "missing key 'poses.base_T_dfp'",
    ),
    "missing camera key": (edit_json(lambda d: d["camera"].pop("fx")), "'camera.fx'"),
    "bad focal length": (edit_json(lambda d: d["camera"].update(fx=-1.0)), "focal lengths"),
    "missing marker": (edit_json(lambda d: d.pop("marker")), "missing key 'marker'"),
    "marker id": (edit_json(lambda d: d["marker"].update(id=99)), "marker_id must be"),
    "missing metadata key": (
        edit_json(lambda d: d["metadata"].pop("robot")),
        "metadata lacks robot",
    ),
    "bad timestamp": (
        edit_json(lambda d: d["timestamps"].update(rf2="late")),
        "timestamps.rf2 must be",
    ),
    "non-rigid pose": (edit_json(scaled_rotation), "poses.cam_T_obj is not a rigid transform"),
    "nan pose": (nan_pose, "poses.base_T_dgp contains NaN"),
    "3x4 pose": (set_pose("tcp_T_cam", [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]), "must be 4x4"),
    "text pose": (set_pose("base_T_dvsp", "identity"), "poses.base_T_dvsp must be"),
    "corner count": (
        edit_json(lambda d: d["reference_features"]["rf2"].pop()),
        "rf2_corners must have shape",
    ),
    "npz missing q": (edit_npz(lambda a: a.pop("q")), r"missing array\(s\) q"),
    "npz q shape": (edit_npz(lambda a: a.update(q=a["q"][:, :5])), r"trajectory.q must have shape"),
    "npz t 2-D": (edit_npz(lambda a: a.update(t=a["t"][:, None])), r"trajectory.t must have shape"),
    "npz nan": (edit_npz(nan_q), "trajectory.q contains NaN"),
    "npz time order": (edit_npz(non_monotonic), r"t is not strictly increasing: t\[9\]"),
    "npz non-rigid": (edit_npz(non_rigid_traj), r"base_T_tcp\[3\] is not a rigid"),
    "npz truncated": (truncate(TRAJECTORY_NPZ), "trajectory.npz is not a readable npz"),
    "npz pickled": (pickled_npz, "trajectory.npz is not a readable npz"),
    "png garbage": (
        write_bytes(RF1_PNG, b"\x89PNG\r\n\x1a\n not really"),
        "rf1.png is not a readable",
    ),
    "png empty": (write_bytes(RF2_PNG, b""), "rf2.png is not a readable"),
    "png truncated": (truncate(RF1_PNG, 0.3), "rf1.png is not a readable"),
    "png size": (small_png, "rf2.png is 32x24 px but the intrinsics are 64x48"),
    "png grey": (grey_png, "rf1.png must be an 8-bit RGB"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_corruption_is_rejected_with_a_named_problem(
    case: str, saved: tuple[Path, TaughtSkill, np.ndarray, np.ndarray]
) -> None:
    path = saved[0]
    corrupt, message = CORRUPTIONS[case]
    load(path)  # intact before
    corrupt(path)
    with pytest.raises(ArtefactError, match=message):
        load(path)


def test_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(ArtefactError, match="no taught-skill directory"):
        load(tmp_path / "nowhere")


# --- construction checks -----------------------------------------------------------------------
def test_construction_validates_fields() -> None:
    skill, _, _ = make_skill()
    bad = np.eye(4)
    bad[2, 3] = np.nan
    for name in POSE_FIELDS:
        with pytest.raises(ArtefactError, match=f"{name} contains NaN"):
            dataclasses.replace(skill, **{name: bad})
    with pytest.raises(ArtefactError, match="metadata lacks teaching_method"):
        dataclasses.replace(skill, metadata={"robot": "ur5e", "tool": "cup", "cell": {}})
    with pytest.raises(ArtefactError, match="marker_side_m"):
        dataclasses.replace(skill, marker_side_m=-0.01)
    with pytest.raises(ArtefactError, match="not strictly increasing"):
        Trajectory(
            t=np.array([0.0, 1.0, 0.5]),
            q=np.zeros((3, 6)),
            base_T_tcp=np.repeat(np.eye(4)[None], 3, axis=0),
        )
    with pytest.raises(ArtefactError, match="empty"):
        Trajectory(t=np.zeros(0), q=np.zeros((0, 6)), base_T_tcp=np.zeros((0, 4, 4)))


def test_save_checks_images_before_writing(tmp_path: Path) -> None:
    skill, rf1, _ = make_skill()
    with pytest.raises(ArtefactError, match="rf2_image is 32x24 px"):
        save(skill, tmp_path / "a", rf1, np.zeros((24, 32, 3), np.uint8))
    with pytest.raises(ArtefactError, match="rf1_image must be an"):
        save(skill, tmp_path / "a", rf1.astype(np.float32), rf1)
    assert list(tmp_path.iterdir()) == []


# --- atomicity ---------------------------------------------------------------------------------
def unserialisable(skill: TaughtSkill) -> TaughtSkill:
    """Same skill with metadata json cannot write (fails after the npz and PNGs are written)."""
    return dataclasses.replace(skill, metadata={**skill.metadata, "cell": object()})


def test_failed_write_leaves_no_partial_directory(tmp_path: Path) -> None:
    skill, rf1, rf2 = make_skill()
    with pytest.raises(ArtefactError, match="cannot write skill.json"):
        save(unserialisable(skill), tmp_path / "skill", rf1, rf2)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_previous_artefact(
    saved: tuple[Path, TaughtSkill, np.ndarray, np.ndarray],
) -> None:
    path, skill, rf1, rf2 = saved
    newer, n1, n2 = make_skill(seed=3)
    with pytest.raises(ArtefactError, match="cannot write skill.json"):
        save(unserialisable(newer), path, n1, n2)
    assert [p.name for p in path.parent.iterdir()] == ["skill"]
    got, g1, _ = load(path)
    assert_same(got, skill)
    np.testing.assert_array_equal(g1, rf1)


def test_non_finite_timestamps_are_refused_at_construction() -> None:
    skill, _, _ = make_skill()
    with pytest.raises(ArtefactError, match="timestamps.rf2"):
        dataclasses.replace(skill, timestamps={"rf2": float("inf")})


def test_refuses_to_replace_an_unrelated_directory(tmp_path: Path) -> None:
    skill, rf1, rf2 = make_skill()
    victim = tmp_path / "photos"
    victim.mkdir()
    (victim / "holiday.jpg").write_bytes(b"precious")
    with pytest.raises(ArtefactError, match="refusing to replace"):
        save(skill, victim, rf1, rf2)
    assert (victim / "holiday.jpg").read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photos"]
    # an empty directory is fine
    empty = tmp_path / "empty"
    empty.mkdir()
    save(skill, empty, rf1, rf2)
    assert_same(load(empty)[0], skill)


# --- physical bounds (a file that breaks them is refused, naming the field) -------------------
def _far(a: dict[str, Any]) -> None:
    a["poses"]["base_T_dfp"][0][3] = 1e300


def _q_out_of_range(a: dict[str, np.ndarray]) -> None:
    a["q"][3, 2] = 4.0  # the elbow beyond ±π


def _q_contradicts_poses(a: dict[str, np.ndarray]) -> None:
    a["q"][10] += 0.3  # joints no longer give the recorded TCP pose


def _long_span(a: dict[str, np.ndarray]) -> None:
    a["t"][-1] = 1e12


BOUNDS: dict[str, tuple[Callable[[Path], None], str]] = {
    "dfp beyond reach": (edit_json(_far), r"base_T_dfp is 1e\+300 m from the robot base"),
    "focal 1e308": (edit_json(lambda d: d["camera"].update(fx=1e308)), r"camera\.fx = 1e\+308"),
    "cx far outside": (edit_json(lambda d: d["camera"].update(cx=1e6)), r"camera\.cx = "),
    "marker 1e300": (edit_json(lambda d: d["marker"].update(side_m=1e300)), "marker_side_m"),
    "marker 1e-300": (edit_json(lambda d: d["marker"].update(side_m=1e-300)), "marker_side_m"),
    "corner outside": (
        edit_json(lambda d: d["reference_features"]["rf1"][0].__setitem__(0, 1e9)),
        r"rf1_corners\[0\]",
    ),
    "timestamp 1e12": (edit_json(lambda d: d["timestamps"].update(rf2=1e12)), "timestamps.rf2"),
    "joint out of range": (edit_npz(_q_out_of_range), r"trajectory\.q\[3\]\[2\] = 4\.0"),
    "joints contradict poses": (
        edit_npz(_q_contradicts_poses),
        r"trajectory\.q\[\d+\] contradicts",
    ),
    "span 1e12 s": (edit_npz(_long_span), "trajectory spans"),
}


@pytest.mark.parametrize("name", list(BOUNDS))
def test_physically_impossible_contents_are_refused(saved, name: str) -> None:
    path = saved[0]
    corrupt, message = BOUNDS[name]
    corrupt(path)
    with pytest.raises(ArtefactError, match=message):
        load(path)


def test_a_trajectory_declaring_millions_of_samples_is_refused_unread(saved) -> None:
    import zipfile

    path = saved[0]
    header = {"descr": "<f8", "fortran_order": False, "shape": (2_000_000,)}
    npy = io.BytesIO()
    np.lib.format.write_array_header_1_0(npy, header)
    npy.write(b"\0" * 64)  # far fewer bytes than declared: never read
    with zipfile.ZipFile(path / TRAJECTORY_NPZ, "w") as z:
        z.writestr("t.npy", npy.getvalue())
    with pytest.raises(ArtefactError, match="declares 2000000 samples"):
        load(path)


def test_deeply_nested_json_is_refused(saved) -> None:
    path = saved[0]
    (path / SKILL_JSON).write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ArtefactError, match=SKILL_JSON):
        load(path)


# --- saving never loses the previous artefact ----------------------------------------------------
def test_an_interrupt_between_the_two_renames_keeps_the_old_skill(tmp_path, monkeypatch) -> None:
    from tendtree.skills import atomic_dir

    target = tmp_path / "skill"
    old, rf1, rf2 = make_skill(1)
    save(old, target, rf1, rf2)
    monkeypatch.setattr(atomic_dir, "_RENAMEAT2", None)  # the two-rename path
    real_rename = os.rename
    calls: list[str] = []

    def rename(a: Any, b: Any) -> None:
        calls.append(str(b))
        if len(calls) == 2:  # the new directory's rename into place: Ctrl-C arrives here
            raise KeyboardInterrupt
        real_rename(a, b)

    monkeypatch.setattr(os, "rename", rename)
    new, rf1b, rf2b = make_skill(2)
    with pytest.raises(KeyboardInterrupt):
        save(new, target, rf1b, rf2b)
    monkeypatch.setattr(os, "rename", real_rename)
    assert_same(load(target)[0], old)
    assert not atomic_dir.hidden(target, "old") and not atomic_dir.hidden(target, "tmp")


def test_the_exchange_replaces_in_one_step(tmp_path) -> None:
    from tendtree.skills import atomic_dir

    if atomic_dir._RENAMEAT2 is None:
        pytest.skip("renameat2 is not available in this C library (the two-rename path is tested)")
    target = tmp_path / "skill"
    save(*_args(make_skill(1), target))
    new = make_skill(2)
    save(*_args(new, target))
    assert_same(load(target)[0], new[0])
    assert not list(tmp_path.glob(".skill.*"))


def test_what_a_killed_save_left_is_recovered(tmp_path) -> None:
    from tendtree.skills import atomic_dir

    target = tmp_path / "skill"
    old = make_skill(1)
    save(*_args(old, target))
    # SIGKILL between the renames: the old skill sits in .skill.old-*, the target is gone
    os.rename(target, tmp_path / ".skill.old-0123456789ab")
    stale = tmp_path / ".skill.tmp-ba9876543210"
    stale.mkdir()
    os.utime(stale, (0, 0))  # written long ago: a crashed save, not one in progress
    assert_same(load(target)[0], old[0])  # restored, nothing lost
    save(*_args(make_skill(2), target))
    assert not atomic_dir.hidden(target, "old") and not stale.exists()


def _args(made: tuple[TaughtSkill, np.ndarray, np.ndarray], target: Path) -> tuple[Any, ...]:
    skill, rf1, rf2 = made
    return skill, target, rf1, rf2
