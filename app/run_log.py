"""The per-sample log of a simulated cut and the summary computed from it (no Drake here).

`log.csv` is written in chunks while the simulation runs, so a run that fails halfway keeps
every row it had simulated. Its columns `t, f_t, f_n, speed` are the monitor's inputs as
the robot measured them, so `mlicut replay DIR/log.csv` replays a simulated cut through the
monitor exactly like a hardware trace.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mlicut.monitor.conditions import KIND_OF_CONDITION
from mlicut.monitor.scoring import Label, events_from_conditions, score
from mlicut.systems.operator_plan import OperatorPhase
from mlicut.systems.signals import COLUMNS, INTEGER_COLUMNS, LOGGED_T_SAMPLE

# The layout of log.csv and of the logger's vector: COLUMNS, INTEGER_COLUMNS and
# LOGGED_T_SAMPLE of systems/signals.py.


def rows_from_logger(sample_times: np.ndarray, data: np.ndarray) -> np.ndarray:
    """Rows of COLUMNS from a logger's (times, data columns); rows logged before the
    monitor's first sample (no sample time yet) are dropped."""
    t_sample = data[LOGGED_T_SAMPLE]
    keep = ~np.isnan(t_sample)
    rest = np.delete(data, LOGGED_T_SAMPLE, axis=0)
    return np.vstack((t_sample, rest, sample_times))[:, keep].T


class LogWriter:
    """Appends rows of COLUMNS to a CSV file, flushing after every chunk."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file = self.path.open("w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)
        self._file.flush()
        self.rows = 0

    def append(self, block: np.ndarray) -> None:
        """Write rows of a (n, len(COLUMNS)) array."""
        # Floats in their shortest round-trip form: replaying the log through the monitor
        # must reproduce the on-board monitor bit for bit.
        integer = [c in INTEGER_COLUMNS for c in COLUMNS]
        for row in block:
            self._csv.writerow(
                [str(int(round(v))) if is_int else repr(v) for v, is_int in
                 zip(row.tolist(), integer, strict=True)])
        self._file.flush()
        self.rows += len(block)

    def close(self) -> None:
        self._file.close()


def _run_bounds(codes: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of equal non-zero codes: (code, first index, end index (exclusive))."""
    if len(codes) == 0:
        return []
    change = np.flatnonzero(np.diff(codes)) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [len(codes)]))
    return [(int(codes[a]), int(a), int(b)) for a, b in zip(starts, ends, strict=True)
            if codes[a] != 0]


def plant_time(log: dict[str, np.ndarray]) -> np.ndarray:
    """Times of the plant-side columns (tip motion, true force, truth): `t_log` when the
    log has it (logs of mlicut simulate), else `t`."""
    return log["t_log"] if "t_log" in log else log["t"]


def labels_from_truth(t: np.ndarray, truth_kind: np.ndarray,
                      truth_mechanism: np.ndarray | None = None) -> list[Label]:
    """The ground-truth anomalies of a run as scoring labels (the simulation's 'video').

    The truth names one anomaly at a time, the one that began last (a slip inside a long
    pile-up, then the pile-up again). With `truth_mechanism`, an anomaly interrupted that
    way stays one label: a run that resumes, right after the interruption, the kind and
    mechanism the interrupted run ended with extends it over the interruption, whose own
    label stays (labels then overlap). Without that, the pile-up's first part, often too
    young to be flagged before the slip, would score as a missed anomaly of its own."""
    t = np.asarray(t, dtype=float)
    mech = None if truth_mechanism is None else np.asarray(truth_mechanism).astype(int)
    # [kind, first index, end index (exclusive), mechanism at its last sample]
    found: list[list[int]] = []
    for k, a, b in _run_bounds(np.asarray(truth_kind).astype(int)):
        prev = found[-1] if found else None
        if mech is not None and prev is not None and prev[2] == a:
            # Right after another label: does this one resume what that one interrupted?
            resumed = next((q for q in found[:-1] if q[2] == prev[1] and q[0] == k
                            and q[3] == int(mech[a])), None)
            if resumed is not None:
                resumed[2], resumed[3] = b, int(mech[b - 1])
                continue
        found.append([k, a, b, -1 if mech is None else int(mech[b - 1])])
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0  # a label ends a sample late
    return [Label(KIND_OF_CONDITION[k], float(t[a]), float(t[b - 1] + dt))
            for k, a, b, _ in found]


STOP_HOLD = 0.5  # s a blade must stay below 1 mm/s to count as stopped (not a brief stall)


def first_stop_after(t: np.ndarray, speed: np.ndarray, t0: float, *, threshold: float = 1e-3,
                     hold: float = STOP_HOLD) -> float | None:
    """First time ≥ t0 from which |speed| stays below `threshold` (m/s) for `hold` s.

    The default hold is long enough that the brief stall of a blade meeting a sudden
    bunching (it pushes through a few tenths of a second later) does not count."""
    i0 = int(np.searchsorted(t, t0))
    below = np.abs(speed[i0:]) < threshold
    run_start = None
    for k, b in enumerate(below):
        if b:
            if run_start is None:
                run_start = k
            if t[i0 + k] - t[i0 + run_start] >= hold:
                return float(t[i0 + run_start])
        else:
            run_start = None
    return None


def anomaly_outcomes(log: dict[str, np.ndarray], labels: Sequence[Label], *,
                     horizon: float, resume_lag: float = 0.0) -> list[dict[str, Any]]:
    """Per labeled anomaly: cutter travel along the seam (m) and peak true cutting force (N)
    from its onset over `horizon` s (long enough for the ground's stop to arrive), and when
    the blade stopped.

    The travel ends earlier, `resume_lag` s (the uplink's latency) after the ground
    operator enters RESUMING (column ``operator_phase``) within the horizon: the cut resumed
    after a recovery passes the onset again, and that is not the anomaly's travel; the robot
    cannot move on a resume before it arrives. A stall, however long, does not end it: a
    blade that stops against an anomaly and then breaks through is still travelling
    through it."""
    t, s = plant_time(log), log["s"]
    f_t_true = -log["f_x_true"]
    phase = log.get("operator_phase")
    out = []
    for lab in labels:
        i0 = int(np.searchsorted(t, lab.start))
        i1 = int(np.searchsorted(t, lab.start + horizon))
        if i0 >= len(t):
            continue
        seg = slice(i0, max(i1, i0 + 1))
        i_travel = seg.stop  # the horizon, unless the operator resumes within it
        if phase is not None:
            resuming = phase[i0:i_travel] == OperatorPhase.RESUMING
            entered = np.flatnonzero(resuming[1:] & ~resuming[:-1])
            if entered.size:
                t_resume = t[i0 + 1 + int(entered[0])] + resume_lag
                i_travel = max(min(i_travel, int(np.searchsorted(t, t_resume))), i0 + 1)
        stop = first_stop_after(t, log["s_dot"], lab.start)
        out.append({
            "kind": lab.kind,
            "onset": round(lab.start, 4),
            "end": round(lab.end, 4),
            "travel_after_onset_m": float(np.max(s[i0:i_travel]) - s[i0]),
            "peak_force_after_onset_N": float(np.max(f_t_true[seg])),
            "stopped_at": stop,
            "stop_delay_s": None if stop is None else round(stop - lab.start, 4),
        })
    return out


def summarize(log: dict[str, np.ndarray], *, horizon: float,
              resume_lag: float = 0.0) -> dict[str, Any]:
    """Labels, detections, score, abort timing and per-anomaly outcomes of one run
    (`horizon`, `resume_lag` in s: see :func:`anomaly_outcomes`)."""
    t = log["t"]  # monitor sample times: conditions and aborts
    t_plant = plant_time(log)  # when the plant-side columns (truth, motion) were sampled
    labels = labels_from_truth(t_plant, log["truth_kind"], log.get("truth_mechanism"))
    events = events_from_conditions(t, log["condition"].astype(int))
    sc = score(events, labels)
    abort_rises = np.flatnonzero(np.diff(np.concatenate(([0.0], log["abort"]))) > 0.5)
    aborts = []
    for i in abort_rises:
        t_abort = float(t[i])
        stop = first_stop_after(t_plant, log["s_dot"], t_abort)
        aborts.append({"t": t_abort, "condition": int(log["condition"][i]),
                       "stopped_at": stop,
                       "stop_delay_s": None if stop is None else round(stop - t_abort, 4)})
    return {
        "labeled_anomalies": [{"kind": lab.kind, "start": lab.start, "end": lab.end}
                              for lab in labels],
        "detections": [e.to_dict() for e in events],
        "score": sc.to_dict(),
        "aborts": aborts,
        "first_abort_time": aborts[0]["t"] if aborts else None,
        "anomalies": anomaly_outcomes(log, labels, horizon=horizon, resume_lag=resume_lag),
        "cut_progress_m": float(log["cut_progress"][-1]) if len(t) else 0.0,
        "samples": int(len(t)),
    }


def read_log(path: Path) -> dict[str, np.ndarray]:
    """Columns of a log.csv as float arrays."""
    with Path(path).open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(x) for x in row] for row in reader if row]
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def json_safe(x: Any) -> Any:
    """Replace NaN/inf floats by None, recursively, for strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x
