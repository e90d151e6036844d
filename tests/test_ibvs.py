"""IBVS: interaction matrix, gain, convergence of the law, camera-to-TCP twist, constrained step."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills import ur5e
from tendtree.skills.config_io import from_dict
from tendtree.skills.errors import ConfigError, SensorError
from tendtree.skills.ibvs import (
    AdaptiveGain,
    IbvsConfig,
    IbvsController,
    InteractionMatrixType,
    camera_to_tcp_twist,
    constrained_joint_step,
    interaction_matrix,
    point_depths,
)
from tendtree.skills.kinematics import BoxObstacle, Capsule, Kinematics
from tendtree.skills.markers import marker_object_points, project_points
from tendtree.skills.transforms import (
    R_to_rotvec,
    exp6,
    inv_T,
    log6,
    make_T,
    pose_error,
    rot_x,
    rot_y,
    rot_z,
)

DT = 1.0 / 30.0  # camera period [s]
FY = 240.0 / np.tan(np.radians(21.0))  # 640x480, fovy 42 deg
K = np.array([[FY, 0.0, 319.5], [0.0, FY, 239.5], [0.0, 0.0, 1.0]])


def pose(t: tuple[float, float, float], rx: float, ry: float, rz: float) -> np.ndarray:
    """cam_T_obj from a translation [m] and XYZ Euler angles [deg] (ViSP's vpHomogeneousMatrix)."""
    R = rot_x(np.radians(rx)) @ rot_y(np.radians(ry)) @ rot_z(np.radians(rz))
    return make_T(R, np.array(t))


def in_cam(cam_T_obj: np.ndarray, obj_pts: np.ndarray) -> np.ndarray:
    return (cam_T_obj[:3, :3] @ obj_pts.T).T + cam_T_obj[:3, 3]


# --- interaction matrix ------------------------------------------------------------------------
def test_interaction_matrix_golden_point_on_axis() -> None:
    L = interaction_matrix(np.zeros((1, 2)), np.array([2.0]))
    np.testing.assert_array_equal(
        L, [[-0.5, 0.0, 0.0, 0.0, -1.0, 0.0], [0.0, -0.5, 0.0, 1.0, 0.0, 0.0]]
    )


def test_interaction_matrix_matches_finite_differences_of_the_projection() -> None:
    rng = np.random.default_rng(1)
    P = np.column_stack([rng.uniform(-0.3, 0.3, (10, 2)), rng.uniform(0.3, 1.5, 10)])
    xy = P[:, :2] / P[:, 2:]
    L = interaction_matrix(xy, P[:, 2])
    assert L.shape == (20, 6)
    h = 1e-6
    for _ in range(5):
        xi = rng.normal(size=6)  # camera twist in the camera frame

        def seen(step: float, xi: np.ndarray = xi) -> np.ndarray:
            # the camera moves by exp6(xi·step): points are then at inv(T)·P in its frame
            Pn = in_cam(inv_T(exp6(xi * step)), P)
            return (Pn[:, :2] / Pn[:, 2:]).ravel()

        fd = (seen(h) - seen(-h)) / (2 * h)
        np.testing.assert_allclose(L @ xi, fd, rtol=0, atol=1e-7)


def test_interaction_matrix_rejects_bad_depths() -> None:
    with pytest.raises(SensorError, match="positive"):
        interaction_matrix(np.zeros((2, 2)), np.array([1.0, 0.0]))
    with pytest.raises(SensorError, match=r"\(2,\)"):
        interaction_matrix(np.zeros((2, 2)), np.array([1.0, 1.0, 1.0]))


def test_point_depths_from_a_marker_pose() -> None:
    cam_T_marker = pose((0.01, 0.02, 0.15), 180 + 20, 0, 0)
    obj = marker_object_points(0.02)
    np.testing.assert_allclose(point_depths(cam_T_marker, obj), in_cam(cam_T_marker, obj)[:, 2])


# --- gain --------------------------------------------------------------------------------------
def test_adaptive_gain_limits_and_slope() -> None:
    g = AdaptiveGain(gain_zero=1.5, gain_inf=0.4, gain_slope=30.0)
    assert g(0.0) == pytest.approx(1.5, abs=1e-12)
    assert g(10.0) == pytest.approx(0.4, abs=1e-12)
    h = 1e-7
    assert (g(h) - g(0.0)) / h == pytest.approx(-30.0, rel=1e-4)
    # a vector is measured by its infinity norm
    assert g(np.array([0.01, -0.03, 0.02])) == pytest.approx(g(0.03), abs=1e-15)
    assert 0.4 < g(0.03) < 1.5
    assert AdaptiveGain.constant(0.5)(123.0) == 0.5


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gain_zero": 0.2, "gain_inf": 0.4}, "gain_zero"),
        ({"gain_inf": 0.0}, "gain_inf"),
        ({"gain_slope": -1.0}, "gain_slope"),
        ({"gain_zero": float("nan")}, "gain_zero"),
    ],
)
def test_adaptive_gain_validated(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        AdaptiveGain(**kwargs)


def test_config_validated_and_strings_accepted() -> None:
    assert IbvsConfig(interaction="mean").interaction is InteractionMatrixType.MEAN  # type: ignore[arg-type]
    from_toml = from_dict(IbvsConfig, {"interaction": "desired", "gain_zero": 2.0})
    assert from_toml.interaction is InteractionMatrixType.DESIRED and from_toml.gain()(0.0) == 2.0
    with pytest.raises(ConfigError, match="interaction = 'sideways' is not one of"):
        IbvsConfig(interaction="sideways")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="max_linear_speed"):
        IbvsConfig(max_linear_speed=0.0)
    with pytest.raises(ConfigError, match="gain_zero"):
        IbvsConfig(gain_zero=0.1, gain_inf=0.4)


# --- the law -----------------------------------------------------------------------------------
H_TUT = 0.1  # ViSP tutorial: a 0.2 m square
TUTORIAL = (
    np.array([[-H_TUT, -H_TUT, 0], [H_TUT, -H_TUT, 0], [H_TUT, H_TUT, 0], [-H_TUT, H_TUT, 0]]),
    pose((0.0, 0.0, 0.75), 0, 0, 0),
    pose((0.15, -0.1, 1.0), 10, -10, 50),
)
CELL = (  # the cell: a 13 mm marker seen from 12 cm, start 3 cm off and turned 10/15/30 deg
    marker_object_points(0.013),
    pose((0.0, 0.0, 0.12), 180, 0, 0),
    pose((0.02, -0.015, 0.15), 190, -15, 30),
)


def servo(
    obj: np.ndarray,
    cd_T_o: np.ndarray,
    c_T_o: np.ndarray,
    config: IbvsConfig,
    z_scale: float,
    n_max: int,
) -> tuple[int | None, np.ndarray, list[float]]:
    """Integrate the camera pose with the commanded twist at the camera rate until < 0.5 px RMS.

    Returns the iteration of convergence (None if none), the final o_T_c and the RMS history.
    """
    ctl = IbvsController(config)
    o_T_c = inv_T(c_T_o)
    s_star = project_points(K, in_cam(cd_T_o, obj))
    z_star = point_depths(cd_T_o, obj) * z_scale
    history: list[float] = []
    for k in range(n_max):
        c_T_o = inv_T(o_T_c)
        s = project_points(K, in_cam(c_T_o, obj))
        z = point_depths(c_T_o, obj) * z_scale
        r = ctl.compute(s, s_star, z, K, k * DT, Z_star=z_star)
        history.append(r.rms_px)
        assert np.linalg.norm(r.twist[:3]) <= config.max_linear_speed + 1e-12
        assert np.linalg.norm(r.twist[3:]) <= config.max_angular_speed + 1e-12
        if r.rms_px < 0.5:
            return k, o_T_c, history
        o_T_c = o_T_c @ exp6(r.twist * DT)
    return None, o_T_c, history


# measured: 177-339 iterations over these 18 cases; the bound leaves ~20 % margin
MAX_ITERATIONS = 400


@pytest.mark.parametrize("kind", ["current", "desired", "mean"])
@pytest.mark.parametrize("z_scale", [1.0, 0.7, 1.3])
@pytest.mark.parametrize(
    ("scene", "max_mm"), [(TUTORIAL, 2.5), (CELL, 0.5)], ids=["tutorial", "cell"]
)
def test_law_converges_from_a_perturbed_start(
    scene: tuple[np.ndarray, np.ndarray, np.ndarray], max_mm: float, kind: str, z_scale: float
) -> None:
    obj, cd_T_o, c_T_o = scene
    s0 = project_points(K, in_cam(c_T_o, obj))
    s_star = project_points(K, in_cam(cd_T_o, obj))
    assert np.sqrt(np.mean(np.sum((s0 - s_star) ** 2, axis=1))) > 100.0  # a real perturbation
    config = IbvsConfig(interaction=kind)  # type: ignore[arg-type]
    k, o_T_c, history = servo(obj, cd_T_o, c_T_o, config, z_scale, MAX_ITERATIONS)
    assert k is not None, (
        f"no convergence in {MAX_ITERATIONS} iterations (last {history[-1]:.2f} px)"
    )
    dp, ang = pose_error(o_T_c, inv_T(cd_T_o))
    assert dp < max_mm * 1e-3, f"final position error {dp * 1e3:.2f} mm"
    assert np.degrees(ang) < 0.3
    # the error keeps falling: no oscillation at the end
    assert all(b < a for a, b in zip(history[-30:-1], history[-29:], strict=True))


def test_error_decays_exponentially_with_a_perfect_model() -> None:
    obj, cd_T_o, _ = CELL
    lam = 1.0
    c_T_o = cd_T_o @ exp6(np.array([0.001, -0.0005, 0.001, 0.005, -0.004, 0.008]))
    ctl = IbvsController(IbvsConfig(gain_zero=lam, gain_inf=lam, gain_slope=0.0))
    s_star = project_points(K, in_cam(cd_T_o, obj))
    o_T_c = inv_T(c_T_o)
    norms = []
    for k in range(60):
        c_T_o = inv_T(o_T_c)
        r = ctl.compute(
            project_points(K, in_cam(c_T_o, obj)), s_star, point_depths(c_T_o, obj), K, k * DT
        )
        norms.append(float(np.linalg.norm(r.error)))
        o_T_c = o_T_c @ exp6(r.twist * DT)
    ratios = np.array(norms[1:]) / np.array(norms[:-1])
    np.testing.assert_allclose(ratios[20:], np.exp(-lam * DT), rtol=2e-3)


def test_smooth_start_begins_at_zero_and_joins_the_plain_law() -> None:
    obj, cd_T_o, c_T_o = CELL
    s = project_points(K, in_cam(c_T_o, obj))
    s_star = project_points(K, in_cam(cd_T_o, obj))
    z = point_depths(c_T_o, obj)
    smooth = IbvsController(IbvsConfig(smooth_start_mu=4.0, max_linear_speed=5.0))
    plain = IbvsController(IbvsConfig(max_linear_speed=5.0))
    assert np.linalg.norm(smooth.compute(s, s_star, z, K, 10.0).twist) < 1e-15
    v_plain = plain.compute(s, s_star, z, K, 0.0).twist
    half = smooth.compute(s, s_star, z, K, 10.0 + np.log(2.0) / 4.0).twist
    np.testing.assert_allclose(half, 0.5 * v_plain, atol=1e-12)
    late = smooth.compute(s, s_star, z, K, 20.0).twist
    np.testing.assert_allclose(late, v_plain, atol=1e-15 + 1e-8 * np.linalg.norm(v_plain))
    smooth.reset()
    assert np.linalg.norm(smooth.compute(s, s_star, z, K, 30.0).twist) < 1e-15


def test_speed_limits_scale_the_twist_and_keep_its_direction() -> None:
    obj, cd_T_o, c_T_o = TUTORIAL
    s = project_points(K, in_cam(c_T_o, obj))
    s_star = project_points(K, in_cam(cd_T_o, obj))
    z = point_depths(c_T_o, obj)
    free = IbvsController(IbvsConfig(max_linear_speed=5.0, max_angular_speed=10.0))
    capped = IbvsController(IbvsConfig(max_linear_speed=0.01, max_angular_speed=0.02))
    rf, rc = free.compute(s, s_star, z, K, 0.0), capped.compute(s, s_star, z, K, 0.0)
    assert not rf.speed_scaled and rc.speed_scaled
    assert max(np.linalg.norm(rc.twist[:3]) / 0.01, np.linalg.norm(rc.twist[3:]) / 0.02) == (
        pytest.approx(1.0, abs=1e-12)
    )
    cos = rf.twist @ rc.twist / (np.linalg.norm(rf.twist) * np.linalg.norm(rc.twist))
    assert cos == pytest.approx(1.0, abs=1e-12)
    assert rc.rms_px == rf.rms_px > 100.0


def late_servo(n_late: int, compensate: bool, n: int = 90) -> list[float]:
    """A constant-gain law (λ = 8 1/s, λT = 0.27) servoing on features ``n_late`` frames old;
    ``compensate``: the error predicted over the camera's motion since their exposure. The RMS
    error [px] of the camera's *current* view at every frame."""
    obj, cd_T_o, _ = CELL
    c_T_o = cd_T_o @ exp6(np.array([0.004, -0.003, 0.002, 0.02, -0.015, 0.03]))
    ctl = IbvsController(IbvsConfig(gain_zero=8.0, gain_inf=8.0, gain_slope=0.0))
    s_star = project_points(K, in_cam(cd_T_o, obj))
    poses = [inv_T(c_T_o)]  # o_T_c at every frame
    now = []
    for k in range(n):
        seen = inv_T(poses[max(0, k - n_late)])  # the frame exposed n_late periods ago
        since = np.zeros(6)
        if compensate:
            since = log6(inv_T(poses[max(0, k - n_late)]) @ poses[k])
        r = ctl.compute(
            project_points(K, in_cam(seen, obj)),
            s_star,
            point_depths(seen, obj),
            K,
            k * DT,
            camera_since=since if compensate else None,
        )
        c_now = inv_T(poses[k])
        err = project_points(K, in_cam(c_now, obj)) - s_star
        now.append(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))))
        poses.append(poses[k] @ exp6(r.twist * DT))
    return now


def test_a_late_camera_compensated_servos_like_a_prompt_one() -> None:
    prompt, late, compensated = late_servo(0, False), late_servo(3, False), late_servo(3, True)
    assert prompt[0] > 20.0
    # uncompensated, the 0.1 s delay (λτ = 0.8) overshoots and rings: the error grows back
    assert max(late[5:]) > 5.0 * min(late[:5])
    assert late[40] > 100.0 * compensated[40]
    # predicted over the camera's own motion since the exposure, the late loop decays as the
    # prompt one does (the camera is known to have rested before the first frame)
    assert all(b < a for a, b in zip(compensated[:40], compensated[1:41], strict=True))
    np.testing.assert_allclose(compensated[:40], prompt[:40], rtol=0.1)


def test_compute_rejects_bad_features() -> None:
    ctl = IbvsController()
    with pytest.raises(SensorError, match="at least 3"):
        ctl.compute(np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2), K, 0.0)
    with pytest.raises(SensorError, match="matching"):
        ctl.compute(np.zeros((4, 2)), np.zeros((3, 2)), np.ones(4), K, 0.0)
    bad = np.zeros((4, 2))
    bad[0, 0] = np.nan
    with pytest.raises(SensorError, match="NaN"):
        ctl.compute(bad, np.zeros((4, 2)), np.ones(4), K, 0.0)
    good = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    with pytest.raises(SensorError, match="camera_since"):
        ctl.compute(good, good + 1.0, np.ones(4), K, 0.0, camera_since=np.full(6, np.inf))


# --- camera twist to TCP twist -----------------------------------------------------------------
def test_camera_to_tcp_twist_golden() -> None:
    # camera 0.1 m along the TCP x axis, spinning about its own z: the TCP circles it
    v = camera_to_tcp_twist(
        make_T(p=np.array([0.1, 0.0, 0.0])), np.eye(4), np.array([0, 0, 0, 0, 0, 1.0])
    )
    np.testing.assert_allclose(v, [0.0, -0.1, 0.0, 0.0, 0.0, 1.0], atol=1e-15)


def test_camera_to_tcp_twist_matches_finite_differences() -> None:
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(10):
        tcp_T_cam = exp6(rng.normal(scale=[0.1, 0.1, 0.1, 1, 1, 1]))
        base_T_tcp = exp6(rng.normal(scale=[0.5, 0.5, 0.5, 2, 2, 2]))
        v_cam = rng.normal(size=6)

        def tcp_at(
            step: float,
            v_cam: np.ndarray = v_cam,
            tcp_T_cam: np.ndarray = tcp_T_cam,
            base_T_tcp: np.ndarray = base_T_tcp,
        ) -> np.ndarray:
            base_T_cam = base_T_tcp @ tcp_T_cam @ exp6(v_cam * step)
            return base_T_cam @ inv_T(tcp_T_cam)

        Tp, Tm = tcp_at(h), tcp_at(-h)
        v_fd = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w_fd = R_to_rotvec(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
        got = camera_to_tcp_twist(tcp_T_cam, base_T_tcp, v_cam)
        np.testing.assert_allclose(got, np.concatenate([v_fd, w_fd]), atol=1e-7)


# --- constrained joint step --------------------------------------------------------------------
FLANGE_T_TCP = make_T(p=np.array([0.0, 0.0, 0.1]))
CUP = Capsule("cup", (0.0, 0.0, 0.02), (0.0, 0.0, 0.1), 0.02)


@pytest.fixture(scope="module")
def kin_free() -> Kinematics:
    return Kinematics(flange_T_tcp=FLANGE_T_TCP, tool_capsules=[CUP])


@pytest.fixture(scope="module")
def kin_box() -> Kinematics:
    """A table box whose top is 8 mm below the cup's lowest point at the home pose."""
    probe = Kinematics(flange_T_tcp=FLANGE_T_TCP)
    tcp = probe.fk(ur5e.HOME_Q)[:3, 3]
    top = tcp[2] - CUP.radius - 0.008
    box = BoxObstacle("table", make_T(p=np.array([tcp[0], tcp[1], top - 0.05])), (0.2, 0.2, 0.05))
    return Kinematics(flange_T_tcp=FLANGE_T_TCP, tool_capsules=[CUP], obstacles=[box])


def test_free_twist_is_followed(kin_free: Kinematics) -> None:
    q = ur5e.HOME_Q.copy()
    twist = np.array([0.05, -0.03, 0.02, 0.0, 0.0, 0.2])
    q_next, qd, info = constrained_joint_step(kin_free, q, twist, DT)
    assert info.fraction == 1.0 and info.bounds == () and not info.held
    np.testing.assert_allclose(q_next, q + DT * qd, atol=1e-15)
    realised = kin_free.jacobian(q) @ qd
    assert np.linalg.norm(realised - twist) < 1e-3 * np.linalg.norm(twist)
    dp, _ = pose_error(kin_free.fk(q_next), kin_free.fk(q))
    assert dp == pytest.approx(DT * np.linalg.norm(twist[:3]), rel=0.02)


def test_joint_limit_is_never_crossed(kin_free: Kinematics) -> None:
    margin = 0.05
    q = ur5e.HOME_Q.copy()
    q[5] = kin_free.q_max[5] - margin - 0.02
    z_tool = kin_free.fk(q)[:3, 2]
    twist = np.concatenate([np.zeros(3), 1.0 * z_tool])  # turns wrist 3 towards its upper limit
    q1, qd1, info = constrained_joint_step(kin_free, q, twist, DT, limit_margin=margin)
    assert qd1[5] > 0.0
    assert info.fraction == 0.5 and info.joint_limit and info.limiting_joints == (5,)
    assert q1[5] <= kin_free.q_max[5] - margin
    q2, qd2, info2 = constrained_joint_step(kin_free, q1, twist, DT, limit_margin=margin)
    assert info2.held and "joint_limit" in info2.bounds
    np.testing.assert_array_equal(q2, q1)
    np.testing.assert_array_equal(qd2, np.zeros(6))
    # turning back is allowed at once
    q3, _, info3 = constrained_joint_step(kin_free, q2, -twist, DT, limit_margin=margin)
    assert info3.fraction == 1.0 and q3[5] < q2[5]


def test_inside_the_margin_band_only_moves_away_from_the_bound(kin_free: Kinematics) -> None:
    q = ur5e.HOME_Q.copy()
    q[5] = kin_free.q_max[5] - 0.01  # started inside the 0.05 rad band
    twist = np.concatenate([np.zeros(3), kin_free.fk(q)[:3, 2]])
    _, _, towards = constrained_joint_step(kin_free, q, twist, DT, limit_margin=0.05)
    assert towards.held
    q_away, _, away = constrained_joint_step(kin_free, q, -twist, DT, limit_margin=0.05)
    assert away.fraction == 1.0 and q_away[5] < q[5]


def test_tool_never_enters_the_box(kin_box: Kinematics) -> None:
    q = ur5e.HOME_Q.copy()
    assert kin_box.admissible(q)
    d0 = kin_box.min_distance(q)[0]
    assert d0 == pytest.approx(0.008, abs=1e-4)
    down = np.array([0.0, 0.0, -0.3, 0.0, 0.0, 0.0])  # 10 mm per step, more than the gap
    q1, _, info = constrained_joint_step(kin_box, q, down, DT)
    assert info.collision and "cup" in info.collision_pair and "table" in info.collision_pair
    assert info.fraction == 0.25  # 10 and 5 mm refused, 2.5 mm leaves 5.5 mm > 5 mm margin
    assert kin_box.admissible(q1) and info.min_distance >= kin_box.safety_margin
    for _ in range(20):
        q1, _, info = constrained_joint_step(kin_box, q1, down, DT)
        assert kin_box.admissible(q1)
        assert kin_box.min_distance(q1)[0] >= kin_box.safety_margin
    assert info.held and info.bounds == ("collision",)
    # a sideways twist at the blocked pose is still followed in full
    side = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    q2, _, info = constrained_joint_step(kin_box, q1, side, DT)
    assert info.fraction == 1.0 and kin_box.admissible(q2)
    assert kin_box.fk(q2)[0, 3] - kin_box.fk(q1)[0, 3] == pytest.approx(0.05 * DT, rel=0.02)


def test_velocity_is_scaled_into_the_limits(kin_free: Kinematics) -> None:
    q = ur5e.HOME_Q.copy()
    twist = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, qd, info = constrained_joint_step(kin_free, q, twist, 0.002, qd_scale=0.5)
    assert info.velocity_scaled and "velocity" in info.bounds
    assert np.max(np.abs(qd)) == pytest.approx(0.5 * np.pi, rel=1e-9)
    qd_raw = kin_free.dls(q, twist, 1e-2)
    cos = qd @ qd_raw / (np.linalg.norm(qd) * np.linalg.norm(qd_raw))
    assert cos == pytest.approx(1.0, abs=1e-12)


def test_random_sweep_never_leaves_the_admissible_set(kin_box: Kinematics) -> None:
    rng = np.random.default_rng(11)
    margin = 0.05
    # start near the table, and near the limits of wrists 2 and 3
    near_limits = ur5e.HOME_Q.copy()
    near_limits[4] = kin_box.q_min[4] + margin + 0.05
    near_limits[5] = kin_box.q_max[5] - margin - 0.05
    events = {"collision": 0, "joint_limit": 0, "velocity": 0}
    for q0 in (ur5e.HOME_Q, near_limits):
        q = q0.copy()
        assert kin_box.admissible(q)
        for _ in range(300):
            twist = rng.normal(scale=[0.3, 0.3, 0.3, 1.5, 1.5, 1.5])
            twist[2] -= 0.2  # biased towards the table
            q, qd, info = constrained_joint_step(kin_box, q, twist, DT, limit_margin=margin)
            assert kin_box.admissible(q) and kin_box.within_limits(q, margin)
            assert np.all(np.abs(qd) <= kin_box.qd_max + 1e-12)
            for name in info.bounds:
                events[name] += 1
    # the sweep met every constraint many times
    assert min(events.values()) >= 10, events


def test_step_arguments_validated(kin_free: Kinematics) -> None:
    with pytest.raises(ConfigError, match="dt"):
        constrained_joint_step(kin_free, ur5e.HOME_Q, np.zeros(6), 0.0)
    with pytest.raises(ConfigError, match="qd_scale"):
        constrained_joint_step(kin_free, ur5e.HOME_Q, np.zeros(6), DT, qd_scale=1.5)
    with pytest.raises(ConfigError, match=r"\(6,\)"):
        constrained_joint_step(kin_free, ur5e.HOME_Q, np.zeros(3), DT)
