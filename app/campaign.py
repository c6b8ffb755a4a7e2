"""The evaluation campaign: the paper's 22-trial experiment (Section IV) in simulation.

Pieces, each usable alone (no pydrake at import time; trials import it in their worker):

- **Design** (:func:`design_trials`): N seeded trial scenarios after the paper's design.
- **Execution** (:func:`execute`): run tasks in a process pool (default), in-process
  (``workers=0``) or on a Dask cluster (``scheduler=ADDRESS``), with a progress bar on
  stderr. Every task is a pure function of its arguments (its own seed, its own folder, no
  shared RNG) and results are sorted by trial index, so the tables do not depend on the
  executor or the worker count. A task that raises is returned as a failure record with
  its seed and traceback; the others complete.
- **One trial** (:func:`run_trial`): simulate with the monitor in the loop, then (``compare``)
  without it up to the first labeled onset + the measuring horizon, optionally replay the
  kalman estimator on the recorded log, and reduce everything to a JSON-able record
  (also written as ``trial.json`` in the trial folder as soon as it is known).
- **Fault trials** (:func:`design_fault_trials`, ``mlicut evaluate --faults``): one trial
  per injectable sensor fault, appended after the paper's trials; :func:`fault_hold`
  measures from the log whether the motion gate held within ``FAULT_HOLD_LIMIT`` (20 ms)
  of the fault's onset, and a miss is a failure in their own table.
- **Records**: a trial's result is a typed :class:`~mlicut.campaign_records.TrialResult`,
  campaign.json a :class:`~mlicut.campaign_records.CampaignRecord` (mlicut.campaign_records).
- **Aggregation** (:func:`build_tables`, :func:`format_report`, :func:`plot_campaign`):
  Table III (per kind labeled / FP / FN, the overall FP and FN rates), Tables IV and V
  (steady-state estimates), the monitor-on versus monitor-off travel and peak force after
  onset.

Definitions used by the tables (the paper leaves them to the reader):

- **Steady state** of a trial: the median of the estimates mu_hat and F_c_hat over the last
  third of the samples at which the estimator updated, provided it updated on at least
  ``MIN_UPDATES`` samples (0.5 s at 100 Hz); F_t,steady = 3 N x mu_steady + F_c,steady
  (the paper's normalisation at the force-control set point). The last third, not the last
  sample: a forgetting-factor RLS jitters sample to sample; the median of its settled part
  is what the paper's "steady state" plots show.
- **Force-control trial with variation** (Table IV): a force-control trial whose estimator
  updated on at least ``MIN_UPDATES`` samples - measured from the log, as the paper judged
  "sufficient normal force variation to enable parameter updates" from the data. The
  design's intent (``cut.excitation = true``) is reported alongside.
- **Completed** (Table V): the cut front reached the planned end of the cut (within
  ``COMPLETE_TOL`` = 3 mm) before the trial ended, and no hard obstruction occurred (the
  paper's "completed without major failure": a hard obstruction is the failure that
  needs a recovery action).
- **Monitor on versus off**: the monitor is on the physical loop only through its abort,
  so both runs are identical up to the first abort. The monitor-off run is therefore
  simulated only up to the monitor-on run's first labeled onset + the horizon
  (2 x link latency + reaction time + 2 s, as ``summary.json``), and the comparison is the
  travel along the seam and the peak true cutting force over that horizon after the
  first labeled anomaly of each trial (later anomalies happen at different times in the two
  runs, so they are not paired).

``--estimator both`` *replays* the kalman estimator on the logs simulated with the paper's
estimator in the loop; it does not re-simulate. The monitor acts on the physics only
through aborts, so the replay sees the same forces - a paired comparison on identical
inputs, at no simulation cost - but the recorded motion stopped at the paper estimator's
detections, not at kalman's: an anomaly kalman would have missed still shows the stop
(and the recovery) caused by the paper estimator's abort. ``--estimator kalman`` alone
puts kalman in the loop.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from mlicut import domain
from mlicut.campaign_records import (
    IN_THE_LOOP,
    REPLAYED,
    CampaignDesign,
    CampaignRecord,
    CampaignTables,
    CampaignTiming,
    Definitions,
    EstimatorResult,
    EstimatorTotals,
    FailedTrial,
    FaultHold,
    OnOffComparison,
    SteadyRow,
    SteadyState,
    SteadyTables,
    TravelAfterOnset,
    TrialCounts,
    TrialFailure,
    TrialLabel,
    TrialOutcome,
    TrialResult,
    TrialRow,
    TrialSpec,
    TrialTiming,
    UnfinishedTrial,
    UnreachedAnomaly,
    UnreachedTrial,
)
from mlicut.diagrams.scenario import (
    DEFAULT_MATERIAL,
    CutSpec,
    LinkSpec,
    OperatorSpec,
    Scenario,
    SensorSpec,
    scenario_to_dict,
)
from mlicut.monitor.conditions import ANOMALY_KINDS, KIND_OF_CONDITION, Condition
from mlicut.monitor.errors import InputError
from mlicut.monitor.scoring import Event, Label, Score, format_table
from mlicut.systems.mli_contact_config import (
    MECHANISM_CODES,
    MECHANISM_OF_CODE,
    SCORED_KIND,
    AnomalySpec,
)
from mlicut.systems.sensor_faults import FAULT_KINDS, BiasStep, FaultWindow, Saturation

# --- definitions (see the module docstring) -------------------------------------------
MIN_UPDATES = 50  # estimator updates (samples) for a steady state to exist
COMPLETE_TOL = 0.003  # m: the cut front within this of the planned end = completed
F_N_REF = 3.0  # N: the paper's normalisation F_t,steady = F_N_REF * mu + F_c
PRIOR = 3.0  # s: a detection up to this long before a label counts (the paper's protocol)

# --- the paper's design (Section IV) ----------------------------------------------------
PAPER_TRIALS = 22
# One slot per paper trial, in an order that puts variety first, so that a short campaign
# (--trials 3) still mixes strategies, force control and anomaly kinds. Per slot:
# (force control, excitation, strategy, bunching-type count, tearing, slipping, flavour).
# Totals over the 22 slots: 9 force control (4 excited), 13 without; 56 bunching-type
# (bunching, sinking, hard obstruction), 21 tearing, 22 slipping - Table III's counts.
# Tearing needs F_n < 0 (Table I), so it is scheduled only in tension; slipping only in
# compression (SLIDING needs F_n > 0). Flavour: one special anomaly or condition.
_SLOTS: tuple[tuple[bool, bool, str, int, int, int, str], ...] = (
    (True, True, "compression", 4, 0, 1, "gradual"),
    (False, False, "tension", 1, 4, 0, ""),
    (False, False, "compression", 3, 0, 2, "hard"),
    (True, False, "compression", 3, 0, 1, "slow"),
    (False, False, "compression", 3, 0, 2, "sinking"),
    (True, True, "tension", 1, 4, 0, ""),
    (False, False, "compression", 3, 0, 1, ""),
    (True, False, "compression", 3, 0, 2, "hard"),
    (False, False, "tension", 1, 3, 0, "slow"),
    (False, False, "compression", 3, 0, 2, "gradual"),
    (True, True, "compression", 3, 0, 1, "sinking"),
    (False, False, "compression", 4, 0, 1, "hard"),
    (True, False, "compression", 3, 0, 2, ""),
    (False, False, "tension", 1, 4, 0, ""),
    (False, False, "compression", 3, 0, 1, "gradual"),
    (True, True, "compression", 3, 0, 1, "hard"),
    (False, False, "compression", 3, 0, 1, "slow"),
    (True, False, "tension", 1, 3, 0, ""),
    (False, False, "compression", 3, 0, 2, "sinking"),
    (False, False, "tension", 1, 3, 0, "gradual"),
    (True, False, "compression", 3, 0, 1, "gradual"),
    (False, False, "compression", 3, 0, 1, "hard"),
)
assert len(_SLOTS) == PAPER_TRIALS
assert sum(s[0] for s in _SLOTS) == 9 and sum(s[0] and s[1] for s in _SLOTS) == 4
assert (sum(s[3] for s in _SLOTS), sum(s[4] for s in _SLOTS),
        sum(s[5] for s in _SLOTS)) == (56, 21, 22)

# Timeline model used to place anomalies and size trials (s). Cutting starts after the
# approach, the 20 mm touch-down at 5 mm/s and the 0.5 s force ramp.
LEAD_TIME = 4.8
MAX_DURATION = 70.0  # s: room for the 7-10 s gradual pile-ups and slow cuts
TIME_MARGIN = 1.15  # trial duration over the timeline model's estimate
# The campaign's link is lab-like (0.3-0.7 s one way, the paper's trials had none): with the
# default 2 s, one abort-recovery cycle costs ~9 s and a trial could hold only two or three
# of the paper's ~4.5 anomalies per trial in 40 s.
LATENCY_RANGE = (0.3, 0.7)
# `mlicut evaluate --estimator`: the monitor in the loop and those replayed on its logs.
IN_LOOP_AND_REPLAYED: dict[str, tuple[str, tuple[str, ...]]] = {
    "all": ("robust", ("paper", "kalman")),
    "both": ("paper", ("kalman",)),
}


# --- fault trials (evaluate --faults; issue 10) -------------------------------------------
# One trial per injectable sensor fault, appended after the paper's trials (indices from
# len(paper trials) on), so the paper trials, their seeds and their tables are unchanged.
# Each is the clean force-control push cut of design slot FAULT_BASE_SLOT (no anomalies)
# with one fault during cutting; a fault the gate does not hold within FAULT_HOLD_LIMIT of
# its onset is a failure in the tables.
FAULT_TRIAL_KINDS = FAULT_KINDS
FAULT_BASE_SLOT = 12  # force control, compression, no special flavour
FAULT_HOLD_LIMIT = 0.020  # s, from the fault's onset to the gate latched
FAULT_AFTER = (1.0, 2.0)  # s of cutting before the fault's onset
FAULT_TAIL = 2.0  # s simulated after the onset: the hold, and the ground's reaction to it


def _trial_rng(campaign_seed: int, index: int) -> np.random.Generator:
    # A generator per trial, from (campaign seed, index): no RNG shared between trials, so
    # designing trial 7 does not depend on how many trials come before it.
    return np.random.default_rng([int(campaign_seed), int(index), 0x6D6C69])


def design_trials(n: int = PAPER_TRIALS, seed: int = 0, *,
                  max_duration: float = MAX_DURATION,
                  max_anomalies: int | None = None) -> list[TrialSpec]:
    """N trial scenarios after the paper's design, deterministic in (n, seed).

    Trial i uses design slot i mod 22 (see ``_SLOTS``), with its own generator from
    (seed, i) for the material (mu 0.3-0.75, F_c 2.5-6 N, as the spread of Tables IV-V),
    speed, link latency, sensor noise, the order, magnitudes and onsets of its anomalies.
    Anomalies are placed along the seam (triggered when the blade reaches them, so they
    happen while cutting) with 1.4-2.4 s of cutting between them; the trial is sized from a
    timeline model (``LEAD_TIME``, one abort-recovery cycle per anomaly) and anomalies that
    would not fit in ``max_duration`` are dropped (recorded in ``notes``).

    Args:
        n: number of trials (>= 1).
        seed: campaign seed (>= 0).
        max_duration: cap on each trial's simulated time (s).
        max_anomalies: optional cap on anomalies per trial (short test campaigns).
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    return [_design_one(i, seed, max_duration, max_anomalies) for i in range(n)]


def _design_one(i: int, campaign_seed: int, max_duration: float,
                max_anomalies: int | None) -> TrialSpec:
    fc, excite, strategy, n_bunch, n_tear, n_slip, flavour = _SLOTS[i % PAPER_TRIALS]
    rng = _trial_rng(campaign_seed, i)
    seed = int(rng.integers(1, 2**31 - 1))
    slow = flavour == "slow"
    # Speeds from the randomized domain (mlicut.domain): slow cuts at 0.8-1.5 mm/s, around
    # the paper's 1 mm/s motion threshold (its two motion-threshold false negatives).
    speed = float(rng.uniform(*(domain.SLOW_SPEED if slow else domain.SPEED)))
    latency = float(rng.uniform(*LATENCY_RANGE))
    reaction = float(rng.uniform(0.6, 1.0))
    backoff = 0.001 if slow else 0.002
    wait = 0.5
    # One abort-recovery cycle (monitor on): detection, downlink, reaction, the operator's
    # 0.5 s stop, back-off, wait, uplink of the resume, 0.5 s hold, and the re-travel of
    # the backed-off slot at the cutting speed (left out before: trials that detected
    # every anomaly then ran out of time a few millimetres short of the end).
    recovery = (2 * latency + reaction + 0.5 + backoff / 0.005 + wait + 0.5 + 0.2
                + backoff / speed)

    kinds: list[str] = ["bunching"] * n_bunch + ["tearing"] * n_tear + ["slipping"] * n_slip
    # The flavour turns one bunching into its special mechanism.
    special = {"hard": "hard_obstruction", "sinking": "sinking"}.get(flavour)
    if special is not None:
        kinds[0] = special
    order = list(rng.permutation(len(kinds)))
    kinds = [kinds[k] for k in order]
    if max_anomalies is not None:
        kinds = kinds[:max_anomalies]

    seam = str(rng.choice(["left", "top", "right"]))
    start = 0.01
    anomalies: list[AnomalySpec] = []
    notes: list[str] = []
    s = start + speed * float(rng.uniform(1.2, 2.0))  # first anomaly after some clean cut
    t_est = LEAD_TIME + (s - start) / speed
    gradual_done = False
    for k, kind in enumerate(kinds):
        duration = float(rng.uniform(1.5, min(3.0, recovery)))
        gradual = kind == "bunching" and ((flavour == "gradual" and not gradual_done)
                                          or rng.random() < 0.1)
        if t_est + recovery + 1.0 > max_duration:
            notes.append(f"dropped {len(kinds) - k} anomalies ({', '.join(kinds[k:])}) "
                         f"that would not fit in {max_duration:g} s")
            break
        spec = _anomaly(kind, s, duration, gradual, rng)
        gradual_done |= gradual
        anomalies.append(spec)
        gap = speed * float(rng.uniform(1.4, 2.4))
        t_est += recovery + gap / speed + (spec.ramp if gradual else 0.0)
        s += gap
    length = (s + max(0.006, 2.0 * speed)) - start  # some clean cut after the last one
    t_est += 2.0
    # A margin over the timeline model: the arm's settling and slowed cutting through an
    # anomaly are not in it; a trial that still does not finish is a failure.
    duration_s = float(min(max_duration, math.ceil(TIME_MARGIN * t_est)))

    # The material from the randomized domain (mlicut.domain), not near the monitor's prior:
    # the paper's monitor is flagged from the first millimetre of a material far from it.
    mu = float(rng.uniform(*domain.MU_RANGE))
    f_c = float(rng.uniform(*domain.FC_RANGE))
    pull = strategy == "tension"
    scenario = Scenario(
        name=f"campaign-{i:02d}",
        seed=seed,
        duration=duration_s,
        cut=CutSpec(seam=seam, strategy=strategy, force_control=fc, force_setpoint=3.0,
                    speed=round(speed, 6), start=start, length=round(length, 5),
                    # A pull cut pulls the hooked tape ~2 mm out (tape 1.5 kN/m: F_n about
                    # -3 N, as the tension scenario); at the push cuts' 0.5-0.8 mm it pulled
                    # only ~-1 N and a tear took |F_n| under the 0.5 N contact threshold.
                    depth=float(rng.uniform(0.0018, 0.0024) if pull
                                else rng.uniform(0.0005, 0.0008)),
                    depth_variation=float(rng.uniform(0.0003, 0.0006)),
                    excitation=excite),
        material=replace(DEFAULT_MATERIAL, mu_k_mean=round(mu, 3), F_c_mean=round(f_c, 3),
                         mu_k_amplitude=round(float(rng.uniform(*domain.MU_DRIFT)), 3),
                         F_c_amplitude=round(float(rng.uniform(*domain.FC_DRIFT)), 3)),
        anomalies=tuple(anomalies),
        sensor=SensorSpec(noise=round(float(rng.uniform(*domain.NOISE_SIGMA)), 3),
                          bias=tuple(round(float(b), 3) for b in rng.uniform(*domain.BIAS, 3))),
        link=LinkSpec(latency=round(latency, 3)),
        operator=OperatorSpec(reaction_time=round(reaction, 3), backoff=backoff,
                              resume_wait=wait),
        source=f"<campaign seed {campaign_seed} trial {i}>",
    )
    return TrialSpec(index=i, seed=seed, force_control=fc, excitation=excite,
                     strategy=strategy, flavour=flavour, scenario=scenario,
                     notes=tuple(notes))


def design_fault_trials(first_index: int, seed: int = 0, *,
                        max_duration: float = MAX_DURATION) -> list[TrialSpec]:
    """The fault trials (one per FAULT_TRIAL_KINDS), indices from `first_index`,
    deterministic in (first_index, seed).

    Each is design slot FAULT_BASE_SLOT's cut for the campaign seed without anomalies, with
    its own scenario seed and one sensor fault: its onset 1-2 s into the cut, then a 0.5 s
    dropout or stuck reading, a 20-50 ms NaN burst, 0.2 s at the rails, or a 1 s bias step
    of 2-4 N raising F_t (a phantom bunching: no health check can tell it from a real
    force). The trial ends FAULT_TAIL s after the onset (or at `max_duration`).
    """
    base = _design_one(FAULT_BASE_SLOT, seed, max_duration, max_anomalies=0)
    specs = []
    for k, kind in enumerate(FAULT_TRIAL_KINDS):
        i = first_index + k
        # Apart from paper trial i's stream (--trials above 22 designs one with index i).
        rng = np.random.default_rng([int(seed), int(i), 0x666C74])
        # On a 100 Hz sample instant: the fault's first affected sample is its onset.
        onset = round(LEAD_TIME + float(rng.uniform(*FAULT_AFTER)), 2)
        fault: FaultWindow | BiasStep | Saturation
        if kind in ("dropout", "stuck"):
            fault = FaultWindow(onset, 0.5)
        elif kind == "nan":
            fault = FaultWindow(onset, round(float(rng.uniform(0.02, 0.05)), 3))
        elif kind == "saturation":
            fault = Saturation(onset, 0.2)
        else:  # bias_step: on the tangential axis, -x of T (F_t = -f_x)
            fault = BiasStep(onset, (-round(float(rng.uniform(2.0, 4.0)), 3), 0.0, 0.0), 1.0)
        scenario_seed = int(rng.integers(1, 2**31 - 1))
        sc = base.scenario
        sc = replace(sc, name=f"campaign-{i:02d}-{kind}", seed=scenario_seed,
                     duration=float(min(max_duration, math.ceil(onset + FAULT_TAIL))),
                     sensor=replace(sc.sensor, **{kind: (fault,)}),
                     source=f"<campaign seed {seed} fault trial {i}>")
        specs.append(replace(base, index=i, seed=scenario_seed, scenario=sc, fault=kind))
    return specs


def fault_hold(t: np.ndarray, sensor_fault: np.ndarray, gate_latched: np.ndarray,
               kind: str, limit: float = FAULT_HOLD_LIMIT) -> FaultHold:
    """Whether the gate held the motion within `limit` (s) of a sensor fault's onset,
    from the log's rows (times `t` in s, the sensor's fault truth, the gate's latch).

    The fault truth is that of the sensor's last sample, so the onset is the fault's first
    affected sample. A row holds the state just before its instant's updates, so an onset
    first seen in row i happened in [t[i-1], t[i]) (at t[i-1] when the rows fall on the
    sample instants, as in mlicut's logs) and a latch first seen in row j in
    [t[j-1], t[j]): the hold time is measured as t[j] - t[i-1], an upper bound on the true
    delay (up to one row of slack, never in the fault's favour). A gate already latched at
    the onset counts as held at row i; a fault never seen in the log is a failure.
    """
    faulty = np.flatnonzero(np.asarray(sensor_fault) != 0)
    if not len(faulty):
        return FaultHold(kind=kind, onset_s=None, hold_s=None, limit_s=limit, held=False)
    i = int(faulty[0])
    onset = float(t[i - 1] if i > 0 else t[i])
    latched = np.flatnonzero(np.asarray(gate_latched)[i:] > 0.5)
    if not len(latched):
        return FaultHold(kind=kind, onset_s=onset, hold_s=None, limit_s=limit, held=False)
    hold = round(float(t[i + int(latched[0])]) - onset, 6)  # without the float noise
    return FaultHold(kind=kind, onset_s=onset, hold_s=hold, limit_s=limit,
                     held=hold <= limit + 1e-9)


def _anomaly(kind: str, at: float, duration: float, gradual: bool,
             rng: np.random.Generator) -> AnomalySpec:
    """One anomaly at seam coordinate `at` (m) with a kind-specific random magnitude."""
    if kind == "bunching":
        magnitude = float(rng.uniform(2.5, 5.0))  # N added to the resistance
    elif kind == "sinking":
        magnitude = float(rng.uniform(3.0, 5.0))  # N at the reference depth
    elif kind == "hard_obstruction":
        # Barrier stiffness, N/m: a wire under compliant MLI layers (the obstruction
        # scenario's 1.5e4). At 3-8e4 the blade stopped within one 10 ms sensor sample, so
        # the monitor saw F_t rise only once the blade was below the motion threshold.
        magnitude = float(rng.uniform(1.2e4, 2.5e4))
    elif kind == "tearing":
        # Fraction of tape tension lost; at most 70 % (as the tension scenario) so that
        # |F_n| stays above the monitor's 0.5 N contact threshold during the tear.
        magnitude = float(rng.uniform(0.4, 0.7))
    else:  # slipping
        magnitude = float(rng.uniform(0.7, 1.0))  # fraction of F_c lost
    # A gradual pile-up rises over the domain's 7-10 s (mlicut.domain.GRADUAL_RISE): slow
    # enough for the paper's forgetting-factor estimator (lambda_Fc = 0.98, ~0.5 s memory)
    # to absorb it into F_c_hat.
    ramp = round(float(rng.uniform(*domain.GRADUAL_RISE)), 3) if gradual else 0.0
    return AnomalySpec(kind=kind, at=round(at, 5), duration=round(duration + ramp, 3),
                       magnitude=round(magnitude, 4 if magnitude < 100 else 0),
                       onset="gradual" if gradual else "sudden", ramp=ramp)


def scheduled_counts(specs: Iterable[TrialSpec]) -> dict[str, int]:
    """Scheduled anomalies per scored kind (bunching includes sinking, hard obstruction)."""
    return _count_by_scored_kind(a.kind for sp in specs for a in sp.scenario.anomalies)


def _count_by_scored_kind(mechanisms: Iterable[str]) -> dict[str, int]:
    """Anomalies per scored kind, and how many of them are hard obstructions."""
    out = {k: 0 for k in ANOMALY_KINDS} | {"hard_obstruction": 0}
    for m in mechanisms:
        out[KIND_OF_CONDITION[SCORED_KIND[m]]] += 1
        out["hard_obstruction"] += m == "hard_obstruction"
    return out


# --- scenario as TOML (so a trial can be re-run alone with `mlicut simulate`) ----------

def _toml_value(v: Any) -> str:
    if isinstance(v, np.generic):  # numpy scalars (repr "np.float64(1.2)" is not TOML)
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(doc: dict[str, Any], header: str = "") -> str:
    """A small TOML writer for flat tables and arrays of tables (scenarios, parameters)."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    plain = {k: v for k, v in doc.items() if not isinstance(v, dict | list)
             or (isinstance(v, list) and not (v and isinstance(v[0], dict)))}
    for k, v in plain.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for k, v in doc.items():
        if k in plain:
            continue
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
        else:
            for item in v:
                lines.append(f"\n[[{k}]]")
                lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in item.items())
    return "\n".join(lines) + "\n"


# --- executors --------------------------------------------------------------------------

class Progress:
    """A one-line progress bar on stderr (a line per update when stderr is not a tty)."""

    def __init__(self, total: int, label: str = "trials", stream=None,
                 enabled: bool = True) -> None:
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, done: int, failed: int = 0, last: str = "") -> None:
        """Redraw after a task finished."""
        if not self.enabled:
            return
        wall = time.perf_counter() - self.t0
        width = 24
        filled = int(round(width * done / max(self.total, 1)))
        eta = wall / done * (self.total - done) if done else float("nan")
        msg = (f"[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} {self.label}"
               + (f" ({failed} failed)" if failed else "")
               + f"  {wall:5.0f} s" + (f", ~{eta:.0f} s left" if done < self.total and done
                                        else "") + (f"  {last}" if last else ""))
        if self.tty:
            self.stream.write("\r" + msg.ljust(100) + ("\n" if done >= self.total else ""))
        else:
            self.stream.write(msg + "\n")
        self.stream.flush()


def _safe_call(fn: Callable[[dict[str, Any]], Any], task: dict[str, Any]) -> Any:
    """Run one task; an exception becomes a TrialFailure (the campaign goes on). The result
    (a record with ``index``, ``status`` and ``with_task_wall``) gets the task's wall time."""
    t0 = time.perf_counter()
    try:
        out = fn(task)
    except Exception as e:  # noqa: BLE001 - any failure of one trial is reported, not fatal
        return TrialFailure(index=task["index"], seed=task.get("seed"),
                            error=f"{type(e).__name__}: {e}",
                            traceback=traceback.format_exc(),
                            timing=TrialTiming(task_wall_s=round(time.perf_counter() - t0, 3)))
    return out.with_task_wall(round(time.perf_counter() - t0, 3))


def default_workers() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# Seconds a Dask scheduler has to accept the connection and answer (`check_scheduler`,
# and the Client's own connection); a refused port fails after it, not after Dask's 30 s.
SCHEDULER_TIMEOUT = 10.0


def check_scheduler(address: str, timeout: float | None = None) -> None:
    """Prove a Dask scheduler answers at `address` before a campaign starts.

    A malformed address fails at once; a refused port, an unknown host or a port that
    accepts but never answers (plain ``Client`` would wait for ever) fail after `timeout`
    seconds (default SCHEDULER_TIMEOUT): the scheduler must accept the connection and
    answer an ``identity`` request as a scheduler within it.

    Raises:
        InputError: one line naming ``--scheduler`` and what went wrong.
    """
    import asyncio

    from distributed.comm import connect, parse_address, parse_host_port

    timeout = SCHEDULER_TIMEOUT if timeout is None else timeout

    def bad(why: str) -> InputError:
        return InputError(f"{address!r}: {why}", field="--scheduler")

    try:
        scheme, loc = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(loc)
            if not host or not 0 < int(port) < 65536:
                raise ValueError("expected tcp://HOST:PORT with a port in 1-65535")
    except (ValueError, TypeError) as e:
        raise bad(f"not a scheduler address ({str(e).splitlines()[0]})") from None

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            await comm.close()

    try:
        info = asyncio.run(asyncio.wait_for(identity(), timeout))
    except (OSError, TimeoutError) as e:
        what = str(e).splitlines()[0] if str(e) else "no answer"
        raise bad(f"no Dask scheduler answered within {timeout:g} s ({what})") from None
    except Exception as e:  # noqa: BLE001 - a server speaking another protocol
        raise bad(f"not a Dask scheduler ({type(e).__name__}: {e})".splitlines()[0]) from None
    if not (isinstance(info, dict) and info.get("type") == "Scheduler"):
        raise bad("the server there is not a Dask scheduler")


def execute(fn: Callable[[dict[str, Any]], Any], tasks: Sequence[dict[str, Any]],
            *, workers: int | None = None, scheduler: str | None = None,
            progress: Progress | None = None,
            on_result: Callable[[Any], None] | None = None) -> list[Any]:
    """Run `fn` on every task; results in task-index order, whatever the executor.

    Args:
        fn: a module-level function (picklable) of one task dict with an ``index`` key,
            returning a record with ``index``, ``status`` ("ok") and
            ``with_task_wall(seconds)`` (a TrialResult; tune's replay counts); a task that
            raises becomes a TrialFailure.
        tasks: the tasks, submitted in the given order (put the longest first).
        workers: process-pool size; 0 runs in this process (debugging); None = cores.
        scheduler: a Dask scheduler address (``tcp://host:8786``); overrides ``workers``.
        progress: a progress bar to update as tasks finish.
        on_result: called in this process with each result as it arrives.
    """
    call = functools.partial(_safe_call, fn)
    results: dict[int, Any] = {}

    def collect(res: Any) -> None:
        results[res.index] = res
        if on_result is not None:
            on_result(res)
        if progress is not None:
            failed = sum(r.status != "ok" for r in results.values())
            progress.update(len(results), failed, last=f"#{res.index} {res.status}")

    if scheduler:
        from dask.distributed import Client, as_completed

        # as_completed looks the client up as the default one, hence set_as_default.
        # A worker lost mid-trial costs only that trial's time: the scheduler re-runs it on
        # another worker (up to distributed.scheduler.allowed-failures deaths, 3 by
        # default); retries=1 re-runs a trial once more if its task itself errs (an error
        # _safe_call cannot catch). A trial is a pure function of its task, so the tables
        # do not change (tests/test_campaign.py kills a worker mid-run).
        with Client(scheduler, set_as_default=True, timeout=SCHEDULER_TIMEOUT) as client:
            futures = client.map(call, list(tasks), pure=False, retries=1)
            index_of = {f.key: t["index"] for f, t in zip(futures, tasks, strict=True)}
            for fut in as_completed(futures):
                try:
                    res = fut.result()
                except Exception as e:  # noqa: BLE001 - a lost worker, a pickling error
                    res = _lost(tasks, index_of[fut.key], e)
                collect(res)
    elif workers == 0:
        for t in tasks:
            collect(call(t))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        n = workers or default_workers()
        # spawn: a fresh interpreter per worker; forking a parent that may hold threads
        # (Dask, matplotlib) or a Drake context is not safe.
        with ProcessPoolExecutor(max_workers=min(n, len(tasks)) or 1,
                                 mp_context=mp.get_context("spawn"),
                                 initializer=exit_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futs = {pool.submit(call, t): t["index"] for t in tasks}
            for fut in as_completed(futs):
                try:
                    res = fut.result()
                except Exception as e:  # noqa: BLE001 - a crashed worker process
                    res = _lost(tasks, futs[fut], e)
                collect(res)
    return [results[k] for k in sorted(results)]


def exit_with_parent(parent: int, period: float = 0.5) -> None:
    """Pool-worker initializer: end this worker once `parent` (a pid) is gone.

    A campaign stopped by SIGTERM or SIGKILL dies without shutting its pool down, and its
    spawn workers, orphaned, ran on for an hour (session 7), finishing trials into an
    output folder a newer run may be using. Polling the parent's pid every `period` (s)
    works wherever `os.getppid` does, unlike Linux's PR_SET_PDEATHSIG."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period)
        os._exit(1)  # no cleanup: the parent that would collect anything is gone

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _lost(tasks: Sequence[dict[str, Any]], index: int, e: BaseException) -> TrialFailure:
    task = next(t for t in tasks if t["index"] == index)
    return TrialFailure(index=index, seed=task.get("seed"),
                        error=f"worker lost: {type(e).__name__}: {e}", traceback="",
                        timing=TrialTiming())


# --- one trial (runs in a worker) --------------------------------------------------------

def label_hits(events: Sequence[Event], labels: Sequence[Label],
               prior: float = PRIOR) -> list[bool]:
    """Per label, whether an event of its kind overlaps [start - prior, end] (as `score`)."""
    return [any(e.kind == lab.kind and e.start <= lab.end and e.end >= lab.start - prior
                for e in events) for lab in labels]


def steady_state(mu_hat: np.ndarray, fc_hat: np.ndarray,
                 updated: np.ndarray) -> SteadyState:
    """Steady-state estimate (module docstring): medians over the last third of updates."""
    idx = np.flatnonzero(np.asarray(updated) > 0.5)
    if len(idx) < MIN_UPDATES:
        return SteadyState(updates=int(len(idx)), mu=None, fc=None, ft_3n=None)
    tail = idx[len(idx) - max(1, len(idx) // 3):]
    mu = float(np.median(np.asarray(mu_hat)[tail]))
    fc = float(np.median(np.asarray(fc_hat)[tail]))
    return SteadyState(updates=int(len(idx)), mu=mu, fc=fc, ft_3n=F_N_REF * mu + fc)


def _scored(t: np.ndarray, condition: np.ndarray, labels: Sequence[TrialLabel],
            steady: SteadyState, source: str,
            replay_agreement: float | None = None) -> EstimatorResult:
    """One estimator's conditions scored against the trial's labels."""
    from mlicut.monitor.scoring import events_from_conditions, score

    events = events_from_conditions(t, condition.astype(int))
    scoring = [lab.label for lab in labels]
    hits = label_hits(events, scoring)
    hard = [h for h, lab in zip(hits, labels, strict=True)
            if lab.mechanism == "hard_obstruction"]
    return EstimatorResult(score=score(events, scoring, prior=PRIOR), events=tuple(events),
                           label_detected=tuple(hits), hard_obstructions=len(hard),
                           hard_obstructions_caught=int(sum(hard)), steady=steady,
                           source=source, replay_agreement=replay_agreement)


def _first_anomaly(summary: dict[str, Any]) -> dict[str, Any] | None:
    return summary["anomalies"][0] if summary.get("anomalies") else None


def run_trial(task: dict[str, Any]) -> TrialResult:
    """Simulate one trial and reduce it to a TrialResult (see the module docstring), also
    written as ``trial.json`` in the trial folder.

    Task keys: ``index``, ``seed``, ``spec`` (TrialSpec), ``out_dir`` (the trial folder),
    ``compare`` (also fly without the monitor), ``replay`` (estimators to replay on the
    log), optional ``bag`` (also write the monitored run as ``monitor_on.mcap``).
    """
    from mlicut.monitor import MonitorParams, run_monitor
    from mlicut.run_log import json_safe, labels_from_truth, plant_time
    from mlicut.simulate import run_cut

    spec: TrialSpec = task["spec"]
    out = Path(task["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(to_toml(
        scenario_to_dict(spec.scenario),
        header=f"{spec.name} of an mlicut campaign ({spec.category}, {spec.strategy}); "
               f"re-run alone:\n  mlicut simulate --scenario {out / 'scenario.toml'}"))
    scenario = spec.scenario

    # Optional ROS 2 MCAP of the monitored run (mlicut.bags; `mlicut evaluate --bag`).
    on = run_cut(scenario, out / "monitor_on", monitor_enabled=True, record=False,
                 bag=out / "monitor_on.mcap" if task.get("bag") else None)
    log = on.log
    t = log["t"]
    # A label is a run of one scored kind, so two back-to-back bunching-type anomalies
    # (a pile-up running into a wire) make one label: it is a hard obstruction if a wire is
    # anywhere in it (else the hard obstruction would vanish from the count), else the
    # mechanism at its start.
    mech = log["truth_mechanism"].astype(int)
    hard_code = MECHANISM_CODES["hard_obstruction"]
    labels = []
    for lab in labels_from_truth(t, log["truth_kind"], mech):
        i0 = min(int(np.searchsorted(t, lab.start)), len(t) - 1)
        i1 = max(i0 + 1, int(np.searchsorted(t, lab.end, side="right")))
        labels.append(TrialLabel(lab.kind, lab.start, lab.end, "hard_obstruction"
                                 if np.any(mech[i0:i1] == hard_code)
                                 else MECHANISM_OF_CODE.get(int(mech[i0]), "unknown")))
    mechanisms = [lab.mechanism for lab in labels]
    estimator = scenario.monitor.get("estimator", MonitorParams().estimator)
    cut_progress = on.summary["cut_progress_m"]
    planned_end = scenario.cut.start + scenario.cut.length
    # A scheduled anomaly fires when the cut front reaches it; one the blade never reached
    # (the cut stalled, or the trial ended first) is not labeled, and must not vanish.
    reach = float(np.max(log["cut_progress"])) if len(t) else -math.inf
    finished = bool(cut_progress >= planned_end - COMPLETE_TOL)
    # Travel after each labelled onset (m): the monitor's job is to keep it short; the
    # targets differ for gradual pile-ups (<= 5 mm) and the rest (<= 2 mm).
    mech_at = {round(lab.start, 4): lab.mechanism for lab in labels}
    travel = tuple(TravelAfterOnset(
        kind=a["kind"], onset=a["onset"],
        mechanism=_travel_group(mech_at.get(a["onset"], a["kind"]), a["onset"], log, scenario),
        travel_mm=1000 * a["travel_after_onset_m"]) for a in on.summary["anomalies"])
    # The replay of the in-loop estimator on the log: how faithfully the logged inputs
    # (6 significant digits) reproduce the on-board conditions; tune's baseline.
    base = MonitorParams.from_dict({k: v for k, v in scenario.monitor.items()})
    rep = run_monitor(base, t, log["f_t"], log["f_n"], log["speed"])
    estimators = {estimator: _scored(
        t, log["condition"], labels, steady_state(log["mu_hat"], log["fc_hat"], log["updated"]),
        IN_THE_LOOP, float(np.mean(rep.condition == log["condition"].astype(int))))}
    for other in task.get("replay", ()):
        if other == estimator:
            continue
        # The paper's monitor was given 0 while backing off; the log holds the signed
        # speed the robust detector got, which it reads as not moving all the same.
        rp = run_monitor(base.replace(estimator=other), t, log["f_t"], log["f_n"],
                         log["speed"])
        estimators[other] = _scored(t, rp.condition, labels,
                                    steady_state(rp.mu_hat, rp.fc_hat, rp.updated), REPLAYED)

    first = _first_anomaly(on.summary)
    on_off, off_wall = None, None
    if task.get("compare") and first is not None:
        horizon = scenario.onset_horizon
        off_duration = min(scenario.duration, first["onset"] + horizon + 0.5)
        off = run_cut(scenario.with_duration(off_duration), out / "monitor_off",
                      monitor_enabled=False, record=False)
        off_wall = off.summary["wall_time_s"]
        off_first = next((a for a in off.summary["anomalies"] if a["kind"] == first["kind"]),
                         None)
        on_off = OnOffComparison(
            kind=first["kind"], mechanism=mechanisms[0] if mechanisms else "unknown",
            onset_s=first["onset"],
            onset_off_s=None if off_first is None else off_first["onset"],
            travel_mm_on=1000 * first["travel_after_onset_m"],
            travel_mm_off=None if off_first is None
            else 1000 * off_first["travel_after_onset_m"],
            peak_N_on=first["peak_force_after_onset_N"],
            peak_N_off=None if off_first is None else off_first["peak_force_after_onset_N"],
            stop_delay_s_on=first["stop_delay_s"],
            stop_delay_s_off=None if off_first is None else off_first["stop_delay_s"],
            horizon_s=horizon)
    rec = TrialResult(
        index=spec.index, seed=spec.seed, name=spec.name, category=spec.category,
        force_control=spec.force_control, excitation=spec.excitation,
        strategy=spec.strategy, flavour=spec.flavour, duration_s=scenario.duration,
        scheduled=tuple(a.kind for a in scenario.anomalies), labels=tuple(labels),
        estimators=estimators, cut_progress_m=cut_progress, planned_end_m=planned_end,
        aborts=len(on.summary["aborts"]), log=str(Path(spec.name) / "monitor_on" / "log.csv"),
        timing=TrialTiming(on_wall_s=on.summary["wall_time_s"], off_wall_s=off_wall),
        not_reached=tuple(UnreachedAnomaly(a.kind, a.at) for a in scenario.anomalies
                          if a.at is not None and a.at > reach + 1e-9),
        finished=finished, completed=finished and "hard_obstruction" not in mechanisms,
        unfinished_reason=None if finished else _unfinished_reason(
            on.summary, cut_progress, planned_end, scenario.duration),
        travel_after_onset_mm=travel, on_off=on_off,
        fault=fault_hold(plant_time(log), log["sensor_fault"], log["gate_latched"],
                         spec.fault) if spec.fault else None)
    (out / "trial.json").write_text(json.dumps(json_safe(rec.to_json()), indent=2) + "\n")
    return rec


def _travel_group(mechanism: str, onset: float, log: dict[str, np.ndarray],
                  scenario: Scenario) -> str:
    """The mechanism a travel figure is reported under: "gradual" for a bunching whose
    scheduled onset is gradual (the scheduled anomaly whose position along the seam is
    nearest the cut front at the onset: anomalies fire when the front reaches them)."""
    if mechanism != "bunching" or not scenario.anomalies:
        return mechanism
    k = min(int(np.searchsorted(log["t"], onset)), len(log["t"]) - 1)
    front = float(log["cut_progress"][k])
    placed = [a for a in scenario.anomalies if a.at is not None]
    if not placed:
        return mechanism
    nearest = min(placed, key=lambda a: abs(a.at - front))
    return "gradual" if nearest.onset == "gradual" else mechanism


def _unfinished_reason(summary: dict[str, Any], cut_progress_m: float, planned_end_m: float,
                       duration: float) -> str:
    """Why a cut did not reach its planned end (m, m; the trial's duration in s), in one
    line."""
    cut, end = 1000 * cut_progress_m, 1000 * planned_end_m
    aborts = summary["aborts"]
    last = (f"; last abort at {aborts[-1]['t']:.1f} s "
            f"({Condition(aborts[-1]['condition']).name})" if aborts else "")
    return (f"cut {cut:.1f} of {end:.1f} mm when the trial ended at {duration:g} s after "
            f"{len(aborts)} aborts{last}")


# --- campaign ---------------------------------------------------------------------------

@dataclass
class CampaignResult:
    """What `run_campaign` produced."""

    out_dir: Path
    specs: list[TrialSpec]
    results: list[TrialOutcome]  # by trial index
    tables: CampaignTables  # build_tables(results)
    wall_s: float  # s, the whole campaign
    doc: CampaignRecord  # what campaign.json holds


def run_campaign(out_dir: Path, *, trials: int = PAPER_TRIALS, seed: int = 0,
                 specs: list[TrialSpec] | None = None, workers: int | None = None,
                 scheduler: str | None = None, estimator: str = "robust",
                 monitor_overrides: dict[str, Any] | None = None, compare: bool = True,
                 show_progress: bool = True, plots: bool = True,
                 max_duration: float = MAX_DURATION, bag: bool = False,
                 faults: bool = False) -> CampaignResult:
    """Design (unless `specs` is given), run, score and write a campaign into `out_dir`.

    Writes ``campaign.json`` (design, per-trial records, tables, timing), ``tables.txt``
    (Tables III-V and the on/off table as printed), ``campaign.png``, and a folder per
    trial (kept whatever happens to the others).

    Args:
        estimator: "robust", "paper" or "kalman" in the loop, or "all" (robust in the
            loop, paper and kalman replayed on the same logs) or "both" (paper in the loop,
            kalman replayed; see the module docstring).
        monitor_overrides: MonitorParams fields applied to every trial (e.g. a tuned set).
        compare: also fly every trial without the monitor (truncated; module docstring).
        faults: append the fault trials (:func:`design_fault_trials`) after the others.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if specs is None:
        specs = design_trials(trials, seed, max_duration=max_duration)
    if faults:
        specs = list(specs) + design_fault_trials(len(specs), seed, max_duration=max_duration)
    overrides = dict(monitor_overrides or {})
    # "all": the robust detector in the loop, the paper's monitor (RLS and kalman) replayed
    # on the same logs; "both" (the earlier campaigns'): paper in the loop, kalman replayed.
    in_loop, replayed = IN_LOOP_AND_REPLAYED.get(estimator, (estimator, ()))
    overrides["estimator"] = in_loop
    specs = [replace(s, scenario=replace(s.scenario, monitor={**s.scenario.monitor,
                                                              **overrides}))
             for s in specs]
    tasks = [{"index": s.index, "seed": s.seed, "spec": s, "out_dir": str(out_dir / s.name),
              "compare": compare, "replay": list(replayed), "bag": bag}
             for s in specs]
    # Longest first: the pool then finishes with short trials, not one long straggler.
    tasks.sort(key=lambda t: (-t["spec"].scenario.duration, t["index"]))
    t0 = time.perf_counter()
    prog = Progress(len(tasks), "trials", enabled=show_progress)
    results = execute(run_trial, tasks, workers=workers, scheduler=scheduler, progress=prog)
    wall = time.perf_counter() - t0
    tables = build_tables(results)
    n_workers = (None if scheduler else (workers or default_workers()) if workers != 0 else 1)
    doc = CampaignRecord(
        design=CampaignDesign(
            trials=len(specs), seed=seed, estimator=estimator, monitor_overrides=overrides,
            compare=compare, scheduled=scheduled_counts(specs),
            definitions=Definitions(min_updates=MIN_UPDATES,
                                    complete_tolerance_m=COMPLETE_TOL, f_n_ref_N=F_N_REF,
                                    prior_s=PRIOR), faults=faults),
        trials=tuple(specs), results=tuple(results), tables=tables,
        timing=CampaignTiming(
            wall_s=round(wall, 2), workers=n_workers, scheduler=scheduler,
            trials_per_min=round(60.0 * len(results) / wall, 3) if wall else None,
            simulated_s=round(sum(s.scenario.duration for s in specs), 1)))
    doc.write(out_dir / "campaign.json")
    (out_dir / "tables.txt").write_text(format_report(tables) + "\n")
    if plots:
        plot_campaign(out_dir / "campaign.png", results, tables)
    return CampaignResult(out_dir, specs, results, tables, wall, doc)


def load_campaign(path: Path) -> CampaignRecord:
    """campaign.json of a campaign folder (or the file itself), checked
    (:meth:`CampaignRecord.read`: bad input is one InputError naming file and field)."""
    return CampaignRecord.read(path)


# --- tables -----------------------------------------------------------------------------

def build_tables(results: Sequence[TrialOutcome]) -> CampaignTables:
    """Tables III-V and the on/off comparison from trial records (sorted by index)."""
    # Fault trials have their own table; every other table is the paper trials' alone
    # (a fault trial that failed to simulate is counted and listed with the others).
    faulted = [r for r in results if isinstance(r, TrialResult) and r.fault is not None]
    results = [r for r in results if not (isinstance(r, TrialResult) and r.fault is not None)]
    ok = [r for r in results if isinstance(r, TrialResult)]
    failed = tuple(FailedTrial(r.index, r.seed, r.error)
                   for r in results if isinstance(r, TrialFailure))
    order = {"robust": 0, "paper": 1, "kalman": 2}
    estimators = sorted({e for r in ok for e in r.estimators},
                        key=lambda e: (order.get(e, 3), e))
    table3 = {}
    steady = {}
    for est in estimators:
        recs = [r.estimators[est] for r in ok if est in r.estimators]
        table3[est] = EstimatorTotals(
            score=Score.combine(x.score for x in recs),
            hard_obstructions=sum(x.hard_obstructions for x in recs),
            hard_obstructions_caught=sum(x.hard_obstructions_caught for x in recs),
            source=recs[0].source if recs else "")
        rows = [(r, SteadyRow(r.index, r.category, x.steady.updates, x.steady.mu, x.steady.fc,
                              x.steady.ft_3n))
                for r in ok if (x := r.estimators.get(est)) is not None
                and x.steady.mu is not None]
        steady[est] = SteadyTables(
            table4=tuple(row for r, row in rows if r.force_control),
            table5=tuple(row for r, row in rows if not r.force_control and r.completed))
    travel: dict[str, list[float]] = {}
    for r in ok:
        for a in r.travel_after_onset_mm:
            travel.setdefault(a.mechanism, []).append(a.travel_mm)
    return CampaignTables(
        table3=table3, steady=steady,
        on_off=tuple(TrialRow(r.index, r.on_off) for r in ok if r.on_off is not None),
        failed=failed,
        counts=TrialCounts(
            trials=len(results), ok=len(ok), failed=len(failed),
            force_control=sum(r.force_control for r in ok),
            force_control_with_updates=len(steady[estimators[0]].table4) if estimators
            else 0,
            completed_no_fc=sum((not r.force_control) and r.completed for r in ok),
            finished=sum(r.finished for r in ok), no_fc=sum(not r.force_control for r in ok)),
        not_reached=_count_by_scored_kind(a.kind for r in ok for a in r.not_reached),
        unreached_trials=tuple(UnreachedTrial(r.index, tuple(a.kind for a in r.not_reached),
                                              r.cut_progress_m) for r in ok if r.not_reached),
        unfinished=tuple(UnfinishedTrial(r.index, r.unfinished_reason) for r in ok
                         if r.unfinished_reason),
        travel_after_onset_mm={k: tuple(v) for k, v in travel.items()},
        # Only with fault trials: a campaign without them keeps its tables.
        faults=tuple(TrialRow(r.index, r.fault) for r in faulted) if faulted else None)


def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def format_report(tables: CampaignTables) -> str:
    """Tables III-V, the hard-obstruction count and the on/off table, as text."""
    lines: list[str] = []
    c = tables.counts
    lines.append(f"{c.ok} of {c.trials} trials completed the simulation"
                 + (f"; {c.failed} FAILED:" if c.failed else ""))
    for f in tables.failed:
        lines.append(f"  trial {f.index} (seed {f.seed}): {f.error}")
    lines.append(f"cuts finished: {c.finished} of {c.ok}"
                 + ("" if c.finished == c.ok else "; NOT finished (a failure):"))
    for u in tables.unfinished:
        lines.append(f"  trial {u.trial}: {u.reason}")
    for kind, mm in sorted(tables.travel_after_onset_mm.items()):
        lines.append(f"travel after onset, {kind}: max {max(mm):.1f} mm, mean "
                     f"{sum(mm) / len(mm):.1f} mm over {len(mm)} anomalies (in the loop)")
    nr = tables.not_reached
    if any(nr.values()):
        lines.append(f"Scheduled anomalies never reached by the cut front (not labeled, not "
                     f"scored): {nr['bunching']} bunching (incl. {nr['hard_obstruction']} "
                     f"hard obstructions), {nr['tearing']} tearing, {nr['sliding']} sliding")
        for u in tables.unreached_trials:
            lines.append(f"  trial {u.trial} (cut front {1000 * u.cut_progress_m:.1f} "
                         f"mm): {', '.join(u.kinds)}")
    for est, t3 in tables.table3.items():
        lines.append("")
        lines.append(f"Table III - estimator performance, {est} estimator ({t3.source})")
        lines.append(format_table(t3.score))
        lines.append(f"Hard obstructions caught: {t3.hard_obstructions_caught} of "
                     f"{t3.hard_obstructions}")
    for est, st in tables.steady.items():
        for rows, title in ((st.table4, "Table IV - force-control trials with estimator "
                                        f"updates (>= {MIN_UPDATES})"),
                            (st.table5, "Table V - trials without force control that "
                                        "completed")):
            lines.append("")
            lines.append(f"{title}, {est} estimator: {len(rows)} trials")
            lines.append(f"  {'trial':>5s} {'category':>10s} {'updates':>8s} "
                         f"{'mu_steady':>10s} {'Fc_steady':>10s} {'Ft@3N':>8s}")
            for r in rows:
                lines.append(f"  {r.trial:5d} {r.category:>10s} {r.updates:8d} "
                             f"{r.mu:10.2f} {r.fc:10.2f} {r.ft_3n:8.2f}")
    lines.extend(_fault_lines(tables.faults))
    lines.append("")
    lines.append("Monitor on vs off, first labeled anomaly of each trial (over the horizon "
                 "2 x latency + reaction + 2 s)")
    lines.append(f"  {'trial':>5s} {'mechanism':>16s} {'onset':>6s}  {'travel on':>9s} "
                 f"{'off (mm)':>8s}  {'peak on':>7s} {'off (N)':>7s}  {'stop on':>7s} "
                 f"{'off (s)':>7s}")
    for row in tables.on_off:
        r = row.record
        lines.append(f"  {row.trial:5d} {r.mechanism:>16s} {r.onset_s:6.2f}  "
                     f"{_f(r.travel_mm_on, '9.1f')} {_f(r.travel_mm_off, '8.1f')}  "
                     f"{_f(r.peak_N_on, '7.2f')} {_f(r.peak_N_off, '7.2f')}  "
                     f"{_f(r.stop_delay_s_on, '7.2f')} {_f(r.stop_delay_s_off, '7.2f')}")
    paired = [row.record for row in tables.on_off if row.record.travel_mm_off is not None]
    if paired:
        mean = {k: float(np.mean([getattr(r, k) for r in paired]))
                for k in ("travel_mm_on", "travel_mm_off", "peak_N_on", "peak_N_off")}
        lines.append(f"  mean travel after onset: {mean['travel_mm_on']:.1f} mm with the "
                     f"monitor, {mean['travel_mm_off']:.1f} mm without; mean peak F_t "
                     f"{mean['peak_N_on']:.2f} N vs {mean['peak_N_off']:.2f} N "
                     f"({len(paired)} trials)")
    return "\n".join(lines)


def _fault_lines(faults: Sequence[TrialRow[FaultHold]] | None) -> list[str]:
    """The fault trials' table: per trial whether the gate held within the limit."""
    if not faults:
        return []
    held = sum(f.record.held for f in faults)
    limit_ms = 1000 * faults[0].record.limit_s
    lines = ["", f"Sensor-fault trials: the gate held {held} of {len(faults)} faults within "
                 f"{limit_ms:g} ms of the onset"
             + ("" if held == len(faults) else "; NOT held (a failure):"),
             f"  {'trial':>5s} {'fault':>10s} {'onset':>6s} {'hold (ms)':>9s}  verdict"]
    for row in faults:
        f = row.record
        hold = "-" if f.hold_s is None else f"{1000 * f.hold_s:9.0f}"
        onset = "-" if f.onset_s is None else f"{f.onset_s:6.2f}"
        why = ("held" if f.held else "FAILED: " + (
            "fault not in the log" if f.onset_s is None else
            "never held" if f.hold_s is None else f"held after {limit_ms:g} ms"))
        lines.append(f"  {row.trial:5d} {f.kind:>10s} {onset:>6s} {hold:>9s}  {why}")
    return lines


def plot_campaign(path: Path, results: Sequence[TrialOutcome],
                  tables: CampaignTables) -> None:
    """campaign.png: Table III bars, steady estimates, on/off travel and peak force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    kinds = ("bunching", "tearing", "sliding")
    ests = list(tables.table3)
    width = 0.8 / max(1, 3 * len(ests))
    x = np.arange(len(kinds))
    for j, est in enumerate(ests):
        sc = tables.table3[est].score.kinds
        for q, (key, colour) in enumerate((("labeled", "0.6"), ("false_positives", "tab:orange"),
                                           ("false_negatives", "tab:red"))):
            off = (j * 3 + q) * width - 0.4 + width / 2
            ax[0, 0].bar(x + off, [getattr(sc[k], key) for k in kinds], width, color=colour,
                         alpha=1.0 if j == 0 else 0.5,
                         label=f"{key.replace('_', ' ')} ({est})")
    ax[0, 0].set_xticks(x, kinds)
    ax[0, 0].set_title("Table III: labeled, false positives, false negatives")
    ax[0, 0].legend(fontsize=7)
    est0 = ests[0] if ests else None
    if est0:
        st = tables.steady[est0]
        for rows, marker, lab in ((st.table4, "o", "force control (IV)"),
                                  (st.table5, "s", "no force control, completed (V)")):
            ax[0, 1].scatter([r.mu for r in rows], [r.fc for r in rows], marker=marker,
                             label=lab)
        mu = np.linspace(0.0, 1.2, 10)
        for ft in (4, 5, 6, 7, 8):
            ax[0, 1].plot(mu, ft - F_N_REF * mu, color="0.85", lw=0.8, zorder=0)
        ax[0, 1].set_xlabel("mu_steady")
        ax[0, 1].set_ylabel("F_c,steady (N)")
        ax[0, 1].set_title(f"steady estimates ({est0}); grey: F_t at 3 N = 4..8 N")
        ax[0, 1].legend(fontsize=7)
    pairs = [row for row in tables.on_off if row.record.travel_mm_off is not None]
    idx = np.arange(len(pairs))
    for a, (k_on, k_off, ylab) in zip(ax[1], (("travel_mm_on", "travel_mm_off",
                                                "travel after onset (mm)"),
                                               ("peak_N_on", "peak_N_off",
                                                "peak F_t after onset (N)")), strict=True):
        a.bar(idx - 0.2, [getattr(p.record, k_on) for p in pairs], 0.4, label="monitor on")
        a.bar(idx + 0.2, [getattr(p.record, k_off) for p in pairs], 0.4,
              label="monitor off")
        a.set_xticks(idx, [f"{p.trial} {p.record.mechanism.replace('_', ' ')}"
                           for p in pairs],
                     fontsize=7, rotation=90)
        a.set_ylabel(ylab)
        a.legend(fontsize=7)
    ax[1, 0].set_title("first anomaly of each trial: monitor on vs off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
