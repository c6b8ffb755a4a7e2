"""monitor/'s rules that the survivors of the full mutation run on the final tests left
unpinned (`.ci/mutation` on task_monitor, batch, config, params and health). Drake-free.

No ``from __future__ import annotations``: the config loader reads the annotations of the
schema made in a fixture here as types.
"""

import math
from dataclasses import dataclass
from decimal import Decimal

import numpy as np
import pytest
from mlicut.monitor import Condition, InputError, MonitorParams, Reason, TaskMonitor, run_monitor
from mlicut.monitor.batch import run_monitor_batch, window_pass
from mlicut.monitor.config import construct, load, param
from mlicut.monitor.health import SensorHealth
from mlicut.monitor.task_monitor import SPEED_LIMIT


def _trace(n: int = 300, seed: int = 1) -> tuple[list[float], ...]:
    """A cut at 5 mm/s in contact: f_n varies (observable), f_t = 0.3·|f_n| + 2 + noise (N)."""
    rng = np.random.default_rng(seed)
    t = (0.01 * np.arange(1, n + 1)).tolist()
    f_n = (5.0 + 3.0 * np.sin(0.05 * np.arange(n)) + 0.05 * rng.normal(size=n)).tolist()
    f_t = [0.3 * abs(x) + 2.0 + 0.02 * e for x, e in zip(f_n, rng.normal(size=n), strict=True)]
    return t, f_t, f_n, [0.005] * n


# ---------------------------------------------------------------- params and config
def test_params_type_errors_say_what_the_field_must_be():
    """A window that is not an integer and a threshold that is not a number are refused
    with the class, field, value and the rule in the message."""
    with pytest.raises(ValueError) as e:
        MonitorParams(window=2.5)
    assert str(e.value) == "MonitorParams.window = 2.5: must be an integer number of samples"
    with pytest.raises(ValueError) as e:
        MonitorParams(mu0="0.3")
    assert str(e.value) == "MonitorParams.mu0 = '0.3': must be a number"


@pytest.fixture
def optional_schema():
    @dataclass(frozen=True)
    class Limits:
        span: tuple[float, float] | None = param(None, unit="m", lo=0.0)
        points: tuple[float, ...] = param(())
        n: int = param(1)

        def __post_init__(self) -> None:
            if self.n == 7:
                raise ValueError("seven is refused")  # names no field

    return Limits


def test_an_optional_fixed_array_and_a_free_array_load_as_tuples_of_floats(optional_schema):
    """`tuple[float, float] | None` is read as the tuple it wraps (two numbers, limits
    checked), and `tuple[float, ...]` element by element, each as a float."""
    Limits = optional_schema
    got = load(Limits, {"span": [1, 2.5], "points": [3, 4.5, 6]}, source="f.toml")
    assert got.span == (1.0, 2.5) and all(type(x) is float for x in got.span)
    assert got.points == (3.0, 4.5, 6.0) and all(type(x) is float for x in got.points)
    with pytest.raises(InputError) as e:
        load(Limits, {"span": [1.0, -1.0]}, source="f.toml")
    assert e.value.field == "span" and "must be >= 0.0" in str(e.value)
    with pytest.raises(InputError) as e:
        load(Limits, {"points": [1.0, "x"]}, source="f.toml")
    assert e.value.field == "points[2]"


def test_a_refusal_naming_no_field_is_an_input_error_without_a_field(optional_schema):
    """A class's ValueError that names none of the keys given is reported as an InputError
    of the file with field None (not an internal error)."""
    Limits = optional_schema
    with pytest.raises(InputError) as e:
        construct(Limits, {"n": 7}, source="f.toml")
    assert e.value.field is None and "seven is refused" in str(e.value)


# ---------------------------------------------------------------- TaskMonitor
def test_a_monitor_needs_monitor_params():
    """Anything but MonitorParams is a TypeError naming the type that was given."""
    with pytest.raises(TypeError, match=r"^params must be MonitorParams, not dict$"):
        TaskMonitor({"window": 3})


def test_retuning_changes_the_sensor_health_thresholds_too():
    """set_params passes the new stuck-sensor count to the sensor health: with
    stuck_samples lowered from 10 to 1, the first bit-identical repeat is SENSOR_STUCK."""
    p = MonitorParams()
    mon = TaskMonitor(p)
    mon.set_params(p.replace(stuck_samples=1))
    assert mon.step_sensor(0.001, 0.001, 1, 3.0, 4.0, 0.5, 0.005).reason != Reason.SENSOR_STUCK
    out = mon.step_sensor(0.011, 0.011, 2, 3.0, 4.0, 0.5, 0.005)
    assert out.condition is Condition.FAULT and out.reason == Reason.SENSOR_STUCK


@pytest.mark.parametrize(("f_t", "f_n", "speed", "fault"), [
    (-200.0, 1.0, 0.0, True),  # f_t at minus the full scale: outside
    (math.nextafter(-200.0, 0.0), 1.0, 0.0, False),
    (1.0, 200.0, 0.0, True),  # f_n at the full scale: outside
    (1.0, math.nextafter(200.0, 0.0), 0.0, False),
    (1.0, 1.0, SPEED_LIMIT, False),  # |speed| <= SPEED_LIMIT: inside, at the limit too
    (1.0, 1.0, math.nextafter(SPEED_LIMIT, math.inf), True),
])
def test_step_zero_limits_at_their_exact_edges(f_t, f_n, speed, fault):
    """Step 0: both forces strictly inside ±force_range (200 N by default), the speed
    within ±SPEED_LIMIT inclusive; outside is a FAULT."""
    assert TaskMonitor(MonitorParams()).sane(0.001, f_t, f_n, speed) is (not fault)
    out = TaskMonitor(MonitorParams()).step(0.001, f_t, f_n, speed)
    assert (out.condition is Condition.FAULT) is fault


def test_a_fresh_monitor_is_not_observable_and_the_answer_is_a_bool():
    assert TaskMonitor(MonitorParams()).observable is False


@pytest.mark.parametrize("kept", [0, 1, 2, 7])
def test_retuning_the_window_keeps_the_last_samples_as_a_fresh_monitor_would(kept):
    """A window change keeps the newest samples that fit; the slopes after it are those
    of a monitor built with the new window and fed just those samples (0, 1, 2 or 7 kept)."""
    t, f_t, f_n, speed = _trace(40)
    p = MonitorParams(window=10)
    a = TaskMonitor(p)
    for k in range(kept):
        a.step(t[k], f_t[k], f_n[k], speed[k])
    a.set_params(p.replace(window=5))
    b = TaskMonitor(p.replace(window=5))
    for k in range(max(0, kept - 5), kept):
        b.step(t[k], f_t[k], f_n[k], speed[k])
    assert a.window_samples() == b.window_samples()
    for k in range(kept, 40):
        sa = a.step(t[k], f_t[k], f_n[k], speed[k]).slope
        sb = b.step(t[k], f_t[k], f_n[k], speed[k]).slope
        assert sa == pytest.approx(sb, rel=1e-9, abs=1e-9) or (math.isnan(sa) and math.isnan(sb))


def test_the_window_sums_are_rebuilt_every_eighth_wrap_exactly():
    """Every _REBUILD_EVERY = 8 windows of pushes the running sums are recomputed from the
    buffer, relative to its oldest sample: right after the 8th, 16th and 24th wrap the
    slope is bit for bit that of a fresh monitor fed only the window's samples."""
    w = 5
    rng = np.random.default_rng(7)
    n = 24 * w
    t = (1.0e4 + np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))).tolist()
    f_n = rng.uniform(1.0, 30.0, n).tolist()
    p = MonitorParams(window=w, estimator="paper")
    mon = TaskMonitor(p)
    for k in range(n):
        mon.step(t[k], 0.0, f_n[k], 0.0)
        if (k + 1) % (8 * w) == 0:
            fresh = TaskMonitor(p)
            for j in range(k + 1 - w, k + 1):
                fresh.step(t[j], 0.0, f_n[j], 0.0)
            assert mon.slope == fresh.slope


def test_sensor_health_starts_with_no_repeats():
    assert SensorHealth(MonitorParams()).repeats == 0


# ---------------------------------------------------------------- replays
def test_replays_convert_any_real_numbers_to_floats():
    """run_monitor and run_monitor_batch read the trace as floats: Decimal values (as a
    decimal parser gives them) give the same outputs as their float conversions."""
    t, f_t, f_n, speed = _trace(200)
    dec = [[Decimal(repr(float(x))) for x in col] for col in (t, f_t, f_n, speed)]
    p = MonitorParams(estimator="paper", window=20)
    ref = run_monitor(p, t, f_t, f_n, speed)
    got = run_monitor(p, *dec)
    assert np.array_equal(got.condition, ref.condition)
    assert np.array_equal(got.mu_hat, ref.mu_hat) and np.array_equal(got.fc_hat, ref.fc_hat)
    robust = MonitorParams(window=20)
    s = np.cumsum(np.full(200, 0.005 * 0.01)).tolist()
    ref = run_monitor(robust, t, f_t, f_n, speed, s=s)
    got = run_monitor(robust, t, f_t, f_n, speed, s=[Decimal(repr(float(x))) for x in s])
    assert np.array_equal(got.condition, ref.condition)
    assert np.array_equal(got.mu_hat, ref.mu_hat)
    batch = run_monitor_batch([p], *dec, fields=("condition", "mu_hat"))
    ref = run_monitor_batch([p], t, f_t, f_n, speed, fields=("condition", "mu_hat"))
    assert np.array_equal(batch.condition, ref.condition)
    assert np.array_equal(batch.mu_hat, ref.mu_hat)


def test_window_pass_gives_a_boolean_fault_mask_and_refuses_ragged_columns():
    """window_pass's mask is True exactly at the scalar monitor's FAULT samples (a bool
    array), and columns of different lengths are an error, not a silent truncation."""
    t, f_t, f_n, speed = (np.asarray(c) for c in _trace(60))
    f_t[[10, 30]] = [np.nan, 500.0]
    slope, fault = window_pass(20, t, f_t, f_n, speed)
    assert fault.dtype == bool
    ref = run_monitor(TaskMonitor(MonitorParams(window=20)), t, f_t, f_n, speed)
    assert np.array_equal(fault, ref.condition == int(Condition.FAULT))
    assert np.flatnonzero(fault).tolist()[:2] == [10, 30]
    assert np.array_equal(slope, ref.slope, equal_nan=True)
    with pytest.raises(ValueError):
        window_pass(20, t, f_t, f_n[:-1], speed)

