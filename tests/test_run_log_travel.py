"""The travel after an anomaly's onset (run_log.anomaly_outcomes) on hand-made logs: it ends
when the ground operator resumes, never at a mere stall."""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.monitor.scoring import Label
from mlicut.run_log import anomaly_outcomes
from mlicut.systems.operator_plan import OperatorPhase

DT = 0.01


def _log(s_mm: np.ndarray, phase: np.ndarray) -> dict[str, np.ndarray]:
    t = np.arange(s_mm.size) * DT
    s = s_mm / 1000.0
    return {"t": t, "s": s, "s_dot": np.gradient(s, DT), "f_x_true": np.zeros_like(t),
            "operator_phase": phase.astype(float)}


def _ramp(t: np.ndarray, t0: float, t1: float, a: float, b: float) -> np.ndarray:
    return a + (b - a) * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def test_the_cut_resumed_after_a_recovery_is_not_the_anomalys_travel() -> None:
    """Onset at 2 s: the blade goes 1 mm and stops, backs off 2 mm, and after the operator
    enters RESUMING at 4 s the resumed cut (from 4.5 s) passes the onset by 5 mm within the
    horizon. The travel is the 1 mm before the recovery, with the resume reaching the robot
    0.3 s after it was sent; without the phase column, the 5 mm. With a lag longer than
    the wait before the resumed cut, the travel runs until the lag is over (1.2 s: up to
    the sample before 5.2 s, 1.76 mm past the onset)."""
    t = np.arange(0, 10, DT)
    s = (_ramp(t, 0.0, 2.0, 0.0, 10.0) + _ramp(t, 2.0, 2.2, 0.0, 1.0)
         - _ramp(t, 3.0, 3.5, 0.0, 2.0) + _ramp(t, 4.5, 6.0, 0.0, 6.0))
    phase = np.full(t.size, int(OperatorPhase.CUTTING))
    phase[(t >= 2.5) & (t < 3.0)] = OperatorPhase.STOPPED
    phase[(t >= 3.0) & (t < 4.0)] = OperatorPhase.BACKING_OFF
    phase[(t >= 4.0) & (t < 4.5)] = OperatorPhase.RESUMING
    log = _log(s, phase)
    (a,) = anomaly_outcomes(log, [Label("sliding", 2.0, 2.5)], horizon=5.0, resume_lag=0.3)
    assert a["travel_after_onset_m"] == pytest.approx(0.001, abs=1e-12)
    (a,) = anomaly_outcomes(log, [Label("sliding", 2.0, 2.5)], horizon=5.0, resume_lag=1.2)
    assert a["travel_after_onset_m"] == pytest.approx(0.00176, abs=1e-9)
    del log["operator_phase"]
    (a,) = anomaly_outcomes(log, [Label("sliding", 2.0, 2.5)], horizon=5.0)
    assert a["travel_after_onset_m"] == pytest.approx(0.005, abs=1e-12)


def test_a_stall_does_not_end_the_travel() -> None:
    """The blade stalls 1 s against a pile-up 1 mm after its onset, then breaks through and
    goes 4 mm more, the operator cutting throughout: all 5 mm are the anomaly's travel. An
    operator already RESUMING at the onset (a later anomaly met on the resumed cut) does not
    end it either."""
    t = np.arange(0, 10, DT)
    s = _ramp(t, 0.0, 2.0, 0.0, 10.0) + _ramp(t, 2.0, 2.2, 0.0, 1.0) + _ramp(t, 3.2, 4.0, 0.0, 4.0)
    for first in (OperatorPhase.CUTTING, OperatorPhase.RESUMING):
        phase = np.full(t.size, int(OperatorPhase.CUTTING))
        phase[t < 2.5] = first
        (a,) = anomaly_outcomes(_log(s, phase), [Label("bunching", 2.0, 4.0)], horizon=5.0)
        assert a["travel_after_onset_m"] == pytest.approx(0.005, abs=1e-12)
