"""Pinocchio kinematics against the DH golden values, MuJoCo and finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from tendtree.sim.cell import SimCell
from tendtree.skills import ur5e
from tendtree.skills.errors import KinematicsError
from tendtree.skills.kinematics import BoxObstacle, Capsule, Kinematics
from tendtree.skills.transforms import exp6, log6, make_T


@pytest.fixture(scope="module")
def cell():
    return SimCell()


@pytest.fixture(scope="module")
def kin(cell):
    g = cell.geometry
    return Kinematics(g.flange_T_tcp, g.tool_capsules, g.obstacles)


def random_q(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, size=(n, 6))


def test_dh_golden_values():
    # UR's published DH table: q = 0 and the home pose (flange frame, controller base frame)
    np.testing.assert_allclose(
        ur5e.dh_fk(np.zeros(6))[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9
    )
    T = ur5e.dh_fk(ur5e.HOME_Q)
    np.testing.assert_allclose(T[:3, 3], [-0.1333, 0.4919, 0.4879], atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)  # flange z points straight down


def test_fk_matches_dh_and_mujoco(cell, kin):
    m = cell.model
    d = mujoco.MjData(m)
    qadr = [m.jnt_qposadr[m.joint(n).id] for n in ur5e.JOINT_NAMES]
    s_fl, s_tcp = m.site("flange").id, m.site("tcp").id
    for q in random_q(200):
        T_fl = kin.fk(q, "flange")
        np.testing.assert_allclose(T_fl, ur5e.dh_fk(q), atol=1e-9)
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(T_fl[:3, 3], d.site_xpos[s_fl], atol=1e-9)
        np.testing.assert_allclose(T_fl[:3, :3], d.site_xmat[s_fl].reshape(3, 3), atol=1e-9)
        T = kin.fk(q)
        np.testing.assert_allclose(T[:3, 3], d.site_xpos[s_tcp], atol=1e-9)


def test_jacobian_matches_mujoco_and_finite_differences(cell, kin):
    m = cell.model
    d = mujoco.MjData(m)
    qadr = [m.jnt_qposadr[m.joint(n).id] for n in ur5e.JOINT_NAMES]
    dadr = [m.jnt_dofadr[m.joint(n).id] for n in ur5e.JOINT_NAMES]
    s_tcp = m.site("tcp").id
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    eps = 1e-6
    for q in random_q(50, seed=1):
        J = kin.jacobian(q)
        d.qpos[qadr] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, jp, jr, s_tcp)
        np.testing.assert_allclose(J[:3], jp[:, dadr], atol=1e-9)
        np.testing.assert_allclose(J[3:], jr[:, dadr], atol=1e-9)
        T0 = kin.fk(q)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = eps
            T1 = kin.fk(q + dq)
            v = (T1[:3, 3] - T0[:3, 3]) / eps
            w = T0[:3, :3] @ log6(np.linalg.inv(T0) @ T1)[3:] / eps
            np.testing.assert_allclose(J[:3, i], v, atol=2e-6)
            np.testing.assert_allclose(J[3:, i], w, atol=2e-6)


def test_ik_round_trip(kin):
    rng = np.random.default_rng(3)
    for _ in range(30):
        q = ur5e.HOME_Q + rng.uniform(-0.5, 0.5, 6)
        target = kin.fk(q)
        seed = q + rng.uniform(-0.05, 0.05, 6)
        sol = kin.ik(target, seed)
        T = kin.fk(sol)
        assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 1e-5
        assert np.linalg.norm(log6(np.linalg.inv(T) @ target)[3:]) < 1e-4


def test_ik_unreachable_raises(kin):
    far = make_T(p=[2.0, 0.0, 0.5])
    with pytest.raises(KinematicsError, match="did not converge"):
        kin.ik(far, ur5e.HOME_Q)


def test_collision_set_against_obstacles():
    # a box directly under the home TCP: home is free, lowering the tool into it is not
    k0 = Kinematics(make_T(p=[0, 0, 0.065]))
    tcp = k0.fk(ur5e.HOME_Q)
    box = BoxObstacle("block", make_T(p=tcp[:3, 3] - [0, 0, 0.15]), (0.05, 0.05, 0.05))
    cup = Capsule("cup", (0, 0, 0), (0, 0, 0.065), 0.01)
    kin = Kinematics(make_T(p=[0, 0, 0.065]), tool_capsules=[cup], obstacles=[box])
    assert kin.admissible(ur5e.HOME_Q)
    d0, pair = kin.min_distance(ur5e.HOME_Q)
    # box top 0.10 below the TCP, the cup's capsule reaches 0.01 beyond it
    assert d0 == pytest.approx(0.09, abs=1e-6) and pair == "cup~block"
    into = kin.ik(tcp @ exp6(np.r_[0, 0, 0.12, 0, 0, 0]), ur5e.HOME_Q)
    assert kin.in_collision(into)
    assert not kin.admissible(into)
    q_bad = ur5e.HOME_Q.copy()
    q_bad[2] = 3.5  # elbow beyond ±pi
    assert not kin.within_limits(q_bad)


def test_dls_equals_the_damped_least_squares_formula_bit_for_bit(kin):
    """dls solves (J Jᵀ + λ²I) x = twist with numpy's LAPACK call directly: the same bits as
    ``np.linalg.solve``, and for λ = 0 the checked solve itself (a singular J raises)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        q = ur5e.HOME_Q + rng.uniform(-1.0, 1.0, 6)
        twist = rng.normal(0.0, 0.05, 6)
        for damping in (1e-3, 1e-4, 0.0):
            J = kin.jacobian(q)
            expected = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), twist)
            assert np.array_equal(kin.dls(q, twist, damping), expected)
    singular = np.zeros(6)  # q = 0: shoulder, elbow and wrist in line (a singular Jacobian)
    with pytest.raises(np.linalg.LinAlgError):
        kin.dls(singular, np.ones(6), 0.0)


def test_within_limits_decides_as_the_array_comparison(kin):
    rng = np.random.default_rng(4)
    span = np.r_[kin.q_min, kin.q_max]
    for _ in range(3000):
        q = rng.uniform(1.1 * kin.q_min, 1.1 * kin.q_max)
        q[rng.random(6) < 0.2] = rng.choice(span)  # exactly on a limit
        margin = float(rng.choice([0.0, 0.05, 1.0]))
        expected = bool(np.all(q >= kin.q_min + margin) and np.all(q <= kin.q_max - margin))
        assert kin.within_limits(q, margin) is expected
    assert not kin.within_limits(np.full(6, np.nan))
    many = rng.uniform(kin.q_min, kin.q_max, (4, 6))  # a batch keeps the array form
    assert kin.within_limits(many) and not kin.within_limits(many * 2.0)


def test_pose_and_jacobian_is_fk_and_jacobian_from_one_pass(kin):
    rng = np.random.default_rng(8)
    previous = None
    for q in rng.uniform(-np.pi, np.pi, (500, 6)):
        for frame in ("tcp", "flange"):
            T, J = kin.pose_and_jacobian(q, frame)
            assert np.array_equal(T, kin.fk(q, frame))
            assert np.array_equal(J, kin.jacobian(q, frame))
            if previous is not None:  # fresh arrays, not views of pinocchio's data
                assert not np.shares_memory(J, previous[1])
                assert not np.shares_memory(T, previous[0])
            previous = (T, J)
        twist = rng.normal(0.0, 0.05, 6)
        T, J = kin.pose_and_jacobian(q)
        assert np.array_equal(kin.dls(q, twist, 1e-3, J), kin.dls(q, twist, 1e-3))


def test_the_pose_error_equals_its_array_form_bit_for_bit(kin):
    rng = np.random.default_rng(11)
    for _ in range(500):
        q = ur5e.HOME_Q + rng.uniform(-1.0, 1.0, 6)
        T, target = kin.fk(q), kin.fk(q + rng.normal(0.0, 0.05, 6))
        rotation = pin.log3(target[:3, :3] @ T[:3, :3].T)
        expected = np.concatenate([target[:3, 3] - T[:3, 3], rotation])
        assert np.array_equal(kin._pose_error_world(T, target), expected)
