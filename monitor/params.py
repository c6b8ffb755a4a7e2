"""Tunable parameters of the Task Monitor (the paper's Table II plus the values it leaves open).

Defaults are Table II of the paper. Values the paper does not give, fixed by issue 2:
``contact_threshold`` 0.5 N on |F_n| (used only when the caller gives no contact flag),
the initial estimate mu = 0.56, F_c = 4.0 N (the prior offline values the paper cites from
its reference [3]) and the initial covariance ``p0 * I`` with p0 = 1.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mlicut.monitor import config
from mlicut.monitor.config import param
from mlicut.monitor.errors import InputError

ESTIMATORS = ("robust", "paper", "kalman")


@dataclass(frozen=True)
class MonitorParams:
    """Task Monitor parameters. Units SI; forces in N, times in s, speeds in m/s.

    Every field has a range, declared on it below (``lo``/``hi`` inclusive, ``gt``
    exclusive); a value outside it is a ValueError naming the field (an InputError naming
    the file and key when read from TOML).

    Attributes:
        obstruction_threshold: residual F_t - F̂_t above which BUNCHING is reported (N).
        tearing_threshold: residual below minus this, with F_n < 0, is TEARING (N).
        sliding_threshold: residual below minus this, with F_n > 0, is SLIDING (N).
        observability_threshold: the estimator runs only while |a| >= this, a being the
            slope of the line fitted to F_n over the window, eq. (6) (N/s).
        window: number of samples in the moving-window line fit (samples, integer).
        motion_threshold: below this cutter speed the cutter is "not moving" (m/s).
        lambda_mu: forgetting factor of mu in eq. (5) (-).
        lambda_fc: forgetting factor of F_c in eq. (5) (-).
        contact_threshold: |F_n| >= this counts as contact when no contact flag is given (N).
        mu0: initial estimate of the kinetic friction coefficient (dimensionless).
        fc0: initial estimate of the cutting force (N).
        p0: initial covariance is p0 * identity (mixed units: 1 for mu, N^2 for F_c).
        estimator: "paper" (eqs. (3)-(5) and Table I exactly), "kalman" (the paper's
            monitor with a bounded random-walk Kalman filter instead of RLS), or "robust"
            (the detector of monitor/robust.py).
        kalman_r: measurement-noise variance R of the kalman estimator (N^2). 1.0 matches
            the "+ 1" of eq. (3).
        kalman_q_mu: random-walk variance of mu per sample; None derives it from lambda_mu
            (see :attr:`kalman_q`).
        kalman_q_fc: random-walk variance of F_c per sample (N^2); None derives it from
            lambda_fc.
        kalman_fn_ref: typical |F_n| used to derive kalman_q_mu (N).
        kalman_p_max: ceiling on each diagonal entry of the kalman covariance; the random
            walk stops inflating an entry at this value, which keeps P bounded when the
            input is not exciting (same mixed units as p0).

    The "robust" detector (monitor/robust.py; the README's "The robust detector") reads
    these instead of the thresholds, forgetting factors and observability settings:
        sigma_k: a residual beyond sigma_k standard deviations of the prediction is
            anomalous (-).
        model_sigma: standard deviation of the force model's own error, the material's
            variation that the estimate does not follow at once (N).
        persistence: net anomalous samples before a flag: each other reading takes one
            off (samples, integer >= 1).
        slow_motion_threshold: below this speed the blade is at rest (m/s); slow cuts
            above it are judged.
        rest_time: a stop at least this long makes the next motion a restart from rest (s).
        breakaway_allowance: static-friction allowance on the residual at a restart from
            rest, decaying with breakaway_tau; also the allowance of a stalled blade (N).
        breakaway_tau: time constant of the breakaway allowance (s).
        fc_min: the least cutting force F_c an estimate of the robust detector may hold
            (N); an update below it is rejected whole, as a negative one is. The
            domain's weakest tape as a sensor may read it: F_c 2 N, drifting by up to
            0.7 N, under a bias of up to 0.2 N (2 - 0.7 - 0.2 = 1.1 N; session 14, was
            1.0). A tear at the start of a cut, F_t near 0 N in contact, was otherwise
            learned as the material (independent set 4).
        mu_min: the least kinetic friction coefficient of any tape (-): with fc_min, a
            cutting force F_t below fc_min + mu_min |F_n| (by more than sigma_k times the
            sensor noise) is a loss of cutting force, whatever the estimate. The domain's
            least mu_k (0.25) less its largest drift (0.1): 0.15 (session 14, was 0.1).
        mu_max: the most kinetic friction coefficient any tape has (-): an update of either
            filter to a larger mu is rejected whole, as a negative one is. Above the
            domain's largest mu_k (0.9, drifting by up to 0.1) with a margin: a pile-up
            that pushed F_n up with F_t was absorbed into mu, the tracker's to 1.8 and the
            reference's to 2.1 (independent set 5, trace 197), and went unflagged.
        loss_fraction: a TEARING/SLIDING reading needs F_t below the prediction by at least
            this fraction of the estimated F_c as well as by the normalized bound (-): the
            domain's tears and slips leave at most 30 % of F_c, so a real loss drops F_t by
            70 % of F_c or more; 0.4 still flags one when F̂_c is 1.75 times the true F_c.
        breakaway_length: travel constant of the breakaway allowance (m): it decays with
            the time and with the travel since the restart, whichever is slower.
        drift_mu: random-walk variance of mu per metre of fresh tape cut (1/m).
        drift_fc: random-walk variance of F_c per metre of fresh tape cut (N^2/m).
        reference_ratio: the reference estimate's random walk relative to the tracker's
            (-, in (0, 1]).
        drift_margin: how far the tracker's prediction may rise above the reference's
            (beyond their uncertainty) before a pile-up is flagged (N).
        front_tolerance: the blade within this of the cut front is cutting fresh tape (m).
        resistance_contact: once the cut has begun (the first contact by |F_n|), a
            cutting resistance F_t >= this also counts as contact when no contact flag is
            given (N): a shallow position-mode cut can meet the tape with |F_n| below
            contact_threshold. Above free-motion F_t (bias <= 0.2 N plus 6 sigma at the
            domain's noisiest sensor, sigma = 0.2 N) and below the weakest cutting
            resistance of the domain (F_c >= 2 N).
        run_in: the first stretch of the seam after the first contact (m): the blade
            engages the tape (it chatters in place before it breaks through), so nothing
            is learned and only a residual above the full allowance is judged.
        settle_length: after a flagged anomaly ends (or turns into another kind), this
            much fresh tape is judged but not learned from (m): the tape recovering from
            a tear still reads normal within the bound.
        release_time: a SLIDING or TEARING reading within this of a BUNCHING reading, while
            a BUNCHING is pending, is the release of a stall (stick-slip), not a slip of
            the tape: it holds the pending count (s).
        p0_mu, p0_fc: initial variances of mu (-) and F_c (N^2).
        noise0: initial sensor-noise standard deviation of the residual (N).
        noise_tau: time constant of the online noise estimate (s).
        mu_reversion_length: while |F_n| hardly varies, mu returns to mu0 over about this
            length of fresh tape cut, F_c taking the difference (m).
        relearn_length, relearn_ratio: fresh tape refused as anomalous since the first
            contact beyond both relearn_length (m) and relearn_ratio times the tape the
            estimate has learned from means the estimate, not the tape, is wrong: learned
            on too little (an anomaly in the first seconds), it reads every later sample as
            one. Both filters then restart from the prior (reason ``relearned``) and both
            counts from 0.

    Sensor health on board (monitor/health.py; not applied to a replayed CSV, which has no
    sensor time or sequence number):
        sensor_period: the force sensor's nominal sample period (s).
        stale_periods: a sample older than this many sensor periods is stale (-, >= 1).
        stuck_samples: this many consecutive new samples bit-identical on all three axes
            to the one before make the sensor stuck (samples, integer >= 1).
        force_range: the sensor's full scale; a reading at or beyond it on any axis is
            saturated (N).
    """

    # Each field's physical range is declared here (lo/hi inclusive, gt/lt exclusive) and
    # checked by __post_init__ (README "Monitor parameters" lists them). The upper bounds
    # are far beyond any sensible tuning; they keep absurd values (a window of 10^12
    # samples, a forgetting factor of 1e-200, thresholds near 1e308) from crashing, hanging
    # or overflowing the monitor.
    obstruction_threshold: float = param(1.8, unit="N", lo=0.0, hi=1000.0)
    tearing_threshold: float = param(1.8, unit="N", lo=0.0, hi=1000.0)
    sliding_threshold: float = param(1.8, unit="N", lo=0.0, hi=1000.0)
    observability_threshold: float = param(0.30, unit="N/s", lo=0.0, hi=1000.0)
    window: int = param(130, unit="samples", lo=3, hi=3000)  # 30 s at 100 Hz
    motion_threshold: float = param(0.001, unit="m/s", lo=0.0, hi=1.0)
    # Memory 1/(1 - lambda^2) updates: 0.5 keeps at least ~1.3 of them; below it the
    # covariance grows by more than 4x per update.
    lambda_mu: float = param(0.99, unit="-", lo=0.5, hi=1.0)
    lambda_fc: float = param(0.98, unit="-", lo=0.5, hi=1.0)
    contact_threshold: float = param(0.5, unit="N", lo=0.0, hi=1000.0)
    mu0: float = param(0.56, unit="-", lo=0.0, hi=10.0)
    fc0: float = param(4.0, unit="N", lo=0.0, hi=1000.0)
    p0: float = param(1.0, unit="mixed", gt=0.0, hi=1e6)
    estimator: str = param("robust", choices=ESTIMATORS)
    kalman_r: float = param(1.0, unit="N^2", gt=0.0, hi=1e6)
    kalman_q_mu: float | None = param(None, unit="-", lo=0.0, hi=1e3)
    kalman_q_fc: float | None = param(None, unit="N^2", lo=0.0, hi=1e6)
    # >= 0.01 N: kalman_q divides by its square (5e-324 squared is 0).
    kalman_fn_ref: float = param(3.0, unit="N", lo=0.01, hi=1000.0)
    kalman_p_max: float = param(100.0, unit="mixed", gt=0.0, hi=1e9)
    sigma_k: float = param(3.5, unit="-", lo=0.0, hi=100.0)
    model_sigma: float = param(0.3, unit="N", lo=0.0, hi=100.0)
    persistence: int = param(8, unit="samples", lo=1, hi=10000)
    slow_motion_threshold: float = param(0.0003, unit="m/s", lo=0.0, hi=1.0)
    rest_time: float = param(0.2, unit="s", lo=0.0, hi=3600.0)
    breakaway_allowance: float = param(3.0, unit="N", lo=0.0, hi=1000.0)
    breakaway_tau: float = param(0.1, unit="s", gt=0.0, hi=3600.0)
    breakaway_length: float = param(0.0004, unit="m", gt=0.0, hi=10.0)
    fc_min: float = param(1.1, unit="N", lo=0.0, hi=1000.0)
    mu_min: float = param(0.15, unit="-", lo=0.0, hi=10.0)
    mu_max: float = param(1.2, unit="-", lo=0.0, hi=100.0)
    loss_fraction: float = param(0.4, unit="-", lo=0.0, hi=1.0)
    drift_mu: float = param(0.003, unit="1/m", lo=0.0, hi=1e3)
    drift_fc: float = param(0.03, unit="N^2/m", lo=0.0, hi=1e6)
    reference_ratio: float = param(0.005, unit="-", gt=0.0, hi=1.0)
    drift_margin: float = param(0.8, unit="N", lo=0.0, hi=1000.0)
    front_tolerance: float = param(0.001, unit="m", lo=0.0, hi=10.0)
    run_in: float = param(0.001, unit="m", lo=0.0, hi=10.0)
    resistance_contact: float = param(1.5, unit="N", lo=0.0, hi=1000.0)
    release_time: float = param(0.5, unit="s", lo=0.0, hi=3600.0)
    settle_length: float = param(0.001, unit="m", lo=0.0, hi=10.0)
    p0_mu: float = param(0.1, unit="-", gt=0.0, hi=100.0)
    p0_fc: float = param(4.0, unit="N^2", gt=0.0, hi=1e6)
    noise0: float = param(0.1, unit="N", gt=0.0, hi=100.0)
    noise_tau: float = param(1.0, unit="s", gt=0.0, hi=3600.0)
    mu_reversion_length: float = param(0.05, unit="m", gt=0.0, hi=100.0)
    relearn_length: float = param(0.01, unit="m", gt=0.0, hi=100.0)
    relearn_ratio: float = param(10.0, unit="-", lo=0.0, hi=1e6)
    sensor_period: float = param(0.01, unit="s", lo=1e-4, hi=10.0)
    # >= 1: a sample is not stale before it is due.
    stale_periods: float = param(1.5, unit="-", lo=1.0, hi=1000.0)
    stuck_samples: int = param(10, unit="samples", lo=1, hi=1_000_000)
    force_range: float = param(200.0, unit="N", gt=0.0, hi=1e5)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            why = None
            if f.type == "str":
                why = config.violation(f.metadata, v)
            elif f.type == "int":
                if isinstance(v, bool) or not isinstance(v, int):
                    why = "must be an integer number of samples"
            elif v is None and "None" in f.type:
                continue  # optional: derived (see the field's documentation)
            elif isinstance(v, bool) or not isinstance(v, int | float):
                why = "must be a number"
            else:
                # Store a float (a TOML "mu0 = 1" arrives as int) so to_dict() is uniform.
                object.__setattr__(self, f.name, float(v))
            if why is None:
                why = config.violation(f.metadata, getattr(self, f.name))
            if why is not None:
                raise ValueError(f"MonitorParams.{f.name} = {v!r}: {why}")

    @property
    def kalman_q(self) -> tuple[float, float]:
        """Random-walk variances (q_mu, q_fc) per sample of the kalman estimator.

        Derived, unless given, so that the filter has the memory of the forgetting factor:
        for a scalar parameter with unit regressor, RLS with forgetting lambda settles at
        gain 1 - lambda; a random-walk Kalman filter settles at the same gain when
        q = R (1 - lambda)^2 / lambda. mu's regressor is |F_n| ~ kalman_fn_ref, hence the
        division by kalman_fn_ref^2.
        """
        q_mu = self.kalman_q_mu
        if q_mu is None:
            q_mu = (self.kalman_r * (1.0 - self.lambda_mu) ** 2 / self.lambda_mu
                    / self.kalman_fn_ref ** 2)
        q_fc = self.kalman_q_fc
        if q_fc is None:
            q_fc = self.kalman_r * (1.0 - self.lambda_fc) ** 2 / self.lambda_fc
        return float(q_mu), float(q_fc)

    def replace(self, **changes: Any) -> MonitorParams:
        """A copy with some fields changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Field name -> value; JSON- and TOML-friendly (None fields are kept)."""
        return dataclasses.asdict(self)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of all fields, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: object = None,
                  base: MonitorParams | None = None) -> MonitorParams:
        """Parameters from a mapping (e.g. a TOML table); missing keys keep ``base``/defaults.

        Raises:
            InputError: an unknown key, a wrong type, or a value the constructor rejects;
                the message names ``source`` (a file) and the key.
        """
        return config.load(cls, data, source=source, base=base or cls(),
                           unknown="unknown monitor parameter")

    @classmethod
    def from_toml(cls, path: str | Path, *, table: str | None = None) -> MonitorParams:
        """Parameters from a TOML file: top-level keys, or the keys of ``[table]`` if given.

        Raises:
            InputError: unreadable file, TOML syntax error, missing table, unknown key, or
                invalid value; the message names the file and the key.
        """
        data = config.read_toml(path)
        if table is not None:
            if not isinstance(data.get(table), dict):
                raise InputError(f"no [{table}] table", path=path)
            data = data[table]
        return cls.from_dict(data, source=path)
