"""The vectorized monitor at every exact tie of Table I and its gates, against the scalar
monitor and hand-expected conditions (written against the survivors of `.ci/mutation
monitor/batch.py`): the bit-for-bit comparison of tests/test_monitor_batch.py never puts a
residual, a speed or a slope exactly on its threshold, nor checks the output dtypes."""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams, Reason, TaskMonitor, run_monitor
from mlicut.monitor.batch import ALL_FIELDS, run_monitor_batch

DTYPES = {"condition": np.int8, "reason": np.int8, "updated": np.bool_, "abort": np.bool_}
B, TR, S, N = Condition.BUNCHING, Condition.TEARING, Condition.SLIDING, Condition.NORMAL


def _same(params, t, f_t, f_n, speed, in_contact=None):
    """Batch and scalar agree bit for bit, dtype for dtype; the batch run."""
    batch = run_monitor_batch(params, t, f_t, f_n, speed, in_contact, fields=ALL_FIELDS)
    for p, prm in enumerate(params):
        ref = run_monitor(prm, t, f_t, f_n, speed, in_contact)
        for name in ALL_FIELDS:
            col = getattr(batch, name)
            assert col.dtype == DTYPES.get(name, np.float64), name
            assert col.shape == (len(t), len(params))
            assert np.array_equal(col[:, p], getattr(ref, name), equal_nan=True), (name, p)
    return batch


def _tie_params(**kw):
    # Never observable (threshold 1000 N/s): the estimate stays mu0, fc0 on every sample.
    base = dict(estimator="paper", mu0=0.5, fc0=4.0, obstruction_threshold=2.0,
                tearing_threshold=1.5, sliding_threshold=1.25, motion_threshold=0.001,
                contact_threshold=0.5, observability_threshold=1000.0, window=3)
    return MonitorParams(**(base | kw))


def test_residuals_speed_and_contact_exactly_at_their_thresholds():
    """F̂_t = 0.5·|F_n| + 4 exactly; each sample sits on one threshold (strict: NORMAL)."""
    rows = [  # f_n, f_t, speed, expected
        (2.0, 7.0, 0.005, N),  # r = +2.0 = obstruction threshold
        (2.0, 7.0 + 1e-9, 0.005, B),
        (-2.0, 3.5, 0.005, N),  # r = -1.5 = -tearing threshold, F_n < 0
        (-2.0, 3.5 - 1e-9, 0.005, TR),
        (2.0, 3.75, 0.005, N),  # r = -1.25 = -sliding threshold, F_n > 0
        (2.0, 3.75 - 1e-9, 0.005, S),
        (0.5, 0.0, 0.005, S),  # |F_n| = contact threshold: in contact
        (0.5 - 1e-12, 0.0, 0.005, N),  # just below: no contact
        (2.0, 0.0, 0.001, S),  # speed = motion threshold: moving
        (2.0, 0.0, 0.001 - 1e-12, N),  # just below: not moving
    ]
    f_n, f_t, speed, expect = (list(c) for c in zip(*rows, strict=True))
    t = [0.01 * k for k in range(len(rows))]
    batch = _same([_tie_params(), _tie_params(estimator="kalman")], t, f_t, f_n, speed)
    assert batch.condition[:, 0].tolist() == expect == batch.condition[:, 1].tolist()
    assert batch.reason[7, 0] == Reason.NO_CONTACT and batch.reason[9, 0] == Reason.NOT_MOVING


def test_the_sign_of_f_n_with_the_contact_flag():
    """F_n = 0 in contact is neither tearing nor sliding; 0.5 N is compression (sliding), the
    threshold is not 1 N."""
    f_n = [0.0, 0.0, 0.5, -0.5]
    f_t = [2.0, 6.1, 2.25, 2.25]  # r = -2 (both thresholds crossed), +2.1, -2, -2
    t = [0.0, 0.01, 0.02, 0.03]
    speed = [0.005] * 4
    contact = [True, True, True, True]
    batch = _same([_tie_params()], t, f_t, f_n, speed, contact)
    assert batch.condition[:, 0].tolist() == [N, B, S, TR]
    # The flags decide contact, not |F_n|: False at |F_n| = 2 N is no contact.
    batch = _same([_tie_params()], [0.0, 0.01], [0.0, 0.0], [2.0, 2.0], [0.005] * 2,
                  [False, True])
    assert batch.reason[:, 0].tolist() == [Reason.NO_CONTACT, Reason.ANOMALY]


def _ramp(n=12, rising=True):
    t = [0.01 * k for k in range(n)]
    f_n = [1.0 + (0.25 if rising else -0.25) * k for k in range(n)]
    return t, f_n


@pytest.mark.parametrize("rising", [True, False])
def test_a_slope_exactly_at_the_observability_threshold_is_observable(rising):
    t, f_n = _ramp(rising=rising)
    f_t = [0.5 * abs(f) + 4.0 for f in f_n]
    speed = [0.005] * len(t)
    probe = TaskMonitor(_tie_params())
    slopes = [probe.step(a, b, c, d).slope for a, b, c, d in zip(t, f_t, f_n, speed,
                                                                 strict=True)]
    thr = abs(slopes[2])  # the first full window's slope (~25 N/s)
    assert 20.0 < thr < 30.0
    batch = _same([_tie_params(observability_threshold=thr)], t, f_t, f_n, speed)
    assert batch.reason[2, 0] == Reason.UPDATED and bool(batch.updated[2, 0])
    above = _same([_tie_params(observability_threshold=np.nextafter(thr, 1e3))], t, f_t, f_n,
                  speed)
    assert above.reason[2, 0] == Reason.LOW_OBSERVABILITY


def test_estimates_exactly_zero_are_accepted():
    """mu0 = 0 on data without friction (and F_c = 0 on data without cutting force): every
    innovation is 0, so the updated estimate is exactly 0, which is valid (>= 0)."""
    t, f_n = _ramp()
    speed = [0.005] * len(t)
    for prm, f_t in ((_tie_params(mu0=0.0, observability_threshold=0.0), [4.0] * len(t)),
                     (_tie_params(fc0=0.0, observability_threshold=0.0),
                      [0.5 * f for f in f_n])):
        for est in ("paper", "kalman"):
            p = prm.replace(estimator=est)
            batch = _same([p], t, f_t, f_n, speed)
            assert batch.reason[2:, 0].tolist() == [Reason.UPDATED] * (len(t) - 2)
            assert np.all(batch.mu_hat[2:, 0] * batch.fc_hat[2:, 0] == 0.0)
            out = run_monitor(TaskMonitor(p), t, f_t, f_n, speed)
            assert out.reason[2:].tolist() == [Reason.UPDATED] * (len(t) - 2)


def test_a_cutting_force_estimate_below_1_n_is_valid():
    t, f_n = _ramp()
    f_t = [0.5 * f + 0.3 for f in f_n]
    p = _tie_params(fc0=0.25, observability_threshold=0.0)
    batch = _same([p, p.replace(estimator="kalman")], t, f_t, f_n, [0.005] * len(t))
    assert np.all(batch.updated[2:]) and np.all(batch.fc_hat[2:] < 1.0)


def test_the_kalman_cap_lifts_a_diagonal_below_p_max_to_p_max():
    """p0 = 0.95 below p_max = 1 with q = 0.1: p + q passes the cap, so P- is p_max."""
    t, f_n = _ramp()
    f_t = [0.7 * f + 3.0 for f in f_n]
    p = _tie_params(estimator="kalman", p0=0.95, kalman_p_max=1.0, kalman_q_mu=0.1,
                    kalman_q_fc=0.1, observability_threshold=0.0)
    batch = _same([p, p.replace(p0=0.5)], t, f_t, f_n, [0.005] * len(t))
    assert np.all(batch.updated[2:])


def test_an_overflowing_estimator_is_rejected_as_the_scalar_rejects_it():
    """λ = 0.5 with an unexciting F_n (constant: slope 0, observable at threshold 0): the
    unexcited direction of P grows 4× per update, to inf within a few hundred samples; the
    updates then give inf/NaN, rejected as the scalar rejects them (numpy's overflow and
    invalid-value warnings of the array arithmetic silenced here)."""
    n = 1200
    t = [0.01 * k for k in range(n)]
    f_n = [3.0] * n
    f_t = [0.5 * 3.0 + 4.0 + (0.01 if k % 2 else -0.01) for k in range(n)]
    p = _tie_params(lambda_mu=0.5, lambda_fc=0.5, observability_threshold=0.0)
    with np.errstate(all="ignore"):
        batch = _same([p], t, f_t, f_n, [0.005] * n)
    reasons = set(batch.reason[:, 0].tolist())
    assert Reason.NEGATIVE_ESTIMATE in reasons and Reason.UPDATED in reasons


def test_a_fault_on_the_first_sample_with_only_the_latch_fields():
    t = [0.0, 0.01, 0.02]
    f_n = [2.0, 2.0, 2.0]
    f_t = [float("nan"), 5.0, 5.0]
    for fields in (("condition",), ("condition", "abort", "reason", "updated")):
        batch = run_monitor_batch([_tie_params()], t, f_t, f_n, [0.005] * 3, fields=fields)
        assert batch.condition[:, 0].tolist() == [Condition.FAULT, N, N]
        assert batch.condition.dtype == np.int8
    assert batch.reason[:, 0].tolist() == [Reason.FAULT, Reason.LOW_OBSERVABILITY,
                                           Reason.LOW_OBSERVABILITY]
    assert batch.reason.dtype == np.int8 and batch.updated.dtype == np.bool_
    assert batch.abort[:, 0].tolist() == [True, True, True] and batch.mu_hat is None


def test_the_full_scale_of_a_single_parameter_set_decides_the_faults():
    p = _tie_params(force_range=50.0)
    t = [0.0, 0.01, 0.02, 0.03]
    f_n = [2.0, 60.0, 2.0, 2.0]
    f_t = [5.0, 5.0, 55.0, 5.0]
    speed = [0.005, 0.005, 0.005, 2e3]  # and a speed beyond SPEED_LIMIT
    batch = _same([p], t, f_t, f_n, speed)
    assert batch.condition[:, 0].tolist() == [N, Condition.FAULT, Condition.FAULT,
                                              Condition.FAULT]


def test_integer_traces_give_what_the_scalar_monitor_gives():
    """Integer inputs are read as floats, as run_monitor reads them (large values, so that
    integer and float arithmetic of the window sums would differ)."""
    n = 8
    t = [k * 10 ** 9 for k in range(n)]
    f_n = [99_000 - 7_919 * k * k for k in range(n)]
    f_t = [1 + (k % 3) for k in range(n)]
    speed = [1] * n
    p = _tie_params(force_range=1e5, observability_threshold=0.0, contact_threshold=0.0)
    _same([p], t, f_t, f_n, speed)


@pytest.mark.parametrize(("args", "kw", "message"), [
    (([], [0.0], [0.0], [0.0], [0.0]), {}, "params_list is empty"),
    (([MonitorParams()], [0.0, 1.0], [0.0], [0.0], [0.0]), {},
     "t, f_t, f_n and speed must be 1-D of equal length"),
    (([MonitorParams()], [[0.0]], [[0.0]], [[0.0]], [[0.0]]), {},
     "t, f_t, f_n and speed must be 1-D of equal length"),
    (([MonitorParams()], [0.0], [0.0], [0.0], [0.0], [True, False]), {},
     "in_contact must have the length of t"),
    (([MonitorParams(), MonitorParams(force_range=100.0)], [0.0], [0.0], [0.0], [0.0]), {},
     "all parameter sets must share force_range (it decides the FAULTs)"),
    (([MonitorParams()], [0.0], [0.0], [0.0], [0.0]), {"fields": ("nope", "mu_hat")},
     "unknown output fields ['nope']"),
])
def test_bad_input_messages(args, kw, message):
    with pytest.raises(ValueError) as e:
        run_monitor_batch(*args, **kw)
    assert str(e.value) == message
