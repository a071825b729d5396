"""LWR kinematics: FK against hand-computed poses, Jacobian, IK round trips and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware_adapters.robots.lwr import LWRKinematics

D1, D3, D5, D7, TCP = 0.3105, 0.40, 0.39, 0.078, 0.16
REACH_UP = D1 + D3 + D5 + D7 + TCP


def rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_y(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def q_with(i: int, value: float) -> np.ndarray:
    q = np.zeros(7)
    q[i] = value
    return q


def random_q(kin: LWRKinematics, n: int, seed: int) -> np.ndarray:
    qmax = np.asarray(kin.q_max)
    return np.random.default_rng(seed).uniform(-qmax, qmax, size=(n, 7))


def test_zero_pose_points_straight_up(kin):
    T = kin.fk(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0, 0, REACH_UP], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    P = kin.joint_positions(np.zeros(7))
    expected = np.array(
        [[0, 0, z] for z in (0.0, D1, D1, D1 + D3, D1 + D3, D1 + D3 + D5, D1 + D3 + D5, D1 + D3 + D5 + D7)]
    )
    np.testing.assert_allclose(P, expected, atol=1e-12)


@pytest.mark.parametrize("joint", [0, 2, 4, 6])
def test_vertical_joints_only_turn_the_hand_at_zero_pose(kin, joint):
    t = 0.7
    T = kin.fk(q_with(joint, t))
    np.testing.assert_allclose(T[:3, 3], [0, 0, REACH_UP], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rot_z(t), atol=1e-12)


def test_shoulder_pitch_swings_the_arm_about_minus_y(kin):
    # joint 2's axis at q1 = 0 is -y through the shoulder
    t = math.radians(90)
    T = kin.fk(q_with(1, t))
    L = D3 + D5 + D7 + TCP
    np.testing.assert_allclose(T[:3, 3], [-L, 0, D1], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rot_y(-t), atol=1e-12)


def test_elbow_bends_about_plus_y(kin):
    t = 0.5
    T = kin.fk(q_with(3, t))
    L = D5 + D7 + TCP
    np.testing.assert_allclose(T[:3, 3], [L * math.sin(t), 0, D1 + D3 + L * math.cos(t)], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rot_y(t), atol=1e-12)


def test_wrist_bends_about_minus_y(kin):
    t = 0.4
    T = kin.fk(q_with(5, t))
    L = D7 + TCP
    np.testing.assert_allclose(T[:3, 3], [-L * math.sin(t), 0, D1 + D3 + D5 + L * math.cos(t)], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rot_y(-t), atol=1e-12)


def test_tcp_offset_is_configurable(kin):
    other = LWRKinematics(tcp_offset=0.25)
    q = random_q(kin, 5, 1)
    Tf = kin.fk_flange(q)
    np.testing.assert_allclose(other.fk(q)[:, :3, 3], Tf[:, :3, 3] + 0.25 * Tf[:, :3, 2], atol=1e-12)
    assert other.describe()["tcp_offset"] == 0.25
    with pytest.raises(ValueError, match="tcp_offset"):
        LWRKinematics(tcp_offset=float("nan"))


def test_fk_is_vectorised_and_consistent(kin):
    q = random_q(kin, 20, 2)
    T = kin.fk(q)
    assert T.shape == (20, 4, 4)
    for i in (0, 7, 19):
        np.testing.assert_allclose(T[i], kin.fk(q[i]), atol=1e-14)
    assert kin.joint_positions(q).shape == (20, 8, 3)
    np.testing.assert_allclose(kin.joint_positions(q)[:, 7], kin.fk_flange(q)[:, :3, 3], atol=1e-14)


def test_jacobian_matches_finite_differences(kin):
    q = random_q(kin, 1, 3)[0]
    J = kin.jacobian(q)
    h = 1e-6
    T0 = kin.fk(q)
    for j in range(7):
        T1 = kin.fk(q + h * np.eye(7)[j])
        v = (T1[:3, 3] - T0[:3, 3]) / h
        dR = (T1[:3, :3] - T0[:3, :3]) / h @ T0[:3, :3].T
        w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        np.testing.assert_allclose(J[:3, j], v, atol=1e-5)
        np.testing.assert_allclose(J[3:, j], w, atol=1e-5)


def test_manipulability_is_zero_when_stretched(kin):
    assert kin.manipulability(np.zeros(7)) == pytest.approx(0.0, abs=1e-9)
    m = kin.manipulability(random_q(kin, 50, 4))
    assert m.shape == (50,) and np.all(m > 0.0)


def test_branch_flips_reach_the_same_pose(kin):
    q = random_q(kin, 30, 5)
    T = kin.fk(q)
    flips = {
        "shoulder": [(0, math.pi, 1), (1, 0.0, -1), (2, math.pi, 1)],
        "elbow": [(2, math.pi, 1), (3, 0.0, -1), (4, math.pi, 1)],
        "wrist": [(4, math.pi, 1), (5, 0.0, -1), (6, math.pi, 1)],
    }
    for name, ops in flips.items():
        q2 = q.copy()
        for j, add, sign in ops:
            q2[:, j] = sign * q2[:, j] + add
        ep, er = kin.pose_error(kin.fk(q2), T)
        assert ep.max() < 1e-12 and er.max() < 1e-6, name


@pytest.mark.slow
def test_ik_round_trip_random_reachable_poses(kin):
    q = random_q(kin, 400, 6)
    T = kin.fk(q)
    q_ik, ok = kin.ik_many(T)
    assert ok.all()
    ep, er = kin.pose_error(kin.fk(q_ik), T)
    assert ep.max() < 1e-3 and er.max() < math.radians(0.5)
    assert kin.within_limits(q_ik, tol=0.0).all()


def test_ik_single_pose_with_seed_prefers_the_seed(kin):
    q = random_q(kin, 10, 7)
    for qi in q:
        T = kin.fk(qi)
        near = kin.ik(T, q_seed=qi)
        free = kin.ik(T)
        assert near is not None and free is not None
        ep, er = kin.pose_error(kin.fk(near), T)
        assert ep < 1e-3 and er < math.radians(0.5)
        assert np.linalg.norm(near - qi) <= np.linalg.norm(free - qi) + 1e-9
        assert np.abs(near - qi).max() < 0.3


def test_ik_never_leaves_the_joint_limits(kin):
    # |q4| is fixed by the shoulder-wrist distance: an elbow bent 150° cannot be reached
    q = random_q(kin, 20, 8)
    q[:, 3] = np.where(q[:, 3] >= 0, 1, -1) * math.radians(150)
    q_ik, ok = kin.ik_many(kin.fk(q))
    assert not ok.any()
    assert kin.ik(kin.fk(q[0]), restarts=3, rng=np.random.default_rng(0)) is None


def test_ik_far_pose_unreachable(kin):
    T = np.eye(4)
    T[:3, 3] = kin.shoulder + 1.3 * np.array([1.0, 0.0, 0.0])
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    assert kin.ik(T, restarts=2, rng=np.random.default_rng(1)) is None


def test_ik_dls_fallback_converges(kin):
    q = random_q(kin, 3, 9)
    for qi in q:
        T = kin.fk(qi)
        sol = kin._dls(T, qi + 0.05, 2, np.random.default_rng(0), 1e-3, math.radians(0.5))
        assert sol is not None and kin.within_limits(sol)
        ep, er = kin.pose_error(kin.fk(sol), T)
        assert ep < 1e-3 and er < math.radians(0.5)


def test_geometric_manipulability_matches_jacobian(kin):
    q = random_q(kin, 40, 10)
    T = kin.fk(q)
    a = T[:, :3, 2]
    W = T[:, :3, 3] - kin.wrist_to_tcp * a
    psi = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(40, 3))
    m_geo = kin.manipulability_at(W, a, psi)
    # solutions at those arm angles (any branch) have the same manipulability
    q_ik, ok = kin.ik_many(T)
    assert ok.all()
    g = kin.elbow_circle(W)
    Tf = T.copy()
    Tf[:, :3, 3] -= kin.tcp_offset * a
    Q = kin._solve(Tf, g, psi)  # (40, 3, 8, 7)
    m_q = kin.manipulability(Q.reshape(-1, 7)).reshape(40, 3, 8)
    np.testing.assert_allclose(m_q, np.broadcast_to(m_geo[..., None], m_q.shape), atol=1e-10)


@pytest.mark.slow
def test_feasible_arcs_match_brute_force(kin):
    rng = np.random.default_rng(11)
    n = 300
    W = kin.shoulder + rng.uniform(-0.8, 0.8, size=(n, 3))
    a = rng.normal(size=(n, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    ok, lo, hi = kin.feasible_arm_angles(W, a)
    g = kin.elbow_circle(W)
    Tf = np.zeros((n, 4, 4))
    x = np.cross(a, [0.0, 0.0, 1.0]) + np.cross(a, [1.0, 0.0, 0.0]) * 1e-3
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    Tf[:, :3, 0], Tf[:, :3, 1], Tf[:, :3, 2] = x, np.cross(a, x), a
    Tf[:, :3, 3] = W + kin.d[6] * a
    Tf[:, 3, 3] = 1.0
    psi = np.broadcast_to(np.linspace(-math.pi, math.pi, 720, endpoint=False), (n, 720))
    Q = kin._solve(Tf, g, psi)[:, :, 0]  # |q2|, |q4|, |q6| do not depend on the branch
    qmax = np.asarray(kin.q_max)
    brute = np.any(np.all(np.abs(Q[..., [1, 3, 5]]) <= qmax[[1, 3, 5]], axis=-1), axis=1) & g["ok"]
    assert 0.05 < ok.mean() < 0.95  # the sample has both kinds
    assert not np.any(brute & ~ok)  # the analytic arcs miss nothing
    assert np.mean(ok != brute) < 0.02  # and agree up to arcs narrower than the grid
    # the middle of the returned interval is feasible
    mid = 0.5 * (lo + hi)[ok]
    Qm = kin._solve(Tf[ok], {k: v[ok] for k, v in g.items()}, mid[:, None])[:, 0, 0]
    assert np.all(np.abs(Qm[:, [1, 3, 5]]) <= qmax[[1, 3, 5]] + 1e-9)


def test_bad_input_is_refused(kin):
    with pytest.raises(ValueError, match="q"):
        kin.fk(np.full(7, np.nan))
    with pytest.raises(ValueError, match="q"):
        kin.fk(np.zeros(6))
    with pytest.raises(ValueError, match="T_robot_tcp"):
        kin.ik(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ValueError, match=r"T_robot_tcp\[0\]"):
        kin.ik_many(bad[None])
    with pytest.raises(ValueError, match="q_seed"):
        kin.ik(kin.fk(np.zeros(7)), q_seed=np.zeros(3))
