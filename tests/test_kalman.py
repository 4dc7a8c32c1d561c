"""Tests of the CoM Kalman filter (jis_gym.mpc.kalman)."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.mpc.kalman import ComKalmanFilter, KalmanConfig

DT = 0.01


def _true_trajectory(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    acc = np.stack(
        [
            0.8 * np.sin(2 * np.pi * 1.0 * t),
            0.5 * np.cos(2 * np.pi * 0.5 * t + 0.3),
            0.1 * np.sin(2 * np.pi * 2.0 * t),
        ],
        axis=1,
    ) + 0.05 * rng.standard_normal((n, 3))
    pos = np.zeros((n + 1, 3))
    vel = np.zeros((n + 1, 3))
    pos[0] = [0.01, -0.02, 0.77]
    vel[0] = [0.2, 0.0, 0.0]
    for k in range(n):
        pos[k + 1] = pos[k] + DT * vel[k] + 0.5 * DT**2 * acc[k]
        vel[k + 1] = vel[k] + DT * acc[k]
    return pos, vel, acc


def test_defaults_match_reference_numbers():
    c = KalmanConfig()
    assert (c.cov_meas_pos, c.cov_meas_vel, c.cov_mod_pos, c.cov_mod_vel) == (1.0, 10.0, 0.1, 1.0)
    assert c.dt_ref == 0.01
    c2 = KalmanConfig.from_mapping(
        {"cov_meas_pos": 1e0, "cov_meas_vel": 1e1, "cov_mod_pos": 1e-1, "cov_mod_vel": 1e0}
    )
    assert c2 == c


def test_zero_noise_tracks_double_integrator_exactly():
    pos, vel, acc = _true_trajectory(500)
    kf = ComKalmanFilter()
    kf.reset(pos[0], vel[0])
    for k in range(500):
        p, v = kf.step(pos[k + 1], vel[k + 1], acc[k], DT)
        np.testing.assert_allclose(p, pos[k + 1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(v, vel[k + 1], rtol=0, atol=1e-12)


def test_converges_from_wrong_initial_state():
    pos, vel, acc = _true_trajectory(300)
    kf = ComKalmanFilter()
    kf.reset(pos[0] + 0.05, vel[0] - 0.3)
    for k in range(300):
        p, v = kf.step(pos[k + 1], vel[k + 1], acc[k], DT)
    assert np.abs(p - pos[-1]).max() < 1e-9
    assert np.abs(v - vel[-1]).max() < 1e-9


def test_noise_reduces_error_variance():
    n = 3000
    pos, vel, acc = _true_trajectory(n, seed=1)
    rng = np.random.default_rng(2)
    sp, sv = 0.003, 0.003 * np.sqrt(10.0)  # same ratio as cov_meas_vel / cov_meas_pos
    mp = pos[1:] + sp * rng.standard_normal((n, 3))
    mv = vel[1:] + sv * rng.standard_normal((n, 3))
    kf = ComKalmanFilter()
    kf.reset(pos[0], vel[0])
    fp = np.empty((n, 3))
    fv = np.empty((n, 3))
    for k in range(n):
        fp[k], fv[k] = kf.step(mp[k], mv[k], acc[k], DT)
    burn = 50
    raw_p = np.var(mp[burn:] - pos[1 + burn :], axis=0)
    raw_v = np.var(mv[burn:] - vel[1 + burn :], axis=0)
    flt_p = np.var(fp[burn:] - pos[1 + burn :], axis=0)
    flt_v = np.var(fv[burn:] - vel[1 + burn :], axis=0)
    assert np.all(flt_p < 0.5 * raw_p), (flt_p, raw_p)
    assert np.all(flt_v < 0.5 * raw_v), (flt_v, raw_v)


def test_matches_generic_6_state_filter():
    rng = np.random.default_rng(5)
    cfg = KalmanConfig(cov_meas_pos=0.3, cov_meas_vel=2.0, cov_mod_pos=0.05, cov_mod_vel=0.4)
    kf = ComKalmanFilter(cfg)
    x0p, x0v = rng.standard_normal(3), rng.standard_normal(3)
    kf.reset(x0p, x0v)
    # generic filter, state [p(3), v(3)]
    x = np.concatenate([x0p, x0v])
    P = np.diag([cfg.initial_cov_pos] * 3 + [cfg.initial_cov_vel] * 3)
    R = np.diag([cfg.cov_meas_pos] * 3 + [cfg.cov_meas_vel] * 3)
    for _ in range(50):
        dt = rng.uniform(0.005, 0.02)
        a = rng.standard_normal(3)
        zp, zv = rng.standard_normal(3), rng.standard_normal(3)
        F = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        G = np.vstack([0.5 * dt**2 * np.eye(3), dt * np.eye(3)])
        Q = (dt / cfg.dt_ref) * np.diag([cfg.cov_mod_pos] * 3 + [cfg.cov_mod_vel] * 3)
        x = F @ x + G @ a
        P = F @ P @ F.T + Q
        K = P @ np.linalg.inv(P + R)
        x = x + K @ (np.concatenate([zp, zv]) - x)
        P = (np.eye(6) - K) @ P
        p, v = kf.step(zp, zv, a, dt)
        np.testing.assert_allclose(np.concatenate([p, v]), x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(kf.covariance, P[np.ix_([0, 3], [0, 3])], rtol=1e-9)


def test_process_noise_scaling_with_dt():
    a = ComKalmanFilter()
    b = ComKalmanFilter(KalmanConfig(scale_process_noise_with_dt=False))
    for f in (a, b):
        f.reset(np.zeros(3), np.zeros(3))
        f.predict(np.zeros(3), 0.02)
    # P = F I F^T + s Q with F = [[1, .02], [0, 1]]
    assert a.covariance[1, 1] == pytest.approx(1.0 + 2.0 * 1.0)
    assert b.covariance[1, 1] == pytest.approx(1.0 + 1.0)
    g = ComKalmanFilter().steady_state_gain()
    assert 0.2 < g[0, 0] < 0.35 and 0.2 < g[1, 1] < 0.35


def test_update_before_reset_initialises_and_returns_copies():
    kf = ComKalmanFilter()
    assert not kf.initialized
    with pytest.raises(RuntimeError):
        kf.predict(np.zeros(3), DT)
    p, v = kf.step([1.0, 2.0, 3.0], [0.1, 0.2, 0.3], np.zeros(3), DT)
    assert kf.initialized
    np.testing.assert_array_equal(p, [1.0, 2.0, 3.0])
    p[:] = 0.0  # returned arrays are copies
    np.testing.assert_array_equal(kf.position, [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"cov_meas_pos": 0.0},
        {"cov_meas_vel": -1.0},
        {"cov_mod_pos": -0.1},
        {"cov_mod_vel": float("nan")},
        {"dt_ref": 0.0},
        {"initial_cov_pos": float("inf")},
        {"cov_meas_pos": "1"},
        {"scale_process_noise_with_dt": 1},
    ],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError, match="KalmanConfig"):
        KalmanConfig(**kwargs)


def test_bad_config_mapping_raises():
    with pytest.raises(ValueError, match="unknown"):
        KalmanConfig.from_mapping({"cov_meas_pos": 1.0, "cov_foo": 2.0})


def test_bad_input_raises():
    kf = ComKalmanFilter()
    with pytest.raises(ValueError, match="position"):
        kf.reset(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="velocity"):
        kf.reset(np.zeros(3), [0.0, np.nan, 0.0])
    kf.reset(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="dt"):
        kf.predict(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="dt"):
        kf.predict(np.zeros(3), float("nan"))
    with pytest.raises(ValueError, match="acceleration"):
        kf.predict(np.zeros((3, 1)), DT)
    with pytest.raises(ValueError, match="measured_position"):
        kf.update([0.0, np.inf, 0.0], np.zeros(3))
    with pytest.raises(ValueError, match="measured_velocity"):
        kf.update(np.zeros(3), np.zeros(4))
    with pytest.raises(TypeError):
        ComKalmanFilter(config={"cov_meas_pos": 1.0})  # type: ignore[arg-type]
    # state untouched by the rejected calls
    np.testing.assert_array_equal(kf.position, np.zeros(3))
