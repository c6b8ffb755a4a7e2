"""Cutting conditions reported by the Task Monitor and reasons the estimator did not update."""

from __future__ import annotations

from enum import IntEnum


class Condition(IntEnum):
    """The monitor's per-sample evaluation of the cut (the paper's Table I, plus FAULT).

    Codes 1-3 are also the scored kinds of the simulated ground truth (the contact plant's
    ``anomaly_truth``, the log's ``truth_kind``), so a condition can be compared with it
    directly. FAULT (4) marks a
    sample the monitor could not use (NaN/inf input or time not increasing).
    """

    NORMAL = 0
    BUNCHING = 1  # cutter motion obstruction (bunching, sinking, hard obstruction)
    TEARING = 2
    SLIDING = 3  # cutter sliding without cutting (the paper's "slippage")
    FAULT = 4

    @property
    def is_anomaly(self) -> bool:
        """True for the three cutting anomalies of Table I (not NORMAL, not FAULT)."""
        return 1 <= self <= 3


class Reason(IntEnum):
    """Why the estimator did (UPDATED) or did not update on a sample.

    ``str(reason)`` and ``reason.label`` give the lower-case name used in CSV and JSON
    (``not_moving``, ``no_contact``, ...).
    """

    UPDATED = 0
    NOT_MOVING = 1
    NO_CONTACT = 2
    LOW_OBSERVABILITY = 3
    ANOMALY = 4
    NEGATIVE_ESTIMATE = 5
    FAULT = 6
    BEHIND_FRONT = 7  # robust detector: re-travelling the slot already cut
    SETTLING = 8  # robust detector: the breakaway after a restart from rest
    # Sensor health (monitor/health.py): the sample is a FAULT for this reason.
    SENSOR_STALE = 9  # no new sensor sample within stale_periods sensor periods
    SENSOR_STUCK = 10  # stuck_samples new samples in a row bit-identical on all axes
    SENSOR_SATURATED = 11  # a force axis at or beyond force_range
    SENSOR_NONFINITE = 12  # a NaN or infinite force reading
    RUN_IN = 13  # robust detector: the blade engaging the tape after the first contact
    LIFTING = 14  # robust detector: |F_n| falling steadily, the blade being lifted out
    RELEARNED = 15  # robust detector: both filters restarted from the prior (a lock-in)

    @property
    def label(self) -> str:
        """Lower-case name, as written to monitor.csv."""
        return self.name.lower()

    def __str__(self) -> str:
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Reason:
        """Inverse of :attr:`label` (``"not_moving"`` -> ``Reason.NOT_MOVING``)."""
        return cls[label.strip().upper()]


# The scored anomaly kinds (the paper's three categories) as spelled in label files, scores
# and logs, by condition code. The contact plant's five mechanisms map onto these
# (mlicut.systems.mli_contact_config.SCORED_KIND).
ANOMALY_KINDS: tuple[str, ...] = ("bunching", "tearing", "sliding")
KIND_OF_CONDITION: dict[int, str] = {
    Condition.BUNCHING: "bunching",
    Condition.TEARING: "tearing",
    Condition.SLIDING: "sliding",
}
CONDITION_OF_KIND: dict[str, Condition] = {v: Condition(k) for k, v in KIND_OF_CONDITION.items()}
