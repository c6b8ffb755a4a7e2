"""The evaluation campaign's typed records: a trial's design, its results, campaign.json.

`mlicut.campaign` designs trials (:class:`TrialSpec`), runs each into a
:class:`TrialResult` (or a :class:`TrialFailure` when its task raised), sums them into
:class:`CampaignTables` (Tables III-V, the on/off comparison, the fault trials) and writes
the whole campaign as a :class:`CampaignRecord` (``campaign.json``). Every record has one explicit
pair, ``to_json()`` and ``from_json(data, source=, name=)``: ``to_json`` gives exactly the
document ``campaign.json`` and ``trial.json`` hold (key order and explicit nulls included;
JSON has no NaN, so ``mlicut.run_log.json_safe`` is applied when writing), and
``from_json`` reads it back through the generic loader of ``mlicut.monitor.config``: a
missing or unknown key or a wrong type is an `InputError` naming the file and the field
(``results[2].estimators.robust.steady.mu``; arrays count from 1, as in scenario files).

Units: times in s, positions along the seam in m (``*_m``), travel in mm (``*_mm``),
forces in N (``*_N``), wall-clock times in s (``*_wall_s``).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

from mlicut.diagrams.scenario import Scenario, scenario_from_dict, scenario_to_dict
from mlicut.monitor.conditions import ANOMALY_KINDS
from mlicut.monitor.config import construct, load, load_fields, param
from mlicut.monitor.errors import InputError
from mlicut.monitor.scoring import Event, KindScore, Label, Score
from mlicut.systems.sensor_faults import FAULT_KINDS

CATEGORIES = ("fc-excited", "fc", "no-fc")
R = TypeVar("R")
IN_THE_LOOP = "in the loop"  # EstimatorResult.source of the monitor that flew the trial
REPLAYED = "replayed on the log"


def _join(name: str, key: str) -> str:
    return f"{name}.{key}" if name else key


def _load(cls: type, data: Any, source: object, name: str,
          custom: dict[str, Callable[[Any, str], Any]] | None = None) -> Any:
    """`cls` from a JSON object: plain fields through the generic loader, the keys in
    `custom` (types the loader does not know) through their parser (value, field name)."""
    custom = custom or {}
    if not isinstance(data, dict):
        raise InputError("must be an object", path=source, field=name or None)
    plain = {k: v for k, v in data.items() if k not in custom}
    kw = load_fields(cls, plain, source=source, name=name, exclude=tuple(custom))
    for key, parse in custom.items():
        if key in data:
            kw[key] = parse(data[key], _join(name, key))
        elif not _has_default(cls, key):
            raise InputError("missing", path=source, field=_join(name, key))
    return construct(cls, kw, source=source, name=name)


def _has_default(cls: type, name: str) -> bool:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


def _array(value: Any, source: object, name: str) -> list[Any]:
    if not isinstance(value, list):
        raise InputError("must be an array", path=source, field=name)
    return value


def _items(value: Any, source: object, name: str,
           parse: Callable[[Any, str], Any]) -> tuple[Any, ...]:
    return tuple(parse(v, f"{name}[{i}]")
                 for i, v in enumerate(_array(value, source, name), start=1))


# --- scores and events (mlicut.monitor.scoring's own types, checked on the way in) -------

@dataclass(frozen=True)
class _EventJSON:
    kind: str = param(choices=ANOMALY_KINDS)
    start: float = param(unit="s")
    end: float = param(unit="s")


def _event(value: Any, source: object, name: str) -> Event:
    e = load(_EventJSON, value, source=source, name=name)
    return Event(e.kind, e.start, e.end)


@dataclass(frozen=True)
class _KindScoreJSON:
    labeled: int = param(lo=0)
    detected: int = param(lo=0)
    false_positives: int = param(lo=0)
    false_negatives: int = param(lo=0)
    delays: tuple[float, ...] = param(unit="s")
    mean_delay: float | None = param(unit="s")  # derived from delays: written, not read
    max_delay: float | None = param(unit="s")


@dataclass(frozen=True)
class _ScoreJSON:
    trials: int = param(lo=0)
    kinds: dict[str, Any] = param()
    labeled: int = param(lo=0)  # the totals and rates are derived: written, not read
    false_positives: int = param(lo=0)
    false_negatives: int = param(lo=0)
    fp_rate: float | None = param()
    fn_rate: float | None = param()


def score_from_json(value: Any, source: object, name: str) -> Score:
    """A `Score` from its JSON form (``Score.to_dict``), checked field by field."""
    s = load(_ScoreJSON, value, source=source, name=name)
    kinds = {}
    for k in ANOMALY_KINDS:
        where = f"{name}.kinds.{k}"
        if k not in s.kinds:
            raise InputError("missing", path=source, field=where)
        ks = load(_KindScoreJSON, s.kinds[k], source=source, name=where)
        kinds[k] = KindScore(ks.labeled, ks.detected, ks.false_positives,
                             ks.false_negatives, list(ks.delays))
    extra = sorted(set(s.kinds) - set(ANOMALY_KINDS))
    if extra:
        raise InputError(f"unknown kind (known: {', '.join(ANOMALY_KINDS)})", path=source,
                         field=f"{name}.kinds.{extra[0]}")
    return Score(kinds, s.trials)


# --- one trial's results --------------------------------------------------------------

@dataclass(frozen=True)
class TrialLabel:
    """A ground-truth anomaly as scored: a run of one scored kind in the log (s), with the
    mechanism that made it (a hard obstruction when a wire is anywhere in it)."""

    kind: str = param(choices=ANOMALY_KINDS)
    start: float = param(unit="s")
    end: float = param(unit="s")
    mechanism: str = param()

    @property
    def label(self) -> Label:
        """The scoring label (kind, start, end)."""
        return Label(self.kind, self.start, self.end)

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind, "start": self.start, "end": self.end,
                "mechanism": self.mechanism}

    @classmethod
    def from_json(cls, data: Any, *, source: object = None, name: str = "") -> TrialLabel:
        """Inverse of :meth:`to_json`."""
        return load(cls, data, source=source, name=name)


@dataclass(frozen=True)
class SteadyState:
    """The steady-state estimates of one estimator in one trial (``mlicut.campaign``'s
    definition): medians over the last third of the updates; None with fewer than
    ``MIN_UPDATES`` updates."""

    updates: int = param(lo=0)  # samples at which the estimator updated
    mu: float | None = param(unit="-")  # mu_k steady
    fc: float | None = param(unit="N")  # F_c steady
    ft_3n: float | None = param(unit="N")  # F_t at the 3 N reference normal force

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"updates": self.updates, "mu": self.mu, "fc": self.fc, "ft_3n": self.ft_3n}

    @classmethod
    def from_json(cls, data: Any, *, source: object = None, name: str = "") -> SteadyState:
        """Inverse of :meth:`to_json`."""
        return load(cls, data, source=source, name=name)


@dataclass(frozen=True)
class EstimatorResult:
    """What one estimator (in the loop or replayed on the log) made of one trial."""

    score: Score  # against the trial's labels, the paper's protocol
    events: tuple[Event, ...]  # its detections (s)
    label_detected: tuple[bool, ...]  # per label of the trial, whether it was caught
    hard_obstructions: int = param(lo=0)  # labels holding a hard obstruction
    hard_obstructions_caught: int = param(lo=0)
    steady: SteadyState = param()
    source: str = param(choices=(IN_THE_LOOP, REPLAYED))
    # Only the monitor in the loop: the fraction of samples whose condition its replay on
    # the logged inputs reproduces (None when the log had no sample).
    replay_agreement: float | None = param(None, unit="-", lo=0.0, hi=1.0)

    def to_json(self) -> dict[str, Any]:
        """JSON form (``replay_agreement`` only for the monitor in the loop)."""
        out = {"score": self.score.to_dict(), "events": [e.to_dict() for e in self.events],
               "label_detected": list(self.label_detected),
               "hard_obstructions": self.hard_obstructions,
               "hard_obstructions_caught": self.hard_obstructions_caught,
               "steady": self.steady.to_json(), "source": self.source}
        if self.source == IN_THE_LOOP:
            out["replay_agreement"] = self.replay_agreement
        return out

    @classmethod
    def from_json(cls, data: Any, *, source: object = None,
                  name: str = "") -> EstimatorResult:
        """Inverse of :meth:`to_json`."""
        return _load(cls, data, source, name, {
            "score": lambda v, w: score_from_json(v, source, w),
            "events": lambda v, w: _items(v, source, w,
                                          lambda x, u: _event(x, source, u)),
        })


@dataclass(frozen=True)
class UnreachedAnomaly:
    """A scheduled anomaly the cut front never reached (not labeled, not scored)."""

    kind: str = param()  # mechanism (bunching, sinking, hard_obstruction, ...)
    at_m: float = param(unit="m")  # its position along the seam

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind, "at_m": self.at_m}


@dataclass(frozen=True)
class TravelAfterOnset:
    """The cutter's travel along the seam after one labeled onset, in the loop."""

    kind: str = param(choices=ANOMALY_KINDS)  # scored kind
    onset: float = param(unit="s")
    mechanism: str = param()  # the group it is reported under ("gradual", "sinking", ...)
    travel_mm: float = param(unit="mm")  # over the onset horizon

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind, "onset": self.onset, "mechanism": self.mechanism,
                "travel_mm": self.travel_mm}


@dataclass(frozen=True)
class OnOffComparison:
    """The first labeled anomaly of a trial with the monitor on and off (the off run
    truncated at the on run's onset + horizon; None where the off run had no such
    anomaly)."""

    kind: str = param(choices=ANOMALY_KINDS)
    mechanism: str = param()
    onset_s: float = param(unit="s")
    onset_off_s: float | None = param(unit="s")
    travel_mm_on: float = param(unit="mm")
    travel_mm_off: float | None = param(unit="mm")
    peak_N_on: float = param(unit="N")  # peak true cutting force over the horizon
    peak_N_off: float | None = param(unit="N")
    stop_delay_s_on: float | None = param(unit="s")  # None: the blade did not stop
    stop_delay_s_off: float | None = param(unit="s")
    horizon_s: float = param(unit="s")

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class TrialTiming:
    """Wall-clock seconds of a trial's parts (each written only when known)."""

    on_wall_s: float | None = param(None, unit="s")  # the monitored simulation
    off_wall_s: float | None = param(None, unit="s")  # the monitor-off simulation
    task_wall_s: float | None = param(None, unit="s")  # the whole task, in its worker

    def to_json(self) -> dict[str, Any]:
        """JSON form (unknown times left out)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class FaultHold:
    """Whether the motion gate held the robot after a fault trial's sensor fault, measured
    from the log (``mlicut.campaign.fault_hold``)."""

    kind: str = param(choices=FAULT_KINDS)  # the injected fault
    onset_s: float | None = param(unit="s")  # None: the fault never showed in the log
    hold_s: float | None = param(unit="s")  # from the onset to the gate latched; None: never
    limit_s: float = param(unit="s")  # held within this = passed
    held: bool = param()  # hold_s <= limit_s

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class TrialResult:
    """One completed trial (``trial.json``; an element of campaign.json's ``results``)."""

    index: int = param(lo=0)
    seed: int = param(lo=0)  # the scenario's seed
    name: str = param()  # its folder (trial-07)
    category: str = param(choices=CATEGORIES)
    force_control: bool = param()
    excitation: bool = param()
    strategy: str = param()
    flavour: str = param()
    duration_s: float = param(unit="s")  # simulated
    scheduled: tuple[str, ...] = param()  # the scheduled anomalies' mechanisms
    labels: tuple[TrialLabel, ...] = param()
    estimators: dict[str, EstimatorResult]  # by estimator name, the in-loop one first
    cut_progress_m: float = param(unit="m")  # the cut front at the end
    planned_end_m: float = param(unit="m")
    aborts: int = param(lo=0)  # on-board aborts latched
    log: str = param()  # the monitored run's log.csv, relative to the campaign folder
    timing: TrialTiming = param()
    not_reached: tuple[UnreachedAnomaly, ...] = param()
    finished: bool = param()  # the cut front reached the planned end
    completed: bool = param()  # finished without a hard obstruction (Table V)
    unfinished_reason: str | None = param()
    travel_after_onset_mm: tuple[TravelAfterOnset, ...] = param()
    on_off: OnOffComparison | None = param()
    # A fault trial's sensor fault and whether the gate held it (written only then).
    fault: FaultHold | None = param(None)

    status = "ok"

    def with_task_wall(self, seconds: float) -> TrialResult:
        """A copy with the task's wall time (s) in its timing (`campaign.execute`)."""
        return dataclasses.replace(
            self, timing=dataclasses.replace(self.timing, task_wall_s=seconds))

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        out = {
            "status": self.status, "index": self.index, "seed": self.seed,
            "name": self.name, "category": self.category,
            "force_control": self.force_control, "excitation": self.excitation,
            "strategy": self.strategy, "flavour": self.flavour,
            "duration_s": self.duration_s, "scheduled": list(self.scheduled),
            "labels": [lab.to_json() for lab in self.labels],
            "estimators": {k: v.to_json() for k, v in self.estimators.items()},
            "cut_progress_m": self.cut_progress_m, "planned_end_m": self.planned_end_m,
            "aborts": self.aborts, "log": self.log, "timing": self.timing.to_json(),
            "not_reached": [a.to_json() for a in self.not_reached],
            "finished": self.finished, "completed": self.completed,
            "unfinished_reason": self.unfinished_reason,
            "travel_after_onset_mm": [a.to_json() for a in self.travel_after_onset_mm],
            "on_off": None if self.on_off is None else self.on_off.to_json(),
        }
        if self.fault is not None:
            out["fault"] = self.fault.to_json()
        return out

    @classmethod
    def from_json(cls, data: Any, *, source: object = None, name: str = "") -> TrialResult:
        """Inverse of :meth:`to_json`."""
        def estimators(value: Any, where: str) -> dict[str, EstimatorResult]:
            if not isinstance(value, dict):
                raise InputError("must be an object", path=source, field=where)
            return {k: EstimatorResult.from_json(v, source=source, name=_join(where, k))
                    for k, v in value.items()}

        body = {k: v for k, v in data.items() if k != "status"} if isinstance(data, dict) \
            else data
        return _load(cls, body, source, name, {"estimators": estimators})

    @property
    def scoring_labels(self) -> list[Label]:
        """The labels as `mlicut.monitor.scoring.Label` (kind, start, end)."""
        return [lab.label for lab in self.labels]


@dataclass(frozen=True)
class TrialFailure:
    """A trial whose task raised (or whose worker was lost): reported, not fatal."""

    index: int = param(lo=0)
    seed: int | None = param()  # the scenario's seed, to re-run it
    error: str = param()  # "Type: message"
    traceback: str = param()  # "" when the worker was lost
    timing: TrialTiming = param()

    status = "failed"

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"status": self.status, "error": self.error, "traceback": self.traceback,
                "index": self.index, "seed": self.seed, "timing": self.timing.to_json()}

    @classmethod
    def from_json(cls, data: Any, *, source: object = None, name: str = "") -> TrialFailure:
        """Inverse of :meth:`to_json`."""
        body = {k: v for k, v in data.items() if k != "status"} if isinstance(data, dict) \
            else data
        return load(cls, body, source=source, name=name)


TrialOutcome = TrialResult | TrialFailure


def outcome_from_json(data: Any, *, source: object = None, name: str = "") -> TrialOutcome:
    """A TrialResult or a TrialFailure, by the record's ``status``."""
    status = data.get("status") if isinstance(data, dict) else None
    cls = {"ok": TrialResult, "failed": TrialFailure}.get(status)  # type: ignore[arg-type]
    if cls is None:
        raise InputError(f"must be \"ok\" or \"failed\", got {status!r}", path=source,
                         field=_join(name, "status"))
    return cls.from_json(data, source=source, name=name)


# --- the design ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TrialSpec:
    """One trial of the campaign: its index, seed, design category and scenario."""

    index: int
    seed: int  # the scenario's seed (sensor noise, material profile, operator)
    force_control: bool
    excitation: bool
    strategy: str
    flavour: str
    scenario: Scenario
    notes: tuple[str, ...] = ()
    fault: str = ""  # a fault trial's injected sensor fault (FAULT_KINDS); "" a paper trial

    @property
    def name(self) -> str:
        """Folder name of the trial (trial-07)."""
        return f"trial-{self.index:02d}"

    @property
    def category(self) -> str:
        """fc-excited, fc or no-fc."""
        if self.force_control:
            return "fc-excited" if self.excitation else "fc"
        return "no-fc"

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the scenario as nested tables; ``fault`` only for a fault trial)."""
        return {"index": self.index, "name": self.name, "seed": self.seed,
                "category": self.category, "strategy": self.strategy,
                "flavour": self.flavour, "notes": list(self.notes)} | (
                    {"fault": self.fault} if self.fault else {}) | {
                "scenario": scenario_to_dict(self.scenario)}

    to_json = to_dict

    @classmethod
    def from_json(cls, data: Any, *, source: object = None, name: str = "") -> TrialSpec:
        """Inverse of :meth:`to_json`; the scenario is checked as a scenario file is."""
        d = _load(_TrialSpecJSON, data, source, name)
        if d.name != f"trial-{d.index:02d}":
            raise InputError(f"must be trial-{d.index:02d} (its index), got {d.name!r}",
                             path=source, field=_join(name, "name"))
        scenario = scenario_from_dict(d.scenario, source=f"{source} {_join(name, 'scenario')}")
        return cls(index=d.index, seed=d.seed, force_control=d.category != "no-fc",
                   excitation=d.category == "fc-excited", strategy=d.strategy,
                   flavour=d.flavour, scenario=scenario, notes=d.notes, fault=d.fault)


@dataclass(frozen=True)
class _TrialSpecJSON:
    index: int = param(lo=0)
    name: str = param()
    seed: int = param(lo=0)
    category: str = param(choices=CATEGORIES)
    strategy: str = param()
    flavour: str = param()
    notes: tuple[str, ...] = param()
    scenario: dict[str, Any] = param()
    fault: str = param("", choices=("",) + FAULT_KINDS)


@dataclass(frozen=True)
class Definitions:
    """The constants the tables were computed with (``mlicut.campaign``'s docstring)."""

    min_updates: int = param(lo=0)  # estimator updates for a steady state
    complete_tolerance_m: float = param(unit="m")  # cut front to planned end = completed
    f_n_ref_N: float = param(unit="N")  # F_t,steady = f_n_ref * mu + F_c
    prior_s: float = param(unit="s")  # a detection this long before a label counts

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class CampaignDesign:
    """How the campaign was designed and flown."""

    trials: int = param(lo=0)
    seed: int = param(lo=0)  # campaign seed
    estimator: str = param()  # evaluate's --estimator (robust, paper, kalman, all, both)
    monitor_overrides: dict[str, Any] = param()  # MonitorParams fields for every trial
    compare: bool = param()  # the monitor-off runs were flown
    scheduled: dict[str, int] = param()  # scheduled anomalies per scored kind
    definitions: Definitions = param()
    faults: bool = param(False)  # fault trials appended (evaluate --faults)

    def to_json(self) -> dict[str, Any]:
        """JSON form (``faults`` only when they were flown)."""
        return {"trials": self.trials, "seed": self.seed, "estimator": self.estimator,
                "monitor_overrides": dict(self.monitor_overrides), "compare": self.compare,
                "scheduled": dict(self.scheduled), "definitions": self.definitions.to_json()
                } | ({"faults": True} if self.faults else {})


@dataclass(frozen=True)
class CampaignTiming:
    """Wall-clock figures of the whole campaign."""

    wall_s: float = param(unit="s")
    workers: int | None = param()  # process-pool size; None on a Dask cluster
    scheduler: str | None = param()  # the Dask scheduler's address
    trials_per_min: float | None = param()
    simulated_s: float = param(unit="s")  # the monitored runs' simulated time

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


# --- the tables (mlicut.campaign.build_tables) ------------------------------------------------

@dataclass(frozen=True)
class EstimatorTotals:
    """Table III for one estimator: its scores summed over the trials."""

    score: Score  # per kind labeled / FP / FN and the overall rates
    hard_obstructions: int = param(lo=0)  # labeled
    hard_obstructions_caught: int = param(lo=0)
    source: str = param()  # in the loop, or replayed on the log

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"score": self.score.to_dict(), "hard_obstructions": self.hard_obstructions,
                "hard_obstructions_caught": self.hard_obstructions_caught,
                "source": self.source}

    @classmethod
    def from_json(cls, data: Any, *, source: object = None,
                  name: str = "") -> EstimatorTotals:
        """Inverse of :meth:`to_json`."""
        return _load(cls, data, source, name,
                     {"score": lambda v, w: score_from_json(v, source, w)})


@dataclass(frozen=True)
class SteadyRow:
    """A row of Table IV or V: one trial's steady-state estimates."""

    trial: int = param(lo=0)
    category: str = param(choices=CATEGORIES)
    updates: int = param(lo=0)  # estimator updates (samples)
    mu: float = param(unit="-")
    fc: float = param(unit="N")
    ft_3n: float = param(unit="N")  # F_t at the 3 N reference normal force

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class SteadyTables:
    """Tables IV (force control, with updates) and V (position mode, completed) of one
    estimator."""

    table4: tuple[SteadyRow, ...] = param()
    table5: tuple[SteadyRow, ...] = param()

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"table4": [r.to_json() for r in self.table4],
                "table5": [r.to_json() for r in self.table5]}


@dataclass(frozen=True)
class FailedTrial:
    """A trial that did not complete its simulation, to re-run by its seed."""

    index: int = param(lo=0)
    seed: int | None = param()
    error: str = param()

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"index": self.index, "seed": self.seed, "error": self.error}


@dataclass(frozen=True)
class TrialCounts:
    """How many trials of the tables (fault trials apart) are in each category."""

    trials: int = param(lo=0)
    ok: int = param(lo=0)  # completed the simulation
    failed: int = param(lo=0)
    force_control: int = param(lo=0)
    force_control_with_updates: int = param(lo=0)  # Table IV's rows
    completed_no_fc: int = param(lo=0)  # Table V's rows
    finished: int = param(lo=0)  # cuts that reached their planned end
    no_fc: int = param(lo=0)

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class UnreachedTrial:
    """A trial with scheduled anomalies the cut front never reached."""

    trial: int = param(lo=0)
    kinds: tuple[str, ...] = param()  # their mechanisms
    cut_progress_m: float = param(unit="m")  # the cut front at the end

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"trial": self.trial, "kinds": list(self.kinds),
                "cut_progress_m": self.cut_progress_m}


@dataclass(frozen=True)
class UnfinishedTrial:
    """A cut that did not reach its planned end (a failure), and why."""

    trial: int = param(lo=0)
    reason: str = param()

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"trial": self.trial, "reason": self.reason}


@dataclass(frozen=True)
class TrialRow(Generic[R]):
    """A row of a table: one trial's record (an OnOffComparison: the monitor-on versus
    off table; a FaultHold: the sensor-fault table) and the trial's index."""

    trial: int
    record: R

    def to_json(self) -> dict[str, Any]:
        """JSON form: the record's fields, then ``trial``."""
        return self.record.to_json() | {"trial": self.trial}

    @classmethod
    def from_json(cls, data: Any, record: type, *, source: object = None,
                  name: str = "") -> TrialRow:
        """Inverse of :meth:`to_json`, the record of class `record`."""
        return cls(*_with_trial(record, data, source, name))


def _with_trial(cls: type, data: Any, source: object, name: str) -> tuple[int, Any]:
    """(trial, `cls` from the other keys) of a JSON row that adds ``trial`` to a record."""
    if not isinstance(data, dict):
        raise InputError("must be an object", path=source, field=name or None)
    trial = data.get("trial")
    if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
        raise InputError("missing" if trial is None else
                         f"must be an integer >= 0, got {trial!r}", path=source,
                         field=_join(name, "trial"))
    return trial, load(cls, {k: v for k, v in data.items() if k != "trial"}, source=source,
                       name=name)


def _mapping(value: Any, source: object, name: str,
             parse: Callable[[Any, str], Any]) -> dict[str, Any]:
    """A JSON object whose values `parse` reads (value, field name)."""
    return {k: parse(v, _join(name, k)) for k, v in _object(value, source, name).items()}


def _number(value: Any, source: object, name: str, tp: type) -> Any:
    allowed = (int, float) if tp is float else (int,)
    if isinstance(value, bool) or not isinstance(value, allowed):
        raise InputError(f"must be {'a number' if tp is float else 'an integer'}, got "
                         f"{value!r}", path=source, field=name)
    return tp(value)


@dataclass(frozen=True)
class CampaignTables:
    """Tables III-V, the on/off comparison, the failures and what the cuts left undone
    (`mlicut.campaign.build_tables`; `format_report` prints them). Estimators in their
    order: robust, paper, kalman."""

    table3: dict[str, EstimatorTotals]
    steady: dict[str, SteadyTables]
    on_off: tuple[TrialRow[OnOffComparison], ...]
    failed: tuple[FailedTrial, ...] = param()
    counts: TrialCounts = param()
    not_reached: dict[str, int]  # unreached anomalies per scored kind, and hard obstructions
    unreached_trials: tuple[UnreachedTrial, ...] = param()
    unfinished: tuple[UnfinishedTrial, ...] = param()
    travel_after_onset_mm: dict[str, tuple[float, ...]]  # mm, per mechanism group
    faults: tuple[TrialRow[FaultHold], ...] | None = None  # only with fault trials

    def to_json(self) -> dict[str, Any]:
        """JSON form (``faults`` only for a campaign with fault trials)."""
        out = {"table3": {k: v.to_json() for k, v in self.table3.items()},
               "steady": {k: v.to_json() for k, v in self.steady.items()},
               "on_off": [r.to_json() for r in self.on_off],
               "failed": [f.to_json() for f in self.failed], "counts": self.counts.to_json(),
               "not_reached": dict(self.not_reached),
               "unreached_trials": [u.to_json() for u in self.unreached_trials],
               "unfinished": [u.to_json() for u in self.unfinished],
               "travel_after_onset_mm": {k: list(v)
                                         for k, v in self.travel_after_onset_mm.items()}}
        if self.faults is not None:
            out["faults"] = [f.to_json() for f in self.faults]
        return out

    @classmethod
    def from_json(cls, data: Any, *, source: object = None,
                  name: str = "") -> CampaignTables:
        """Inverse of :meth:`to_json`."""
        def rows(record: type) -> Callable[[Any, str], Any]:
            return lambda v, w: _items(v, source, w, lambda x, u: TrialRow.from_json(
                x, record, source=source, name=u))

        return _load(cls, data, source, name, {
            "table3": lambda v, w: _mapping(v, source, w, lambda x, u: EstimatorTotals.
                                            from_json(x, source=source, name=u)),
            "steady": lambda v, w: _mapping(v, source, w, lambda x, u: load(
                SteadyTables, x, source=source, name=u)),
            "on_off": rows(OnOffComparison),
            "not_reached": lambda v, w: _mapping(v, source, w, lambda x, u: _number(
                x, source, u, int)),
            "travel_after_onset_mm": lambda v, w: _mapping(v, source, w, lambda x, u: tuple(
                _number(y, source, f"{u}[{i}]", float)
                for i, y in enumerate(_array(x, source, u), start=1))),
            "faults": rows(FaultHold),
        })


@dataclass(frozen=True)
class CampaignRecord:
    """campaign.json: the design, each trial's spec and result, the tables, the timing.

    ``tables`` is what `mlicut.campaign.build_tables` computed from ``results``.
    """

    design: CampaignDesign
    trials: tuple[TrialSpec, ...]
    results: tuple[TrialOutcome, ...]
    tables: CampaignTables
    timing: CampaignTiming

    def to_json(self) -> dict[str, Any]:
        """JSON form (apply ``json_safe`` before writing: NaN is no JSON)."""
        return {"design": self.design.to_json(), "trials": [s.to_json() for s in self.trials],
                "results": [r.to_json() for r in self.results], "tables": self.tables.to_json(),
                "timing": self.timing.to_json()}

    @classmethod
    def from_json(cls, data: Any, *, source: object = None) -> CampaignRecord:
        """Inverse of :meth:`to_json`."""
        return _load(cls, data, source, "", {
            "design": lambda v, w: load(CampaignDesign, v, source=source, name=w),
            "trials": lambda v, w: _items(v, source, w, lambda x, u: TrialSpec.from_json(
                x, source=source, name=u)),
            "results": lambda v, w: _items(v, source, w, lambda x, u: outcome_from_json(
                x, source=source, name=u)),
            "tables": lambda v, w: CampaignTables.from_json(v, source=source, name=w),
            "timing": lambda v, w: load(CampaignTiming, v, source=source, name=w),
        })

    def write(self, path: Path) -> None:
        """Write as JSON to `path` (NaN and inf as null)."""
        from mlicut.run_log import json_safe

        Path(path).write_text(json.dumps(json_safe(self.to_json()), indent=1) + "\n")

    @classmethod
    def read(cls, path: Path) -> CampaignRecord:
        """campaign.json of a campaign folder (or the file itself).

        Raises:
            InputError: unreadable, not JSON, or not a campaign (naming the field).
        """
        p = Path(path)
        if p.is_dir():
            p = p / "campaign.json"
        try:
            data = json.loads(p.read_text())
        except OSError as e:
            raise InputError(f"cannot read campaign: {e.strerror}", path=p) from None
        except UnicodeDecodeError:
            raise InputError("not a campaign.json: not UTF-8 text", path=p) from None
        except json.JSONDecodeError as e:
            raise InputError(f"not a campaign.json: {e}", path=p) from None
        return cls.from_json(data, source=p)


def _object(value: Any, source: object, name: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError("must be an object", path=source, field=name)
    return value
