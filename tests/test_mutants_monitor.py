"""The flight code at its exact boundaries (written against the survivors of `.ci/mutation`
on monitor/health.py, monitor/task_monitor.py and their neighbours). Drake-free."""

from __future__ import annotations

import math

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
