"""The flight code at its exact boundaries (written against the survivors of `.ci/mutation`
on monitor/health.py, monitor/task_monitor.py and their neighbours). Drake-free."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams, Reason, TaskMonitor
from mlicut.monitor.health import NEW, REPEAT, SensorHealth


# ---------------------------------------------------------------- sensor health
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_each_axis_saturates_at_the_full_scale_exactly(axis, sign):
    p = MonitorParams()
    f = [1.0, 2.0, 3.0]
    f[axis] = sign * p.force_range
    assert SensorHealth(p).judge(0.001, 0.0, 1, *f) == Reason.SENSOR_SATURATED
    f[axis] = sign * math.nextafter(p.force_range, 0.0)
    assert SensorHealth(p).judge(0.001, 0.0, 1, *f) is NEW


def test_stale_exactly_at_the_budget_is_still_fresh():
    p = MonitorParams()
    limit = p.stale_periods * p.sensor_period
    h = SensorHealth(p)
    assert h.judge(0.0, 0.0, 1, 1.0, 2.0, 3.0) is NEW
    assert h.judge(limit, 0.0, 1, 1.0, 2.0, 3.0) is REPEAT  # age == budget: fresh
    assert h.judge(math.nextafter(limit, 1.0), 0.0, 1, 1.0, 2.0, 3.0) == Reason.SENSOR_STALE


def test_a_nonfinite_sample_breaks_a_run_of_repeats():
    p = MonitorParams(stuck_samples=3)
    h = SensorHealth(p)
    for k in range(3):
        assert h.judge(k * 0.01, k * 0.01, k + 1, 1.0, 2.0, 3.0) is NEW
    assert h.repeats == 2
    assert h.judge(0.03, 0.03, 4, math.nan, 2.0, 3.0) == Reason.SENSOR_NONFINITE
    assert h.repeats == 0
    # The same reading after the NaN starts a new run: it and two repeats are fine, the third
    # repeat is stuck.
    assert [h.judge(0.01 * k, 0.01 * k, k + 1, 1.0, 2.0, 3.0) for k in range(4, 8)] == [
        NEW, NEW, NEW, Reason.SENSOR_STUCK]
    assert h.repeats == 3


def test_a_repeated_sequence_number_is_not_a_repeat_of_the_reading():
    h = SensorHealth(MonitorParams(stuck_samples=2))
    assert h.judge(0.000, 0.0, 1, 1.0, 2.0, 3.0) is NEW
    for k in range(5):  # the loop ticks again on the same sample: never counted
        assert h.judge(0.001 * (k + 1), 0.0, 1, 1.0, 2.0, 3.0) is REPEAT
    assert h.repeats == 0
    assert h.judge(0.01, 0.01, 2, 1.0, 2.0, 3.0) is NEW and h.repeats == 1


# ---------------------------------------------------------------- the monitor's sensor step
def test_step_sensor_passes_the_contact_flag_and_the_sample_time():
    p = MonitorParams()
    m = TaskMonitor(p)
    out = m.step_sensor(0.011, 0.01, 1, 5.0, 3.0, 0.0, 0.005, in_contact=False)
    assert out.reason == Reason.NO_CONTACT and m.last_time == 0.01
    out = m.step_sensor(0.021, 0.02, 2, 5.0, 0.0, 0.0, 0.005, in_contact=True)
    assert out.reason == Reason.LOW_OBSERVABILITY  # in contact by the flag at F_n = 0


def test_a_sensor_fault_reports_the_residual_of_the_faulty_sample():
    p = MonitorParams()
    m = TaskMonitor(p)
    f_hat = p.mu0 * 150.0 + p.fc0
    out = m.step_sensor(0.011, 0.01, 1, 7.0, -150.0, p.force_range, 0.005)
    assert out.condition == Condition.FAULT and out.reason == Reason.SENSOR_SATURATED
    assert out.f_t_hat == pytest.approx(f_hat, rel=1e-15)
    assert out.residual == pytest.approx(7.0 - f_hat, rel=1e-15) and out.abort


# ---------------------------------------------------------------- the FAULT output
def test_a_fault_reports_the_current_slope_and_no_update():
    p = MonitorParams(window=3, estimator="paper")
    m = TaskMonitor(p)
    assert math.isnan(m.step(0.0, 5.0, math.inf, 0.005).slope)  # a FAULT before any sample
    for k in range(3):
        m.step(0.01 * (k + 1), 5.0, 1.0 + k, 0.005)
    out = m.step(0.01, 5.0, 2.0, 0.005)  # time not increasing: FAULT
    assert out.condition == Condition.FAULT and out.reason == Reason.FAULT
    assert out.slope == m.slope and 99.0 < out.slope < 101.0  # 1 N per 10 ms
    assert out.updated is False and out.abort is True


# ---------------------------------------------------------------- run_monitor
def test_run_monitor_output_dtypes_and_an_empty_trace():
    from mlicut.monitor import run_monitor

    want = {"condition": "int8", "reason": "int8", "updated": "bool", "abort": "bool"}
    p = MonitorParams(estimator="paper")
    for n in (0, 3):
        t = [0.01 * k for k in range(n)]
        out = run_monitor(p, t, [5.0] * n, [2.0] * n, [0.005] * n)
        for name in out._fields:
            col = getattr(out, name)
            assert col.shape == (n,) and col.dtype == want.get(name, "float64"), (name, n)


def test_run_monitor_reads_integers_as_floats():
    """Large integer inputs: the window sums in integer arithmetic would differ from the
    float arithmetic of a float trace (the replay of a file gives floats)."""
    from mlicut.monitor import run_monitor

    n = 8
    t = [k * 10 ** 9 for k in range(n)]
    f_n = [99_000 - 7_919 * k * k for k in range(n)]
    f_t = [1 + (k % 3) for k in range(n)]
    p = MonitorParams(estimator="paper", window=3, force_range=1e5, observability_threshold=0.0,
                      contact_threshold=0.0)
    ints = run_monitor(p, t, f_t, f_n, [1] * n)
    floats = run_monitor(p, [float(x) for x in t], [float(x) for x in f_t],
                         [float(x) for x in f_n], [1.0] * n)
    for name in ints._fields:
        assert np.array_equal(getattr(ints, name), getattr(floats, name), equal_nan=True), name
        assert getattr(ints, name).dtype == getattr(floats, name).dtype


def test_run_monitor_passes_contact_flags_with_positions_to_the_robust_detector():
    from mlicut.monitor import run_monitor
    from mlicut.monitor.robust import make_monitor

    n = 5
    t = [0.01 * k for k in range(n)]
    s = [0.001 * k for k in range(n)]
    flags = [False] * n
    out = run_monitor(make_monitor(MonitorParams()), t, [5.0] * n, [3.0] * n, [0.005] * n,
                      flags, s)
    assert out.reason.tolist() == [Reason.NO_CONTACT] * n
    out = run_monitor(make_monitor(MonitorParams()), t, [5.0] * n, [3.0] * n, [0.005] * n,
                      [True] * n, s)
    assert Reason.NO_CONTACT not in out.reason.tolist()


# ---------------------------------------------------------------- params, conditions, estimators
def test_params_from_dict_keeps_the_base_and_names_unknown_keys():
    from mlicut.monitor import InputError

    base = MonitorParams(window=50, mu0=0.3)
    p = MonitorParams.from_dict({"mu0": 0.4}, base=base)
    assert p.window == 50 and p.mu0 == 0.4
    assert MonitorParams.from_dict({"mu0": 0.4}).window == MonitorParams().window
    with pytest.raises(InputError) as e:
        MonitorParams.from_dict({"wndow": 3}, source="p.toml")
    assert str(e.value).startswith("p.toml: 'wndow': unknown monitor parameter (known: ")


def test_params_from_toml_without_the_table_names_the_file(tmp_path):
    from mlicut.monitor import InputError

    f = tmp_path / "p.toml"
    f.write_text("[other]\nmu0 = 0.4\n", encoding="utf-8")
    with pytest.raises(InputError) as e:
        MonitorParams.from_toml(f, table="monitor")
    assert str(e.value) == f"{f}: no [monitor] table" and e.value.path == f
    assert MonitorParams.from_toml(f, table="other").mu0 == 0.4


def test_params_field_names_are_the_dataclass_fields_in_order():
    import dataclasses

    names = MonitorParams.field_names()
    assert names == tuple(f.name for f in dataclasses.fields(MonitorParams))
    assert names[:3] == ("obstruction_threshold", "tearing_threshold", "sliding_threshold")
    assert names == tuple(MonitorParams().to_dict())


def test_reason_labels_round_trip():
    for r in Reason:
        assert str(r) == r.label == r.name.lower()
        assert Reason.from_label(f"  {r.label.upper()} ") is r
    with pytest.raises(KeyError):
        Reason.from_label("nope")


@pytest.mark.parametrize(("m", "c", "valid"), [
    (0.0, 0.0, True), (0.5, 4.0, True), (-1e-300, 4.0, False), (0.5, -1e-300, False),
    (math.inf, 4.0, False), (0.5, math.inf, False), (math.nan, 4.0, False),
    (0.5, math.nan, False),
])
def test_is_valid_estimate(m, c, valid):
    from mlicut.monitor.estimators import is_valid_estimate

    assert is_valid_estimate(m, c) is valid


def test_the_estimator_wrappers_default_to_table_ii():
    from mlicut.monitor.estimators import KalmanEstimator, PaperRLS

    p = MonitorParams()
    rls = PaperRLS()
    assert rls.x.tolist() == [p.mu0, p.fc0] and rls.P.tolist() == [[p.p0, 0.0], [0.0, p.p0]]
    assert rls.g == (1 / p.lambda_mu ** 2, 1 / (p.lambda_mu * p.lambda_fc), 1 / p.lambda_fc ** 2)
    k = KalmanEstimator(1e-4, 1e-3)
    assert k.x.tolist() == [p.mu0, p.fc0] and k.P.tolist() == [[p.p0, 0.0], [0.0, p.p0]]
    assert (k.r, k.p_max) == (p.kalman_r, p.kalman_p_max)


def test_format_table_without_labels_shows_na_rates():
    from mlicut.monitor.scoring import format_table, score

    text = format_table(score([], []))
    assert text.splitlines()[-1] == ("False positive rate n/a (sum FP / sum labeled), "
                                     "false negative rate n/a (sum FN / sum labeled)")


def test_sane_at_each_physical_limit_exactly():
    from mlicut.monitor.task_monitor import SPEED_LIMIT, TIME_LIMIT

    p = MonitorParams()
    fr = p.force_range
    m = TaskMonitor(p)
    assert m.sane(TIME_LIMIT, 0.0, 0.0, 0.0) and m.sane(-TIME_LIMIT, 0.0, 0.0, 0.0)
    assert not m.sane(math.nextafter(TIME_LIMIT, math.inf), 0.0, 0.0, 0.0)
    assert not m.sane(math.nextafter(-TIME_LIMIT, -math.inf), 0.0, 0.0, 0.0)
    assert m.sane(0.0, 0.0, 0.0, SPEED_LIMIT) and m.sane(0.0, 0.0, 0.0, -SPEED_LIMIT)
    for f in (fr, -fr):
        assert not m.sane(0.0, f, 0.0, 0.0) and not m.sane(0.0, 0.0, f, 0.0)
    m.step(1.0, 5.0, 3.0, 0.005)
    assert not m.sane(1.0, 5.0, 3.0, 0.005) and m.sane(math.nextafter(1.0, 2.0), 5.0, 3.0, 0.0)
    # step() inlines the same test: the same verdicts.
    for args in ((TIME_LIMIT, 0.0, 0.0, 0.0), (2.0, fr, 0.0, 0.0), (2.0, 0.0, -fr, 0.0),
                 (2.0, 0.0, 0.0, -SPEED_LIMIT), (-TIME_LIMIT, 0.0, 0.0, 0.0)):
        sane = TaskMonitor(p).sane(*args)
        assert (TaskMonitor(p).step(*args).condition != Condition.FAULT) == sane, args


def test_throttled_and_rejected_outputs_carry_false_and_the_latch_as_bools():
    p = MonitorParams(estimator="paper", window=3, observability_threshold=0.0, mu0=0.5,
                      fc0=4.0)
    m = TaskMonitor(p)
    outs = [m.step(0.0, 5.0, 2.0, 0.0),  # not moving
            m.step(0.01, 5.0, 0.1, 0.005)]  # no contact
    assert [(o.reason, o.updated, o.abort) for o in outs] == [
        (Reason.NOT_MOVING, False, False), (Reason.NO_CONTACT, False, False)]
    assert all(o.updated is False and o.abort is False for o in outs)
    m.step(0.02, 50.0, 2.0, 0.005)  # bunching: the latch
    outs = [m.step(0.03, 5.0, 2.0, 0.0), m.step(0.04, 5.0, 0.1, 0.005)]
    assert all(o.updated is False and o.abort is True for o in outs)
    # A rejected update (a negative F_c from a large negative innovation within the
    # thresholds' reach: thresholds at their maximum).
    q = p.replace(obstruction_threshold=1000.0, sliding_threshold=1000.0, fc0=0.0, mu0=0.0)
    m = TaskMonitor(q)
    for k in range(3):
        out = m.step(0.01 * k, 0.0 if k < 2 else -50.0, 2.0 + k, 0.005)
    assert out.reason == Reason.NEGATIVE_ESTIMATE and out.updated is False
    assert out.abort is False
