"""The robust detector's rules at their exact edges, and its learning against numpy.

Written against the mutants of monitor/robust.py that the behaviour tests
(tests/test_monitor_robust.py) let survive: each test here names the rule it pins. The
boundaries are hit exactly (dyadic numbers, sigma_k = 0 so a bound is exactly zero), and
every learned sample is compared with a Kalman filter written with numpy matrices from the
monitor's public state (estimate, covariance, noise estimate) before the sample.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams, Reason
from mlicut.monitor.estimators import kalman_update, kalman_update_holding_mu
from mlicut.monitor.robust import RobustTaskMonitor, make_monitor
from mlicut.monitor.task_monitor import POSITION_LIMIT


def robust(**kw) -> RobustTaskMonitor:
    return RobustTaskMonitor(MonitorParams(**kw))


# Exact arithmetic: mu0 0.5 and F_n 2 N make the prior's prediction 5 N exactly; with
# sigma_k = 0 and no breakaway allowance every bound is exactly 0 N.
EXACT = {"mu0": 0.5, "fc0": 4.0, "sigma_k": 0.0, "breakaway_allowance": 0.0, "run_in": 0.0,
         "persistence": 1}


def kalman(x, p, h: float, y: float, q_mu: float, q_fc: float, r: float):
    """One predict + update of the random-walk Kalman filter, with numpy matrices."""
    x = np.asarray(x, dtype=float)
    pm = np.asarray(p, dtype=float) + np.diag([q_mu, q_fc])
    hv = np.array([h, 1.0])
    k = pm @ hv / (hv @ pm @ hv + r)
    a = np.eye(2) - np.outer(k, hv)
    return x + k * (y - hv @ x), a @ pm @ a.T + r * np.outer(k, k)


def test_default_parameters_name_the_robust_detector() -> None:
    mon = RobustTaskMonitor()
    assert mon.params == MonitorParams() and mon.params.estimator == "robust"
    assert type(make_monitor()) is RobustTaskMonitor
    tuned = MonitorParams(sigma_k=2.0)
    assert make_monitor(tuned).params is tuned


def test_a_fresh_monitor_starts_from_its_prior() -> None:
    p = MonitorParams()
    mon = RobustTaskMonitor(p)
    assert mon.noise_sigma == p.noise0
    assert math.isnan(mon.bound)
    assert mon.estimate == (p.mu0, p.fc0) == mon.reference
    assert mon.covariance == ((p.p0_mu, 0.0), (0.0, p.p0_fc))


def test_the_prediction_sigma_is_the_estimate_noise_and_model_error_added() -> None:
    mon = robust()
    for k in range(300):  # learn a little so the covariance has off-diagonal terms
        fn = 3.0 + math.sin(0.05 * k)
        mon.step(0.01 * (k + 1), 0.5 * fn + 4.0 + 0.1 * math.sin(1.7 * k), fn, 0.004, True,
                 0.00004 * k)
    p = np.array(mon.covariance)
    assert p[0, 1] != 0.0
    for fn in (-2.5, 0.0, 3.0):
        h = np.array([abs(fn), 1.0])
        want = math.sqrt(h @ p @ h + mon.noise_sigma ** 2 + mon.params.model_sigma ** 2)
        assert mon.prediction_sigma(fn) == pytest.approx(want, rel=1e-12)


def test_a_first_sample_cut_at_once_is_one_kalman_update_of_the_prior() -> None:
    """No run-in and no breakaway: the very first sample is learned, with no process noise
    (no fresh tape cut yet: ds = 0) and R = noise0^2 + model_sigma^2."""
    p = MonitorParams(run_in=0.0, breakaway_allowance=0.0)
    mon = RobustTaskMonitor(p)
    out = mon.step(0.01, 6.0, 2.0, 0.004, True, 0.0)
    assert out.reason == Reason.UPDATED and out.updated is True
    x, cov = kalman((p.mu0, p.fc0), np.diag([p.p0_mu, p.p0_fc]), 2.0, 6.0, 0.0, 0.0,
                    p.noise0 ** 2 + p.model_sigma ** 2)
    np.testing.assert_allclose(mon.estimate, x, rtol=1e-12)
    np.testing.assert_allclose(mon.covariance, cov, rtol=1e-12)
    assert mon.reference == pytest.approx(tuple(x), rel=1e-12)  # same prior, same sample


def test_every_learned_sample_is_the_kalman_update_that_the_readme_states() -> None:
    """Observable (|slope| >= threshold): process noise drift x fresh tape on both, no
    reversion. Not observable: none on mu, which returns towards mu0 over
    mu_reversion_length of fresh tape, F_c keeping the prediction at this |F_n|."""
    p = MonitorParams(window=30, run_in=0.0)
    mon = RobustTaskMonitor(p)
    rng = np.random.default_rng(4)
    s_prev = math.nan
    seen = {True: 0, False: 0}
    for k in range(1500):
        t = 0.01 * (k + 1)
        fn = 3.0 + (1.5 * math.sin(2 * math.pi * 0.3 * t) if k > 700 else 0.02 * math.sin(t))
        ft = 0.3 * fn + 5.0 + rng.normal(0, 0.05)
        s = 0.004 * t
        x0, p0 = mon.estimate, mon.covariance
        out = mon.step(t, ft, fn, 0.004, True, s)
        ds = 0.0 if math.isnan(s_prev) else max(s - s_prev, 0.0)
        s_prev = s
        if out.reason != Reason.UPDATED:
            continue
        obs = abs(out.slope) >= p.observability_threshold  # False for NaN (filling)
        x, cov = kalman(x0, p0, abs(fn), ft, p.drift_mu * ds if obs else 0.0,
                        p.drift_fc * ds, mon.noise_sigma ** 2 + p.model_sigma ** 2)
        if not obs:
            dm = min(1.0, ds / p.mu_reversion_length) * (p.mu0 - x[0])
            x = np.array([x[0] + dm, x[1] - abs(fn) * dm])
        np.testing.assert_allclose(mon.estimate, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(mon.covariance, cov, rtol=1e-9, atol=1e-15)
        seen[obs] += 1
    assert seen[True] > 100 and seen[False] > 100


def test_the_observability_test_passes_at_exactly_its_threshold() -> None:
    """Samples 0.25 s apart with F_n rising 0.125 N each: the window's slope is exactly
    0.5 N/s; with the threshold at exactly 0.5 N/s mu gets its process noise (no
    reversion), as with a threshold just below."""
    outs = {}
    for thr in (0.5, math.nextafter(0.5, 0.0)):
        mon = robust(window=3, observability_threshold=thr, run_in=0.0,
                     breakaway_allowance=0.0)
        for k in range(6):
            out = mon.step(0.25 * (k + 1), 5.5 + 0.0625 * k, 2.0 + 0.125 * k, 0.004, True,
                           0.001 * k)
        assert out.slope == 0.5 and out.reason == Reason.UPDATED
        outs[thr] = (mon.estimate, mon.covariance)
    assert outs[0.5] == outs[math.nextafter(0.5, 0.0)]


def test_mu_returns_to_its_prior_at_most_all_the_way() -> None:
    """A stretch of fresh tape longer than mu_reversion_length returns mu exactly to mu0,
    not beyond (the fraction is capped at 1)."""
    p = MonitorParams(run_in=0.0, breakaway_allowance=0.0, mu_reversion_length=1e-4)
    mon = RobustTaskMonitor(p)
    mon.step(0.01, 5.3, 2.0, 0.004, True, 0.0)
    mon.step(0.02, 5.6, 2.0, 0.004, True, 0.001)  # 1 mm of fresh tape: 10 lengths
    assert mon.estimate[0] == pytest.approx(p.mu0, abs=1e-15)


@pytest.mark.parametrize("fn", [2.0, -2.0])
def test_a_residual_exactly_at_its_bound_is_not_an_anomaly(fn: float) -> None:
    """Table I's comparisons are strict: at the front (bound 0: r = 0 is neither BUNCHING
    nor SLIDING/TEARING), in the run-in and at rest (bound = the full allowance, 0)."""
    mon = robust(**EXACT)
    out = mon.step(0.01, 5.0, fn, 0.004, True, 0.0)  # at the front
    assert out.residual == 0.0 and out.condition == Condition.NORMAL
    assert out.reason == Reason.UPDATED and mon.estimate == (0.5, 4.0)
    out = mon.step(0.02, 5.0, fn, 0.0, True, 0.0)  # at rest
    assert out.reason == Reason.NOT_MOVING and out.condition == Condition.NORMAL
    mon = robust(**{**EXACT, "run_in": 0.001})
    out = mon.step(0.01, 5.0, fn, 0.004, True, 0.0)  # run-in
    assert out.reason == Reason.RUN_IN and out.condition == Condition.NORMAL
    mon = robust(**EXACT)
    out = mon.step(0.01, math.nextafter(5.0, 9.0), fn, 0.004, True, 0.0)
    assert out.condition == Condition.BUNCHING  # one ulp above: anomalous


def test_the_pile_up_test_is_strict_and_scales_sigma_k_by_the_reference_sigma() -> None:
    mon = robust(**{**EXACT, "sigma_k": 0.0, "drift_margin": 0.5})
    assert not mon._above_reference(5.5, 2.0, 0.0)  # 5.5 - 5.0 = 0.5: at the margin
    assert mon._above_reference(math.nextafter(5.5, 9.0), 2.0, 0.0)
    mon = robust(sigma_k=2.0, drift_margin=0.5, mu0=0.5, fc0=4.0)
    rm, rc, r11, r12, r22 = mon._ref
    fa = 2.0
    sd = math.sqrt(fa * (r11 * fa + r12) + (r12 * fa + r22) + mon.noise_sigma ** 2)
    edge = rm * fa + rc + 0.5 + 0.25 + 2.0 * sd
    assert mon._above_reference(edge + 1e-9, fa, 0.25)
    assert not mon._above_reference(edge - 1e-9, fa, 0.25)


def test_exact_thresholds_of_motion_contact_run_in_and_rest() -> None:
    p = MonitorParams(run_in=0.25)
    mon = RobustTaskMonitor(p)
    mon.step(0.01, 5.5, 3.0, 0.004, True, 0.0)
    mon.step(0.02, 5.5, 3.0, p.slow_motion_threshold, True, 1e-4)  # exactly the threshold
    assert mon.front == 1e-4  # moving: the front advanced
    out = mon.step(0.03, 5.5, 3.0, 0.004, True, 0.25)  # the run-in's end, exactly
    assert out.reason != Reason.RUN_IN
    out = RobustTaskMonitor(p).step(0.01, 5.5, p.contact_threshold, 0.004)
    assert out.reason != Reason.NO_CONTACT  # |F_n| exactly at the contact threshold
    # A stop at least rest_time long makes the next motion a restart (breakaway expected);
    # the rest is timed from when the position stops advancing over the motion test's span.
    for rest, restart in ((30, True), (20, False)):  # samples of standing still
        mon = robust(run_in=0.0, rest_time=0.25)
        for k in range(50):
            mon.step(0.01 * (k + 1), 5.5, 3.0, 0.004, True, 4e-5 * k)
        s = 4e-5 * 49
        for k in range(rest):
            mon.step(0.51 + 0.01 * k, 5.5, 3.0, 0.0, True, s)
        out = mon.step(0.51 + 0.01 * rest, 5.5, 3.0, 0.004, True, s + 4e-5)
        assert (out.reason == Reason.SETTLING) is restart, rest


def test_the_front_edges_a_backoff_and_the_rejoin_point_exactly() -> None:
    mon = robust(run_in=0.0)
    for k, s in enumerate((0.0, 3e-4, 0.0)):  # a retreat of exactly _BACKOFF: chatter
        out = mon.step(0.01 * (k + 1), 5.5, 3.0, 0.004, True, s)
    assert out.reason != Reason.BEHIND_FRONT
    mon = robust(run_in=0.0)
    for k, s in enumerate((0.0, 0.5, 0.25)):
        out = mon.step(0.01 * (k + 1), 5.5, 3.0, 0.004, True, s)
    assert out.reason == Reason.BEHIND_FRONT
    rejoin = 0.5 + mon.params.front_tolerance
    assert mon.step(0.04, 5.5, 3.0, 0.004, True, math.nextafter(rejoin, 0.0)).reason == \
        Reason.BEHIND_FRONT
    assert mon.step(0.05, 5.5, 3.0, 0.004, True, rejoin).reason != Reason.BEHIND_FRONT


def test_the_position_limits_are_inclusive_and_a_fault_reports_the_prediction() -> None:
    for s in (POSITION_LIMIT, -POSITION_LIMIT):
        assert robust().step(0.01, 5.5, 3.0, 0.004, True, s).condition != Condition.FAULT
    mon = robust()
    m, c = mon.estimate
    out = mon.step(0.01, 5.5, -3.0, 0.004, True, math.nextafter(POSITION_LIMIT, math.inf))
    assert out.condition == Condition.FAULT and out.abort
    assert out.f_t_hat == m * 3.0 + c and out.residual == 5.5 - (m * 3.0 + c)


def test_a_fault_restarts_the_count_of_a_pending_condition() -> None:
    mon = robust(run_in=0.0, breakaway_allowance=0.0, persistence=4)
    k = 0
    for k in range(1, 200):  # a normal cut
        mon.step(0.01 * k, 0.56 * 3.0 + 4.0, 3.0, 0.004, True, 0.00004 * k)
    def bunch(j: int):
        return mon.step(0.01 * j, 30.0, 3.0, 0.004, True, 0.00004 * j)
    assert [bunch(k + i).condition for i in (1, 2, 3)] == [Condition.NORMAL] * 3
    assert mon.step(0.01 * (k + 4), math.nan, 3.0, 0.004, True, 0.0).condition == \
        Condition.FAULT
    conds = [bunch(k + 4 + i).condition for i in (1, 2, 3, 4)]
    assert conds == [Condition.NORMAL] * 3 + [Condition.BUNCHING]


def test_the_bound_reported_at_rest_and_in_the_run_in_is_the_one_judged() -> None:
    p = MonitorParams()
    mon = RobustTaskMonitor(p)
    want = p.sigma_k * mon.prediction_sigma(3.0) + p.breakaway_allowance
    assert mon.step(0.01, 5.5, 3.0, 0.004, True, 0.0).reason == Reason.RUN_IN
    assert mon.bound == want
    mon = robust(run_in=0.0)
    mon.step(0.01, 5.5, 3.0, 0.004, True, 0.0)
    want = p.sigma_k * mon.prediction_sigma(3.0) + p.breakaway_allowance
    assert mon.step(0.02, 5.5, 3.0, 0.0, True, 0.0).reason == Reason.NOT_MOVING
    assert mon.bound == want


def test_retuned_at_run_time_the_next_sample_uses_the_new_parameters() -> None:
    mon = robust()
    mon.step(0.01, 5.5, 3.0, 0.004, True, 0.0)
    mon.set_params(MonitorParams(sigma_k=1.0))
    mon.step(0.02, 5.5, 3.0, 0.004, True, 0.00004)
    assert mon.bound == 1.0 * mon.prediction_sigma(3.0) + mon.params.breakaway_allowance


def test_a_copy_keeps_its_own_sensor_health() -> None:
    a = robust()
    a.step_sensor(0.01, 0.01, 1, 5.5, 3.0, 0.1, 0.004, True)
    b = a.copy()
    for k in range(2, 40):
        t = 0.01 * k
        assert a.step_sensor(t, t, k, 5.5, 3.0, 0.1 * k, 0.004, True) == \
            b.step_sensor(t, t, k, 5.5, 3.0, 0.1 * k, 0.004, True)


@pytest.mark.parametrize("settle", [0.0, 0.001])
def test_when_a_flagged_anomaly_ends_the_sample_is_judged_on_the_reference(
        settle: float) -> None:
    """The first normal sample after a flagged anomaly is predicted from the reference
    (re-anchored before it is judged); with persistence 1 the tally has run out on it.
    Nothing is learned (reason settling) until the blade is settle_length past where the
    anomaly ended; the first sample there is learned (with 0, the very next one)."""
    mon = robust(run_in=0.0, persistence=1, settle_length=settle)
    rng = np.random.default_rng(2)
    k = 0
    for k in range(1, 1500):  # a long normal cut: tracker and reference drift apart
        fn = 3.0 + 0.5 * math.sin(0.01 * k)
        mon.step(0.01 * k, 0.4 * fn + 4.5 + rng.normal(0, 0.1), fn, 0.004, True, 4e-5 * k)
    assert mon.estimate != mon.reference
    j = k + 1  # one bunching sample, flagged (persistence 1)
    out = mon.step(0.01 * j, 15.0, 3.0, 0.004, True, 4e-5 * j)
    assert out.condition == Condition.BUNCHING
    assert mon.estimate != mon.reference  # not re-anchored while the anomaly lasts
    rm, rc = mon.reference
    fn = 3.0
    out = mon.step(0.01 * (j + 1), 0.4 * fn + 4.5, fn, 0.004, True, 4e-5 * (j + 1))
    assert out.f_t_hat == rm * abs(fn) + rc  # re-anchored before it was judged
    assert out.condition == Condition.NORMAL and mon.estimate == (rm, rc)
    end = 4e-5 * (j + 1)
    reasons = []
    for i in range(j + 2, j + 60):
        out = mon.step(0.01 * i, 0.4 * fn + 4.5, fn, 0.004, True, 4e-5 * i)
        assert out.condition == Condition.NORMAL
        reasons.append((4e-5 * i < end + settle, out.reason))
    assert all(r == Reason.SETTLING for inside, r in reasons if inside)
    assert all(r == Reason.UPDATED for inside, r in reasons if not inside)
    assert sum(inside for inside, _ in reasons) == (24 if settle else 0)


def test_after_contact_is_lost_and_regained_the_first_sample_is_learned() -> None:
    mon = robust(run_in=0.0)
    k = 0
    for k in range(1, 300):
        mon.step(0.01 * k, 5.68, 3.0, 0.004, True, 4e-5 * k)
    assert mon.step(0.01 * (k + 1), 0.0, 0.0, 0.004, False, 4e-5 * (k + 1)).reason == \
        Reason.NO_CONTACT
    out = mon.step(0.01 * (k + 2), 5.68, 3.0, 0.004, True, 4e-5 * (k + 2))
    assert out.reason == Reason.UPDATED


def _two_learned(dt: float, e_jump: float, **kw):
    """Two consecutive learned samples dt apart whose F_t - mu |F_n| differ by e_jump (and
    whose F_n differ, so the sign in F_t - mu |F_n| matters); returns the monitor, the
    noise variance before the second sample, and the second sample's e minus the first's."""
    mon = robust(run_in=0.0, breakaway_allowance=0.0, **kw)
    m = mon.estimate[0]
    e1 = 5.0
    out = mon.step(1.0, e1 + m * 2.0, 2.0, 0.004, True, 0.0)
    assert out.reason == Reason.UPDATED
    var = mon.noise_sigma ** 2
    m = mon.estimate[0]
    out = mon.step(1.0 + dt, e1 + e_jump + m * 2.5, 2.5, 0.004, True, 0.004 * dt)
    assert out.reason == Reason.UPDATED
    return mon, var, e_jump


def test_the_noise_estimate_learns_half_the_squared_difference_at_rate_dt_over_tau(
        ) -> None:
    mon, var, de = _two_learned(0.01, 0.1, noise_tau=0.5)
    a = 0.01 / 0.5
    assert mon.noise_sigma ** 2 == pytest.approx(var + a * (0.5 * de ** 2 - var), rel=1e-9)


def test_a_jump_in_the_residual_is_clipped_before_it_enters_the_noise_estimate() -> None:
    mon, var, de = _two_learned(0.01, 0.9)
    assert 0.5 * de ** 2 > 25.0 * var  # clipped at 25 times the variance
    assert mon.noise_sigma ** 2 == pytest.approx(var + 0.01 * (25.0 * var - var), rel=1e-9)


def test_after_a_gap_longer_than_tau_the_noise_estimate_takes_the_new_difference() -> None:
    mon, var, de = _two_learned(2.0, 0.3)
    assert mon.noise_sigma ** 2 == pytest.approx(min(0.5 * de ** 2, 25 * var), rel=1e-9)


def test_an_update_making_mu_negative_holds_mu_and_is_reported_on_the_sample() -> None:
    # (mu_min = 0: F_t = 1 N at F_n = 10 N is otherwise below any tape, a SLIDING reading.)
    # F_t far below mu0 |F_n| + F_c: the full update asks for mu < 0, so the tracker takes
    # the update holding mu (F_c alone learns); the reference's is rejected whole. With a
    # prior ten times as unsure of F_c the held update takes F_c below fc_min, and the
    # tracker's is rejected whole too.
    p = MonitorParams()
    rv = p.noise0 ** 2 + p.model_sigma ** 2
    e = 1.0 - (p.mu0 * 10.0 + p.fc0)  # the residual, as the monitor computes it
    full = kalman_update(p.mu0, p.fc0, p.p0_mu, 0.0, p.p0_fc, 10.0, e, 0.0, 0.0, rv, 100.0)
    assert full[0] < 0.0
    held = kalman_update_holding_mu(p.mu0, p.fc0, p.p0_mu, 0.0, p.p0_fc, 10.0, e, 0.0, 0.0,
                                    rv, 100.0)
    mon = robust(run_in=0.0, breakaway_allowance=0.0, mu_min=0.0)
    out = mon.step(0.01, 1.0, 10.0, 0.004, True, 0.0)
    assert out.reason == Reason.UPDATED and out.updated is True
    assert mon.estimate == held[:2] and mon.estimate[0] == p.mu0
    assert mon.covariance == ((held[2], held[3]), (held[3], held[4]))
    assert mon.reference == (p.mu0, p.fc0)
    assert out.f_t_hat == 0.56 * 10.0 + 4.0 and out.residual == 1.0 - out.f_t_hat
    assert math.isnan(out.slope) and out.condition == Condition.NORMAL
    wide = kalman_update_holding_mu(p.mu0, p.fc0, p.p0_mu, 0.0, 10 * p.p0_fc, 10.0, e, 0.0,
                                    0.0, rv, 100.0)
    assert wide[1] < p.fc_min
    mon = robust(run_in=0.0, breakaway_allowance=0.0, mu_min=0.0, p0_fc=10 * p.p0_fc)
    out = mon.step(0.01, 1.0, 10.0, 0.004, True, 0.0)
    assert out.reason == Reason.NEGATIVE_ESTIMATE and out.updated is False
    assert mon.estimate == (0.56, 4.0)
    # The rejected sample still reports what it judged.
    assert out.f_t_hat == 0.56 * 10.0 + 4.0 and out.residual == 1.0 - out.f_t_hat
    assert math.isnan(out.slope) and out.condition == Condition.NORMAL


def test_a_small_cutting_force_is_physical() -> None:
    fc_min = MonitorParams().fc_min
    mon = robust(run_in=0.0, breakaway_allowance=0.0, fc0=fc_min)  # fc_min exactly
    out = mon.step(0.01, 0.56 * 2.0 + fc_min, 2.0, 0.004, True, 0.0)
    assert out.reason == Reason.UPDATED and mon.estimate == (0.56, fc_min)


def _first_update(**kw: float) -> tuple[RobustTaskMonitor, object]:
    """A monitor that learns its very first sample (F_t 6 N at F_n 2 N; no run-in, no
    breakaway allowance), and that sample's output."""
    mon = robust(run_in=0.0, breakaway_allowance=0.0, **kw)
    return mon, mon.step(0.01, 6.0, 2.0, 0.004, True, 0.0)


def test_an_update_exactly_at_mu_max_or_fc_min_is_kept_and_one_ulp_beyond_is_rejected():
    """The physical limits by hand, both inclusive: the first sample's update proposes
    (mu*, F_c*) (found with limits far away); mu_max = mu* and fc_min = F_c* keep it, for
    the tracker and the reference alike (both propose the same from the same prior), and
    one ulp tighter rejects it whole (reason negative_estimate, the prior kept)."""
    free, out = _first_update(mu_max=100.0, fc_min=0.0)
    assert out.reason == Reason.UPDATED
    mu, fc = free.estimate
    for kw in ({"mu_max": mu, "fc_min": 0.0}, {"mu_max": 100.0, "fc_min": fc}):
        mon, out = _first_update(**kw)
        assert out.reason == Reason.UPDATED and mon.estimate == (mu, fc)
        assert mon.reference == (mu, fc)
    p = MonitorParams()
    for kw in ({"mu_max": math.nextafter(mu, 0.0), "fc_min": 0.0},
               {"mu_max": 100.0, "fc_min": math.nextafter(fc, 9.0)}):
        mon, out = _first_update(**kw)
        assert out.reason == Reason.NEGATIVE_ESTIMATE and out.updated is False
        assert mon.estimate == (p.mu0, p.fc0) == mon.reference


def test_an_update_to_mu_exactly_zero_is_kept() -> None:
    """mu >= 0 is inclusive: a prior of mu0 = 0 and a sample exactly at its prediction
    (F_t = F_c0) propose mu = 0 exactly, which is learned."""
    mon = robust(run_in=0.0, breakaway_allowance=0.0, mu0=0.0, fc_min=0.0)
    out = mon.step(0.01, 4.0, 2.0, 0.004, True, 0.0)
    assert out.residual == 0.0 and out.reason == Reason.UPDATED
    assert mon.estimate == (0.0, 4.0) == mon.reference


def test_a_pile_up_that_raises_f_n_with_f_t_is_not_absorbed_into_mu() -> None:
    """Independent set 5, trace 197: F_n rose with F_t through a pile-up, so mu |F_n| + F_c
    followed it with mu -> 1.8 (the reference's 2.1) and it was never flagged. Here F_n
    climbs 3 -> 4.5 N over 8 s while F_t climbs by 0.9 N per N of it plus 2 N: the
    estimates stay <= mu_max (1.2) and the pile-up is flagged, with fc_min or without it
    (0); with mu_max 100 and fc_min 0 the tracker's mu passes 1.2 (to 1.4) and nothing is
    flagged. (With mu_max 100 alone the F_c floor rejects the absorption as well.)"""
    t = np.arange(1, 1601) * 0.01
    ramp = np.clip((t - 6.0) / 8.0, 0.0, 1.0)
    f_n = 3.0 + 0.05 * np.sin(2 * np.pi * t / 3.0) + 1.5 * ramp
    f_t = 0.4 * f_n + 4.0 + (0.9 - 0.4) * 1.5 * ramp + 2.0 * ramp
    rng = np.random.default_rng(3)
    f_t = f_t + rng.normal(0.0, 0.05, t.size)
    fc_min = MonitorParams().fc_min
    for mu_max, floor, flagged in ((1.2, fc_min, True), (1.2, 0.0, True),
                                   (100.0, 0.0, False), (100.0, fc_min, True)):
        mon = robust(mu_max=mu_max, fc_min=floor)
        outs = [mon.step(float(a), float(b), float(c), 0.005, True, 0.005 * float(a))
                for a, b, c in zip(t, f_t, f_n, strict=True)]
        mus = [o.mu_hat for o in outs]
        if mu_max == 1.2:
            assert max(mus) <= 1.2 and mon.reference[0] <= 1.2
        elif floor == 0.0:
            assert max(mus) > 1.2 and mon.reference[0] > 1.2
        assert any(o.condition == Condition.BUNCHING for o in outs) is flagged


def test_a_tear_at_the_start_of_a_cut_is_not_learned_as_the_material() -> None:
    """Independent set 4, trace 336: a tear as the run-in ends (F_t ~0.5 N, |F_n| ~0.3 N,
    in contact) sat within the young estimate's wide bound and was learned, F_c -> 0.5 N;
    the rest of the cut then read as BUNCHING. Estimates of F_c below fc_min are rejected.
    (Here the 1 mm run-in ends at sample 34, 3 mm/s.)"""
    def cut(p: MonitorParams) -> RobustTaskMonitor:
        mon = RobustTaskMonitor(p)
        rng = np.random.default_rng(3)
        for k in range(400):
            t, s = 0.01 * (k + 1), 0.003 * 0.01 * k
            tearing = 34 <= k < 234
            f_n = 0.3 if tearing else 3.0
            f_t = 0.5 if tearing else 0.3 * 3.0 + 4.5
            mon.step(t, f_t + rng.normal(0, 0.05), f_n + rng.normal(0, 0.05), 0.003, True, s)
        return mon
    mon = cut(MonitorParams())
    assert mon.estimate[1] >= 1.0 and mon.reference[1] >= 1.0
    mon = cut(MonitorParams(fc_min=0.0))
    assert mon.estimate[1] < 1.0 and mon.reference[1] < 1.0


def test_without_positions_the_front_is_the_speed_integrated_from_zero() -> None:
    """No s given: the robot's odometry, 0 at the first sample, the speed integrated over
    each sample's dt; a steady cut is then judged and learned at its front."""
    mon = robust()
    outs = [mon.step(2.0 + 0.01 * k, 5.68, 3.0, 0.004, True) for k in range(400)]
    assert mon.front == pytest.approx(0.004 * 0.01 * 399, rel=1e-9)
    assert outs[-1].reason == Reason.UPDATED
    assert not any(o.reason == Reason.BEHIND_FRONT for o in outs)


def test_the_breakaway_settles_while_its_allowance_exceeds_a_tenth_of_sigma() -> None:
    """A restart from rest with an allowance of half the prediction's sigma: the sample is
    settling (not learned); the allowance decays with breakaway_tau."""
    mon = robust(run_in=0.0, breakaway_allowance=0.0)
    k = 0
    for k in range(1, 200):
        mon.step(0.01 * k, 5.68, 3.0, 0.004, True, 4e-5 * k)
    s = 4e-5 * k
    for j in range(k + 1, k + 40):  # 0.4 s at rest: the next motion is a restart
        mon.step(0.01 * j, 5.68, 3.0, 0.0, True, s)
    half = 0.5 * mon.prediction_sigma(3.0)
    mon.set_params(mon.params.replace(breakaway_allowance=half))
    out = mon.step(0.01 * (j + 1), 5.68, 3.0, 0.004, True, s + 4e-5)
    assert out.reason == Reason.SETTLING and out.updated is False


# --- the tally's hold on readings that only the static-friction allowance excuses -------
# Default tuning: sigma_k sigma is about 1.2 N here, the rest bound about 4.2 N, so +2 N is
# above k sigma but within the allowance, and +6 N is beyond the rest bound.
def _cut(mon: RobustTaskMonitor, n: int, t0: float, s0: float, extra: float = 0.0,
         speed: float = 0.005) -> tuple[list, float, float]:
    """n samples of a steady cut (F_n = 2 N, F_t = 5 N + extra) from t0, s0."""
    outs = []
    for _ in range(n):
        t0 += 0.01
        s0 += speed * 0.01
        outs.append(mon.step(t0, 5.0 + extra, 2.0, speed, True, s0))
    return outs, t0, s0


def _learned() -> tuple[RobustTaskMonitor, float, float]:
    mon = robust(mu0=0.5, fc0=4.0)
    _, t, s = _cut(mon, 400, 0.0, 0.0)  # 2 s at 5 mm/s: past the run-in, the prior learned
    return mon, t, s


def test_in_the_run_in_an_excused_reading_holds_a_pending_bunching() -> None:
    """The run-in judges against the full allowance (under the prior's wide covariance
    k sigma is about 7.4 N here, the bound 10.4 N): readings 12 N over the prediction
    alternate with readings 9 N over it (above k sigma, within the allowance). The 9 N
    readings hold the count, so the 12 N ones alone reach `persistence`: flagged at the
    8th of them (sample 15), inside the run-in's first 2 mm; readings 3 N over (under
    k sigma) cancel them as normal readings do."""
    mon = robust(mu0=0.5, fc0=4.0, run_in=0.002)
    flags, t, s = [], 0.0, 0.0
    for k in range(30):
        t += 0.01
        s += 0.005 * 0.01
        out = mon.step(t, 5.0 + (12.0 if k % 2 == 0 else 9.0), 2.0, 0.005, True, s)
        assert out.reason in (Reason.RUN_IN, Reason.ANOMALY)
        flags.append(out.condition)
    assert flags.index(Condition.BUNCHING) == 14
    # Readings 3 N over, under k sigma, are normal: they cancel, and nothing is flagged.
    mon = robust(mu0=0.5, fc0=4.0, run_in=0.002)
    t, s = 0.0, 0.0
    for k in range(30):
        t += 0.01
        s += 0.005 * 0.01
        out = mon.step(t, 5.0 + (12.0 if k % 2 == 0 else 3.0), 2.0, 0.005, True, s)
        assert out.condition == Condition.NORMAL


def test_while_a_breakaway_settles_an_excused_reading_holds_a_pending_bunching() -> None:
    """Seven samples 6 N over the prediction (one short of persistence), a 0.3 s stop with
    F_t 2 N over it (held at rest), then the restart with F_t still 2 N over: while the
    breakaway allowance excuses the 2 N the count holds at 7, so the first restarted
    sample that is itself anomalous (where a twin with persistence 1 flags) is the 8th
    count and flags at once."""
    mon, t, s = _learned()
    outs, t, s = _cut(mon, 7, t, s, extra=6.0)
    assert [o.condition for o in outs] == [Condition.NORMAL] * 7
    rest, t, s = _cut(mon, 30, t, s, extra=2.0, speed=0.0)
    assert all(o.reason == Reason.ANOMALY and o.condition == Condition.NORMAL for o in rest)
    twin = mon.copy()
    twin.set_params(replace(mon.params, persistence=1))
    run, _, _ = _cut(mon, 40, t, s, extra=2.0)
    twin_run, _, _ = _cut(twin, 40, t, s, extra=2.0)
    first = [o.condition for o in twin_run].index(Condition.BUNCHING)
    assert first > 3  # the allowance excused the first few restarted samples
    assert [o.condition for o in run][:first + 1] == [Condition.NORMAL] * first + [
        Condition.BUNCHING]


def test_a_held_reading_reports_what_it_judged() -> None:
    """A reading held for a pending bunching is judged, not learned: its prediction and
    residual are the model's at that sample, its slope the window's, updated False, reason
    ANOMALY, and nothing is flagged on it."""
    mon, t, s = _learned()
    _, t, s = _cut(mon, 3, t, s, extra=6.0)
    mu, fc = mon.estimate
    out = mon.step(t + 0.01, 7.0, 2.0, 0.0, True, s)  # at rest: +2 N is within the allowance
    assert out.condition == Condition.NORMAL and out.reason == Reason.ANOMALY
    assert out.updated is False
    assert out.f_t_hat == mu * 2.0 + fc and out.residual == 7.0 - out.f_t_hat
    assert out.slope == mon.slope and math.isfinite(out.slope)
    assert (out.mu_hat, out.fc_hat) == (mu, fc)


@pytest.mark.parametrize("where", ["run_in", "rest", "settling"])
def test_a_reading_exactly_at_k_sigma_is_not_excused(where: str) -> None:
    """Exact arithmetic (the prior predicts 5 N, sigma_k = 0 so k sigma is exactly 0, a 1 N
    breakaway allowance, persistence 3): two readings 2 N over the prediction make a
    bunching pending; a reading exactly on the prediction (r = 0 = k sigma) in the run-in,
    at rest or while the breakaway settles is not excused, so it takes one count off, and
    the flag comes at the fifth sample, not the fourth."""
    mon = robust(**{**EXACT, "breakaway_allowance": 1.0, "persistence": 3,
                    "run_in": 0.01 if where == "run_in" else 0.0})
    third_speed = 0.0 if where == "rest" else 0.005
    samples = [(7.0, 0.005), (7.0, 0.005), (5.0, third_speed), (7.0, 0.005), (7.0, 0.005)]
    t, s, conds = 0.0, 0.0, []
    for f_t, v in samples:
        t += 0.01
        s += v * 0.01
        conds.append(mon.step(t, f_t, 2.0, v, True, s).condition)
    assert conds == [Condition.NORMAL] * 4 + [Condition.BUNCHING]


def _rest_then_restart(rest_samples: int, advance: float) -> Reason:
    """Exact binary arithmetic (0.25 s samples, slow_motion_threshold 0.25 m/s, rest_time
    1 s): 8 samples moving at 1 m/s, `rest_samples` standing still, then one sample
    `advance` further on; returns that sample's reason. The motion test's span is four
    intervals (1 s): the rest starts at the first still sample whose span holds no motion
    (the fourth, t = 3.0 s)."""
    mon = robust(run_in=0.0, slow_motion_threshold=0.25, rest_time=1.0)
    for k in range(1, 9):
        mon.step(0.25 * k, 5.5, 3.0, 1.0, True, 0.25 * k)
    for k in range(9, 9 + rest_samples):
        mon.step(0.25 * k, 5.5, 3.0, 0.0, True, 2.0)
    k = 9 + rest_samples
    return mon.step(0.25 * k, 5.5, 3.0, 1.0, True, 2.0 + advance).reason


def test_a_rest_of_exactly_rest_time_and_a_move_of_exactly_the_threshold_make_a_restart() -> None:
    """The rest starts at t = 3.0 s; a move at t = 4.0 s (exactly rest_time later) of exactly
    slow_motion_threshold times the span (0.25 m over 1 s) is a restart: the breakaway is
    expected (SETTLING). One sample sooner, or less travel, is not."""
    assert _rest_then_restart(7, 0.25) == Reason.SETTLING
    assert _rest_then_restart(6, 0.25) != Reason.SETTLING
    assert _rest_then_restart(7, 0.24) != Reason.SETTLING


def test_the_breakaway_allowance_never_exceeds_its_full_value() -> None:
    """Position noise may put the blade a hair behind its restart point while it moves:
    the travel since the restart is then negative, and the allowance stays at
    breakaway_allowance (exp of a positive number would exceed it)."""
    p = MonitorParams(estimator="robust", drift_margin=5.0, run_in=0.0)
    mon = RobustTaskMonitor(p)
    for k in range(1, 60):  # a cut, then 0.5 s at rest
        mon.step(0.01 * k, 5.68, 3.0, 0.004 if k < 10 else 0.0, True, 0.00004 * min(k, 9))
    s0 = 0.00004 * 9
    mon.step(0.60, 5.68, 3.0, 0.004, True, s0 + 0.0002)  # the restart (window sees motion)
    mon.step(0.61, 5.68, 3.0, 0.004, True, s0 + 0.0002 - 1e-6)  # a hair behind it
    assert mon.bound <= p.sigma_k * mon.prediction_sigma(3.0) + p.breakaway_allowance



@pytest.mark.parametrize("f_n", [3.0, -10.0])
def test_the_floor_below_any_tape_is_fc_min_plus_mu_min_fn_less_sigma_k_noise(
        f_n: float) -> None:
    """The boundary of `_below_any_tape`, by hand: F_t below fc_min + mu_min |F_n| by more
    than sigma_k times the noise estimate (noise0 before any learning) is below any tape;
    by less, or above, is not. |F_n| of either sign (tension too)."""
    p = MonitorParams()
    mon = robust()
    edge = p.fc_min + p.mu_min * abs(f_n) - p.sigma_k * p.noise0
    fa = abs(f_n)
    assert mon._below_any_tape(edge - 1e-6, fa)
    assert not mon._below_any_tape(edge + 1e-6, fa)
    assert not mon._below_any_tape(p.fc_min + p.mu_min * fa + 1.0, fa)


def test_a_loss_at_exactly_zero_normal_force_is_sliding_and_not_learned() -> None:
    """F_n exactly 0 N in contact (a clamped or dead-banded sensor) with F_t far below any
    tape: Table I's sign test names neither kind, and the reading used to be NORMAL and
    learned (one sample moved the estimate from (0.51, 3.95) to (1.37, 1.38); found by an
    independent review). It reads SLIDING, and the estimate does not move."""
    mon = robust(run_in=0.0, breakaway_allowance=0.0)
    for k in range(200):  # learn a material at 3 N, 5 mm/s
        mon.step(0.01 * (k + 1), 0.5 * 3.0 + 4.0, 3.0, 0.005, True, 0.00005 * (k + 1))
    before = mon.estimate
    out = mon.step(2.01, 0.05, 0.0, 0.005, True, 0.01005)
    assert out.condition == Condition.NORMAL  # pending, one sample
    assert out.reason == Reason.ANOMALY and not out.updated
    assert mon.estimate == before
    for k in range(1, 20):
        out = mon.step(2.01 + 0.01 * k, 0.05, 0.0, 0.005, True, 0.01005 + 0.00005 * k)
    assert out.condition == Condition.SLIDING
