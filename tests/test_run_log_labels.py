"""Scoring labels from the plant's ground truth (`run_log.labels_from_truth`)."""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.monitor.scoring import Label
from mlicut.run_log import labels_from_truth
from mlicut.systems.mli_contact_config import MECHANISM_CODES

B, T, S = 1, 2, 3  # truth_kind codes: bunching, tearing, sliding
PILE, SLIP, WIRE, TEAR = (MECHANISM_CODES[k]
                          for k in ("bunching", "slipping", "hard_obstruction", "tearing"))
DT = 0.01


def _truth(*segments: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples every 10 ms from (kind, mechanism, number of samples) segments."""
    kind = np.concatenate([np.full(n, k) for k, _, n in segments])
    mech = np.concatenate([np.full(n, m) for _, m, n in segments])
    return np.arange(len(kind)) * DT, kind, mech


def _spans(labels: list[Label]) -> list[tuple[str, float, float]]:
    return [(lab.kind, round(lab.start, 9), round(lab.end, 9)) for lab in labels]


def test_a_pile_up_interrupted_by_a_slip_is_one_label_over_it():
    t, kind, mech = _truth((0, 0, 10), (B, PILE, 20), (S, SLIP, 30), (B, PILE, 40), (0, 0, 5))
    assert _spans(labels_from_truth(t, kind, mech)) == [
        ("bunching", 0.1, 1.0), ("sliding", 0.3, 0.6)]
    # Without the mechanism: one label per run of a kind, as before.
    assert _spans(labels_from_truth(t, kind)) == [
        ("bunching", 0.1, 0.3), ("sliding", 0.3, 0.6), ("bunching", 0.6, 1.0)]


def test_two_interruptions_keep_one_pile_up():
    t, kind, mech = _truth((B, PILE, 10), (S, SLIP, 10), (B, PILE, 10), (T, TEAR, 10),
                           (B, PILE, 10))
    assert _spans(labels_from_truth(t, kind, mech)) == [
        ("bunching", 0.0, 0.5), ("sliding", 0.1, 0.2), ("tearing", 0.3, 0.4)]


@pytest.mark.parametrize("segments", [
    # another mechanism after the slip: a wire, not the pile-up resumed
    ((B, PILE, 10), (S, SLIP, 10), (B, WIRE, 10)),
    # a gap of normal cutting between: two anomalies
    ((B, PILE, 10), (S, SLIP, 10), (0, 0, 1), (B, PILE, 10)),
    # the pile-up ended before the slip began
    ((B, PILE, 10), (0, 0, 1), (S, SLIP, 10), (B, PILE, 10)),
])
def test_what_does_not_resume_an_interrupted_anomaly_stays_apart(segments):
    t, kind, mech = _truth(*segments)
    assert len(labels_from_truth(t, kind, mech)) == 3
    assert _spans(labels_from_truth(t, kind, mech)) == _spans(labels_from_truth(t, kind))


def test_no_truth_no_labels():
    assert labels_from_truth(np.array([]), np.array([]), np.array([])) == []
    t, kind, mech = _truth((0, 0, 50))
    assert labels_from_truth(t, kind, mech) == []
