"""Estimators: eqs. (3)-(5) against batch weighted least squares, the divergence fact,
the bounded Kalman filter (convergence, step tracking, property test)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mlicut.monitor import KalmanEstimator, MonitorParams, PaperRLS, TaskMonitor, paper_update
from mlicut.monitor.estimators import kalman_update, kalman_update_holding_mu


def batch_ewls(h1, y, lam, x0, p0):
    """Oracle for eqs. (3)-(5) with equal factors: weighted LS with a decaying prior.

    P_k^-1 = lam^2 (P_{k-1}^-1 + h h^T) unrolls to weights lam^(2(k-i+1)) on sample i and
    lam^(2k) on the prior (see monitor/estimators.py)."""
    beta = lam * lam
    k = len(y)
    H = np.column_stack([np.abs(h1), np.ones(k)])
    w = beta ** (k - np.arange(1, k + 1) + 1)
    prior = beta ** k / p0 * np.eye(2)
    A = prior + (H * w[:, None]).T @ H
    b = prior @ np.asarray(x0) + (H * w[:, None]).T @ np.asarray(y)
    return np.linalg.solve(A, b), np.linalg.inv(A)


@pytest.mark.parametrize("lam", [1.0, 0.995, 0.99, 0.98])
def test_equal_factors_equal_batch_weighted_least_squares(lam):
    rng = np.random.default_rng(3)
    n = 400
    f_n = rng.uniform(-5.0, 5.0, n)  # both strategies: |F_n| is the regressor
    y = 0.5 * np.abs(f_n) + 4.0 + rng.normal(0.0, 0.2, n)
    est = PaperRLS(lam, lam, mu0=0.56, fc0=4.0, p0=1.0)
    for k in range(n):
        est.update(f_n[k], y[k])
        if k + 1 in (1, 2, 10, 100, 400):
            x, P = batch_ewls(f_n[: k + 1], y[: k + 1], lam, (0.56, 4.0), 1.0)
            np.testing.assert_allclose(est.x, x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(est.P, P, rtol=1e-9, atol=1e-12)


def test_monitor_inlined_update_is_bit_identical_to_paper_update():
    # No throttling (window 3, observability threshold 0, huge anomaly thresholds) and
    # positive data, so every sample from the third on is an update.
    p = MonitorParams(window=3, observability_threshold=0.0, obstruction_threshold=1e3,
                      tearing_threshold=1e3, sliding_threshold=1e3, lambda_fc=0.97)
    mon = TaskMonitor(p)
    rng = np.random.default_rng(5)
    s = (p.mu0, p.fc0, p.p0, 0.0, p.p0)
    g = (1 / p.lambda_mu ** 2, 1 / (p.lambda_mu * p.lambda_fc), 1 / p.lambda_fc ** 2)
    for k in range(300):
        fn = float(rng.uniform(1.0, 5.0))
        ft = 0.5 * fn + 4.0 + float(rng.normal(0.0, 0.05))
        out = mon.step(k * 0.01, ft, fn, 0.01, True)
        if k >= 2:
            assert out.updated
            s = paper_update(*s, fn, ft - (s[0] * fn + s[1]), *g)
        assert (out.mu_hat, out.fc_hat) == (s[0], s[1])
        assert mon.covariance == ((s[2], s[3]), (s[3], s[4]))


def test_monitor_inlined_kalman_update_is_bit_identical_to_kalman_update():
    # As above, for the kalman law: TaskMonitor inlines kalman_update for speed.
    p = MonitorParams(window=3, observability_threshold=0.0, obstruction_threshold=1e3,
                      tearing_threshold=1e3, sliding_threshold=1e3, estimator="kalman")
    mon = TaskMonitor(p)
    rng = np.random.default_rng(6)
    q1, q2 = p.kalman_q
    s = (p.mu0, p.fc0, p.p0, 0.0, p.p0)
    for k in range(300):
        fn = float(rng.uniform(1.0, 5.0))
        ft = 0.5 * fn + 4.0 + float(rng.normal(0.0, 0.05))
        out = mon.step(k * 0.01, ft, fn, 0.01, True)
        if k >= 2:
            assert out.updated
            s = kalman_update(*s, fn, ft - (s[0] * fn + s[1]), q1, q2, p.kalman_r,
                              p.kalman_p_max)
        assert (out.mu_hat, out.fc_hat) == (s[0], s[1])
        assert mon.covariance == ((s[2], s[3]), (s[3], s[4]))


def _divergence_data(seconds, f_c=4.0):
    for k in range(int(seconds * 100)):
        t = k / 100.0
        f_n = 3.0 + math.sin(2 * math.pi * 0.1 * t)
        yield t, f_n, 0.5 * abs(f_n) + f_c


def _run_rls(lmu, lfc, seconds=600.0):
    est = PaperRLS(lmu, lfc, mu0=0.56, fc0=4.0, p0=1.0)
    first = None
    p_max = 0.0
    for t, f_n, y in _divergence_data(seconds):
        est.update(f_n, y)
        p_max = max(p_max, abs(est.p11), abs(est.p22))
        if first is None and max(abs(est.m), abs(est.c)) > 1e3:
            first = t
    return est, first, p_max


def test_divergence_fact_unequal_factors_diverge():
    """Eqs. (3)-(5) with lambda = (0.99, 0.98) on noiseless y = 0.5 |F_n| + 4 diverge.

    Measured: past 10^3 at t = 311.9 s (31 192 updates), ~1.5e6 at 590 s, growing ~x5 per
    50 s, while the covariance stays bounded (diagonal <= 2.6 in the first seconds, then
    P11 -> 0.043, P22 -> 0.65): the divergence is in the estimate, not a covariance wind-up."""
    est, first, p_max = _run_rls(0.99, 0.98)
    assert first is not None and 200.0 < first < 400.0
    assert max(abs(est.m), abs(est.c)) > 1e5
    assert p_max < 5.0


@pytest.mark.parametrize("lam", [0.99, 0.98])
def test_divergence_fact_equal_factors_converge(lam):
    est, first, _ = _run_rls(lam, lam)
    assert first is None
    np.testing.assert_allclose(est.x, [0.5, 4.0], atol=1e-9)


def test_monitor_guards_the_paper_estimator_on_divergence_data():
    # Through the monitor (throttling, negative-estimate rejection) the same data cannot
    # take the estimate negative or non-finite, and the prediction stays good enough that
    # no anomaly fires - though mu and F_c drift apart from the truth.
    mon = TaskMonitor(MonitorParams())
    rejected = 0
    for t, f_n, y in _divergence_data(600.0):
        out = mon.step(t, y, f_n, 0.004)
        rejected += out.reason == 5
        assert out.mu_hat >= 0.0 and out.fc_hat >= 0.0 and math.isfinite(out.mu_hat)
    assert rejected > 0
    assert not mon.abort


def _kalman():
    return KalmanEstimator.from_params(MonitorParams(estimator="kalman"))


def test_kalman_converges_on_divergence_data_and_tracks_fc_step():
    est = _kalman()
    worst = 0.0
    for _, f_n, y in _divergence_data(600.0):
        est.update(f_n, y)
        worst = max(worst, abs(est.m), abs(est.c))
    assert worst < 10.0
    np.testing.assert_allclose(est.x, [0.5, 4.0], atol=1e-6)
    # Step F_c 4 -> 6 N: the prediction follows within seconds, the split within a minute.
    for k, (_, f_n, y) in enumerate(_divergence_data(300.0, f_c=6.0)):
        est.update(f_n, y)
        if k == 1000:  # 10 s
            assert abs(est.predict(3.0) - 7.5) < 0.1
        if k == 6000:  # 60 s
            assert abs(est.c - 6.0) < 0.1
    np.testing.assert_allclose(est.x, [0.5, 6.0], atol=1e-4)


def test_kalman_q_gives_the_forgetting_memory():
    # With F_n = 0 only F_c is excited (h = [0, 1]); the steady-state F_c gain of the
    # derived Q must be 1 - lambda_fc, that of RLS with forgetting lambda_fc.
    p = MonitorParams(estimator="kalman")
    est = KalmanEstimator.from_params(p)
    for _ in range(5000):
        est.update(0.0, 4.0)
    ph2 = est.p22 + p.kalman_q[1]
    assert ph2 / (ph2 + p.kalman_r) == pytest.approx(1.0 - p.lambda_fc, rel=1e-9)


def test_kalman_covariance_capped_without_excitation():
    # Constant F_n: the direction orthogonal to h gets no information; P must stay bounded.
    p = MonitorParams(estimator="kalman", kalman_p_max=5.0)
    est = KalmanEstimator.from_params(p)
    for _ in range(200_000):
        est.update(3.0, 5.5)
    # <= p_max up to rounding: the Joseph update shrinks P only in exact arithmetic.
    assert est.p11 <= 5.0 * (1 + 1e-12) and est.p22 <= 5.0 * (1 + 1e-12)
    assert est.p22 > 4.99  # the unexcited direction did grow to the cap
    assert np.all(np.linalg.eigvalsh(est.P) > 0.0)


def _numpy_joseph_filter(x0: np.ndarray, P: np.ndarray, h1: np.ndarray, y: np.ndarray,
                         q: np.ndarray, r: float, *, hold_mu: bool) -> tuple:
    """The random-walk Kalman filter on matrices (numpy), Joseph form (valid for any gain):
    the optimal gain, or with hold_mu the Schmidt-Kalman gain [0, (P- h)_2 / s]."""
    x = x0.copy()
    for hk, yk in zip(h1, y, strict=True):
        h = np.array([hk, 1.0])
        P = P + np.diag(q)
        k = P @ h / (h @ P @ h + r)
        if hold_mu:
            k[0] = 0.0
        x = x + k * (yk - h @ x)
        a = np.eye(2) - np.outer(k, h)
        P = a @ P @ a.T + r * np.outer(k, k)
    return x, P


def test_kalman_update_equals_the_textbook_filter_and_batch_least_squares():
    # Two oracles for the three-entry covariance update P- - (P- h)(P- h)^T / s: with Q = 0
    # the filter is batch least squares with the prior as information; with Q > 0 it is
    # the matrix Joseph-form filter written with numpy. A wrong entry (k2 for k1, a lost
    # r, the cap misapplied) moves the estimate or P by far more than the tolerance.
    rng = np.random.default_rng(11)
    n, r, x0, p0 = 400, 0.04, np.array([0.56, 4.0]), 2.0
    f_n = 3.0 + np.sin(np.linspace(0.0, 12.0, n)) + rng.normal(0.0, 0.1, n)
    y = 0.4 * f_n + 5.0 + rng.normal(0.0, 0.2, n)
    H = np.column_stack([np.abs(f_n), np.ones(n)])
    state = (*x0, p0, 0.0, p0)
    for h1, yi in zip(H[:, 0], y, strict=True):
        state = kalman_update(*state, h1, yi - (state[0] * h1 + state[1]), 0.0, 0.0, r, 1e9)
    info = np.eye(2) / p0 + H.T @ H / r
    x_ls = np.linalg.solve(info, x0 / p0 + H.T @ y / r)
    np.testing.assert_allclose(state[:2], x_ls, rtol=1e-9)
    np.testing.assert_allclose([state[2], state[3], state[4]],
                               np.linalg.inv(info)[[0, 0, 1], [0, 1, 1]], rtol=1e-9)

    q = np.array([1e-4, 1e-3])
    state = (*x0, p0, 0.0, p0)
    for h1, yi in zip(H[:, 0], y, strict=True):
        state = kalman_update(*state, h1, yi - (state[0] * h1 + state[1]), *q, r, 1e9)
    x, P = _numpy_joseph_filter(x0, p0 * np.eye(2), H[:, 0], y, q, r, hold_mu=False)
    np.testing.assert_allclose(state[:2], x, rtol=1e-9)
    np.testing.assert_allclose([state[2], state[3], state[4]], P[[0, 0, 1], [0, 1, 1]],
                               rtol=1e-7)


def test_the_update_holding_mu_is_the_textbook_schmidt_kalman_filter():
    # Oracle: the matrix Schmidt-Kalman (consider) filter written with numpy: the gain
    # K = [0, (P- h)_2 / s] and the Joseph form, which holds for any gain. mu never moves
    # and P11 only grows. A full gain, a lost cross term or a reduced P11 each miss by far
    # more than the tolerance.
    rng = np.random.default_rng(12)
    n, r, x0 = 300, 0.04, np.array([0.3, 2.0])
    f_n = 3.0 + np.sin(np.linspace(0.0, 9.0, n)) + rng.normal(0.0, 0.1, n)
    y = 0.3 * f_n + 5.0 + rng.normal(0.0, 0.2, n)
    q = np.array([1e-4, 1e-3])
    state = (*x0, 0.5, -0.1, 3.0)
    for h1, yi in zip(np.abs(f_n), y, strict=True):
        state = kalman_update_holding_mu(*state, h1, yi - (state[0] * h1 + state[1]), *q,
                                         r, 1e9)
    x, P = _numpy_joseph_filter(x0, np.array([[0.5, -0.1], [-0.1, 3.0]]), np.abs(f_n), y,
                                q, r, hold_mu=True)
    np.testing.assert_allclose(state[:2], x, rtol=1e-9)
    np.testing.assert_allclose([state[2], state[3], state[4]], P[[0, 0, 1], [0, 1, 1]],
                               rtol=1e-7)
    assert state[0] == x0[0] and state[2] == pytest.approx(0.5 + n * q[0], rel=1e-12)
    assert state[1] > x0[1] + 1.0  # F_c did learn
    # The prediction cap applies to P11 as in the full update.
    capped = kalman_update_holding_mu(0.3, 2.0, 4.9, 0.0, 1.0, 3.0, 1.0, 1.0, 0.0, r, 5.0)
    assert capped[2] == 5.0


bounded = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(stream=st.lists(st.tuples(bounded, bounded), min_size=1, max_size=400),
       p0=st.floats(min_value=1e-3, max_value=1e3),
       p_max=st.floats(min_value=1e-2, max_value=1e3))
def test_kalman_property_finite_spd_bounded(stream, p0, p_max):
    p = MonitorParams(estimator="kalman", p0=p0, kalman_p_max=p_max)
    est = KalmanEstimator.from_params(p)
    bound = max(p0, p_max) * (1.0 + 1e-12)  # up to rounding
    for f_n, f_t in stream:
        est.update(f_n, f_t)
        assert math.isfinite(est.m) and math.isfinite(est.c)
        P = est.P
        assert P[0, 1] == P[1, 0]
        assert np.all(np.isfinite(P))
        assert est.p11 > 0.0 and est.p22 > 0.0
        assert est.p11 * est.p22 - est.p12 * est.p12 > 0.0
        assert est.p11 <= bound and est.p22 <= bound
