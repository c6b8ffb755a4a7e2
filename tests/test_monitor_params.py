"""MonitorParams: Table II defaults, validation messages, TOML loading."""

import math

import pytest
from mlicut.monitor import InputError, MonitorParams


def test_defaults_are_table_ii_and_issue_values():
    p = MonitorParams()
    assert (p.obstruction_threshold, p.tearing_threshold, p.sliding_threshold) == (1.8, 1.8, 1.8)
    assert p.observability_threshold == 0.30
    assert p.window == 130
    assert p.motion_threshold == 0.001
    assert (p.lambda_mu, p.lambda_fc) == (0.99, 0.98)
    assert (p.contact_threshold, p.mu0, p.fc0, p.p0) == (0.5, 0.56, 4.0, 1.0)
    assert p.estimator == "robust"  # the new default; "paper" is Table II's monitor


@pytest.mark.parametrize("field, value, words", [
    ("lambda_mu", 0.0, ">= 0.5"),
    ("lambda_fc", 1.01, "<= 1.0"),
    # Issue 10: these passed validation and then crashed or hung the monitor.
    ("lambda_mu", 1e-200, ">= 0.5"),  # 1 / lambda^2: ZeroDivisionError
    ("lambda_fc", 1e-200, ">= 0.5"),
    ("window", 10**12, "<= 3000"),  # MemoryError
    ("window", 10**6, "<= 3000"),  # simulate 15x slower
    ("obstruction_threshold", 1e308, "<= 1000"),
    ("force_range", 1e308, "<= 100000"),
    ("sensor_period", 1e-9, ">= 0.0001"),
    ("persistence", 10**9, "<= 10000"),
    ("lambda_mu", math.nan, "finite"),
    ("window", 2, ">= 3"),
    ("window", 130.0, "integer"),
    ("window", True, "integer"),
    ("obstruction_threshold", -0.1, ">= 0"),
    ("tearing_threshold", math.inf, "finite"),
    ("sliding_threshold", "1.8", "number"),
    ("observability_threshold", -1.0, ">= 0"),
    ("motion_threshold", math.nan, "finite"),
    ("contact_threshold", -0.5, ">= 0"),
    ("p0", 0.0, "> 0"),
    ("kalman_r", -1.0, "> 0"),
    ("kalman_q_fc", -1e-3, ">= 0"),
    ("estimator", "ekf", "robust, paper, kalman"),
])
def test_validation_names_field_and_value(field, value, words):
    with pytest.raises(ValueError) as e:
        MonitorParams(**{field: value})
    msg = str(e.value)
    assert f"MonitorParams.{field} = {value!r}" in msg
    assert words in msg


def test_lambda_one_and_zero_thresholds_allowed():
    p = MonitorParams(lambda_mu=1.0, lambda_fc=1.0, observability_threshold=0.0, window=3)
    assert p.lambda_mu == 1.0 and p.window == 3


def test_replace_validates_and_to_dict_roundtrips():
    p = MonitorParams().replace(window=50, estimator="kalman")
    assert p.window == 50 and p.estimator == "kalman"
    assert MonitorParams(**p.to_dict()) == p
    with pytest.raises(ValueError, match="window"):
        p.replace(window=1)


def test_int_values_are_stored_as_float():
    p = MonitorParams(mu0=1, obstruction_threshold=2)
    assert isinstance(p.mu0, float) and isinstance(p.obstruction_threshold, float)


def test_kalman_q_derived_from_forgetting_factors_and_overridable():
    p = MonitorParams()
    q_mu, q_fc = p.kalman_q
    assert q_fc == pytest.approx(0.02 ** 2 / 0.98)
    assert q_mu == pytest.approx(0.01 ** 2 / 0.99 / 9.0)
    assert p.replace(kalman_q_mu=0.5, kalman_q_fc=0.25).kalman_q == (0.5, 0.25)


def test_from_toml_reads_keys(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('obstruction_threshold = 2.5\nwindow = 60\nestimator = "kalman"\n')
    p = MonitorParams.from_toml(f)
    assert (p.obstruction_threshold, p.window, p.estimator) == (2.5, 60, "kalman")
    assert p.tearing_threshold == 1.8  # untouched keys keep their defaults


def test_from_toml_table(tmp_path):
    f = tmp_path / "scenario.toml"
    f.write_text('name = "x"\n[monitor]\nlambda_fc = 0.95\n')
    assert MonitorParams.from_toml(f, table="monitor").lambda_fc == 0.95
    with pytest.raises(InputError, match=r"no \[other\] table"):
        MonitorParams.from_toml(f, table="other")


def test_from_toml_unknown_key_names_file_and_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("obstruction_treshold = 2.0\n")
    with pytest.raises(InputError) as e:
        MonitorParams.from_toml(f)
    assert str(f) in str(e.value) and "'obstruction_treshold'" in str(e.value)
    assert e.value.field == "obstruction_treshold"


def test_from_toml_bad_value_names_file_and_key(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("window = 2\n")
    with pytest.raises(InputError) as e:
        MonitorParams.from_toml(f)
    assert str(f) in str(e.value) and e.value.field == "window" and ">= 3" in str(e.value)


def test_from_toml_syntax_error_and_missing_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("window = \n")
    with pytest.raises(InputError, match="invalid TOML"):
        MonitorParams.from_toml(f)
    with pytest.raises(InputError, match="cannot read"):
        MonitorParams.from_toml(tmp_path / "absent.toml")


def test_the_tape_floor_is_the_domain_s_weakest_tape_as_a_sensor_reads_it() -> None:
    # fc_min and mu_min are derived from the domain (README, item 7): its least F_c less
    # its largest drift and the largest sensor bias, its least mu_k less its largest drift.
    # A domain widened without the floor (or the floor moved without the domain) fails here.
    from mlicut import domain
    p = MonitorParams()
    assert p.fc_min == pytest.approx(domain.FC_RANGE[0] - domain.FC_DRIFT[1] - domain.BIAS[1])
    assert p.mu_min == pytest.approx(domain.MU_RANGE[0] - domain.MU_DRIFT[1])
