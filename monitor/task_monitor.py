"""The Task Monitor: force-model estimator with throttling, and anomaly classifier.

This is the on-board algorithm of the paper (Sections II-III, Fig. 1, Tables I-II). It needs
only the standard library (numpy only for the batch helper :func:`run_monitor`), runs in a
few microseconds per sample, and is copied cheaply so a Drake wrapper can keep it in an
abstract state.

Per sample, in this order (the readings of issue 2 where the paper is ambiguous):

0. A sample with a NaN or infinite t, F_t, F_n or speed, or with t not greater than the last
   good sample's time, or beyond the physical limits (|F_t| or |F_n| at or beyond the
   sensor's full scale ``force_range``, |t| > TIME_LIMIT, |speed| > SPEED_LIMIT) is a
   FAULT: condition FAULT, abort latched, reason ``fault``; the sample enters neither the
   estimator nor the observability window, and the next good sample is processed
   normally (the latch stays until :meth:`TaskMonitor.reset`).
1. The good sample's F_n enters the observability window; the slope a of the line
   F_n = a t + b fitted to the last ``window`` samples (eq. (6)) is updated. Until the
   window is full the slope is NaN and the estimator is not observable.
2. F̂_t = mu |F_n| + F_c from the last valid estimate (eq. (1), |F_n| for both cutting
   strategies); residual r = F_t - F̂_t.
3. Not moving (speed < motion_threshold) or not in contact (the caller's flag, else
   |F_n| >= contact_threshold): condition NORMAL, no detection, no update; reason
   ``not_moving`` (checked first) or ``no_contact``.
4. Table I with the obvious signs: BUNCHING if r > obstruction_threshold; else TEARING if
   F_n < 0 and r < -tearing_threshold; else SLIDING if F_n > 0 and r < -sliding_threshold;
   else NORMAL. (The paper prints "F_t < F̂_t + threshold" for the last two; read as a drop
   below the prediction by more than the threshold.) Comparisons are strict: a residual
   exactly at a threshold is NORMAL. An anomaly latches abort; reason ``anomaly``.
5. NORMAL, moving and in contact: the estimator updates only if observable
   (|a| >= observability_threshold, the paper's "if a(t) < threshold the estimator is
   turned off"); else reason ``low_observability``. An update giving a negative (or
   non-finite) mu or F_c is rejected whole - estimate AND covariance stay as they were -
   reason ``negative_estimate``.
6. Output (:class:`MonitorOutput`): F̂_t and r are the values used for the classification
   (from the estimate before this sample's update); mu_hat and fc_hat are the estimate after
   it.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from mlicut.monitor.conditions import Condition, Reason
from mlicut.monitor.estimators import kalman_update, paper_update
from mlicut.monitor.health import NEW, REPEAT, SensorHealth
from mlicut.monitor.params import MonitorParams

_NAN = math.nan
_INF = math.inf
_NORMAL = Condition.NORMAL
_BUNCHING = Condition.BUNCHING
_TEARING = Condition.TEARING
_SLIDING = Condition.SLIDING
_FAULT = Condition.FAULT
_UPDATED = Reason.UPDATED
_NOT_MOVING = Reason.NOT_MOVING
_NO_CONTACT = Reason.NO_CONTACT
_LOW_OBS = Reason.LOW_OBSERVABILITY
_ANOMALY = Reason.ANOMALY
_NEGATIVE = Reason.NEGATIVE_ESTIMATE
_FAULT_REASON = Reason.FAULT
# The window's running sums are recomputed from the buffer every _REBUILD_EVERY wraps of the
# ring buffer's head (one wrap = one window of pushes; amortized, 1/8 of a sum update per
# sample). Between rebuilds the reference time stays within _REBUILD_EVERY + 1 window spans
# of every sample, so the sums lose at most ~3 of 16 digits to cancellation, and the
# add/subtract drift cannot accumulate.
_REBUILD_EVERY = 8
# Physical limits of a sample (beyond them it is a FAULT, step 0 of the module docstring).
# They keep every window sum and estimator product far from overflow: with |t| <= 1e12 s
# (unix times are ~2e9 s) and forces below the full scale (<= 1e5 N), t^2 and t F_n stay
# below 1e30 however far apart the samples are.
TIME_LIMIT = 1e12  # s
SPEED_LIMIT = 1e3  # m/s
POSITION_LIMIT = 1e6  # m along the seam (the robust detector's position input)


class MonitorOutput(NamedTuple):
    """What the monitor reports for one sample.

    Attributes:
        condition: the cutting condition (Table I, or FAULT).
        f_t_hat: predicted cutting force F̂_t from the estimate before this sample (N).
        residual: F_t - F̂_t (N).
        mu_hat: friction coefficient estimate after this sample (-).
        fc_hat: cutting force estimate after this sample (N).
        slope: slope a of the line fitted to F_n over the window (N/s); NaN until full.
        updated: whether the estimator updated on this sample.
        reason: ``Reason.UPDATED`` or why it did not update.
        abort: the latched abort (set by the first anomaly or fault, cleared by reset()).
    """

    condition: Condition
    f_t_hat: float
    residual: float
    mu_hat: float
    fc_hat: float
    slope: float
    updated: bool
    reason: Reason
    abort: bool


OUTPUT_FIELDS: tuple[str, ...] = MonitorOutput._fields


class TaskMonitor:
    """The on-board Task Monitor (see the module docstring for the per-sample order).

    Args:
        params: the tuning; see :class:`MonitorParams`.

    Use :meth:`step` per sample. Copying (``copy()``, ``copy.copy``, ``copy.deepcopy``) is
    cheap and gives an independent monitor, as needed when Drake clones a Context.
    """

    # The state stays in slots, read into locals where step() uses it more than once: in
    # CPython 3.11 a slot load or store is one specialized instruction (~4 ns). Packing the
    # per-sample state into a list or tuple unpacked on entry was measured slower (the
    # tuple/list allocations cost more than the attribute accesses they save).
    __slots__ = (
        "_params", "_obst", "_ntear", "_nslide", "_obs_thr", "_nobs_thr", "_motion",
        "_contact", "_kalman", "_g11", "_g12", "_g22", "_q1", "_q2", "_r", "_pmax",
        "_m", "_c", "_p11", "_p12", "_p22",
        "_w", "_nf", "_bt", "_bf", "_head", "_n", "_full", "_st", "_stt", "_sf", "_stf",
        "_t_ref", "_f_ref", "_wraps", "_t_last", "_abort", "_health", "_frange",
    )

    def __init__(self, params: MonitorParams | None = None) -> None:
        self._apply_params(params if params is not None else MonitorParams())
        self.reinitialize()

    # --- configuration ------------------------------------------------------------------
    def _apply_params(self, p: MonitorParams) -> None:
        if not isinstance(p, MonitorParams):
            raise TypeError(f"params must be MonitorParams, not {type(p).__name__}")
        self._params = p
        # Thresholds stored as step() compares with them (negated once here, exactly).
        self._obst = p.obstruction_threshold
        self._ntear = -p.tearing_threshold
        self._nslide = -p.sliding_threshold
        self._obs_thr = p.observability_threshold
        self._nobs_thr = -p.observability_threshold
        self._motion = p.motion_threshold
        self._contact = p.contact_threshold
        self._kalman = p.estimator == "kalman"
        self._g11 = 1.0 / (p.lambda_mu * p.lambda_mu)
        self._g12 = 1.0 / (p.lambda_mu * p.lambda_fc)
        self._g22 = 1.0 / (p.lambda_fc * p.lambda_fc)
        self._q1, self._q2 = p.kalman_q
        self._r = p.kalman_r
        self._pmax = p.kalman_p_max
        self._frange = p.force_range
        if hasattr(self, "_health"):  # not yet during __init__ (reinitialize makes it)
            self._health.configure(p)

    @property
    def params(self) -> MonitorParams:
        """The current parameters."""
        return self._params

    def set_params(self, params: MonitorParams) -> None:
        """Retune at run time (the paper's sliders), keeping the estimate and the latch.

        Thresholds, forgetting factors, the estimator law and its tuning take effect at the
        next sample. On a window change the most recent samples that fit are kept and the
        slope is recomputed from them (NaN until the new window is full). mu0, fc0 and p0
        only matter to :meth:`reinitialize`.
        """
        old_w = self._params.window
        self._apply_params(params)
        if params.window != old_w:
            t, f = self.window_samples()
            keep = min(len(t), params.window)
            self._clear_window(params.window)
            for ti, fi in zip(t[len(t) - keep:], f[len(f) - keep:], strict=True):
                self._push(ti, fi)
            self._rebuild_sums()

    def reset(self) -> None:
        """Clear the abort latch ONLY (the operator's explicit reset after an abort).

        The estimate, covariance, observability window and last time are kept, so the
        monitor carries on where it was. Use :meth:`reinitialize` for a fresh start.
        """
        self._abort = False

    def reinitialize(self) -> None:
        """Full restart: initial estimate and covariance, empty window, no time, no abort."""
        p = self._params
        self._m = p.mu0
        self._c = p.fc0
        self._p11 = p.p0
        self._p12 = 0.0
        self._p22 = p.p0
        self._clear_window(p.window)
        self._t_last = -_INF
        self._abort = False
        self._health = SensorHealth(p)

    # --- state read-out -----------------------------------------------------------------
    @property
    def abort(self) -> bool:
        """The latched abort."""
        return self._abort

    @property
    def estimate(self) -> tuple[float, float]:
        """(mu_hat, fc_hat): the last valid estimate (-, N)."""
        return (self._m, self._c)

    @property
    def covariance(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The 2x2 estimator covariance as nested tuples (symmetric by construction)."""
        return ((self._p11, self._p12), (self._p12, self._p22))

    @property
    def slope(self) -> float:
        """Current observability slope a (N/s); NaN until the window is full."""
        # Recomputed from the running sums (the very operations step() does, so the same
        # bits) rather than stored by step() on every sample.
        if not self._full:
            return _NAN
        n = self._nf
        st, stt, sf, stf = self._st, self._stt, self._sf, self._stf
        return (n * stf - st * sf) / (n * stt - st * st)

    @property
    def observable(self) -> bool:
        """Whether the window is full and |a| >= observability_threshold."""
        return self._full and abs(self.slope) >= self._obs_thr

    @property
    def last_time(self) -> float:
        """Time of the last good sample (s); -inf before the first."""
        return self._t_last

    def window_samples(self) -> tuple[list[float], list[float]]:
        """(times, F_n) of the samples in the observability window, oldest first."""
        # The n samples end just before the head; a negative start means they wrap around
        # the end of the ring (slices rather than an index list: this runs in every rebuild).
        h = self._head
        start = h - self._n
        bt, bf = self._bt, self._bf
        if start >= 0:
            return bt[start:h], bf[start:h]
        return bt[start:] + bt[:h], bf[start:] + bf[:h]

    # --- copying ------------------------------------------------------------------------
    def copy(self) -> TaskMonitor:
        """An independent copy (params are immutable and shared; buffers are copied)."""
        new = object.__new__(TaskMonitor)
        for name, value in zip(_SLOTS, _get_slots(self), strict=True):  # ~3 us
            setattr(new, name, value)
        new._bt = self._bt[:]
        new._bf = self._bf[:]
        new._health = self._health.copy()
        return new

    def __copy__(self) -> TaskMonitor:
        # A shallow copy sharing the ring buffers would corrupt both monitors.
        return self.copy()

    def __deepcopy__(self, memo: dict) -> TaskMonitor:
        # Everything else is immutable floats/bools/enums, so copy() is a correct deep copy.
        return self.copy()

    # --- observability window -----------------------------------------------------------
    def _clear_window(self, w: int) -> None:
        self._w = w
        self._nf = float(w)  # float * float is cheaper than int * float (same value)
        self._bt = [0.0] * w
        self._bf = [0.0] * w
        self._head = 0
        self._n = 0
        self._full = False
        self._st = self._stt = self._sf = self._stf = 0.0
        self._t_ref = self._f_ref = 0.0
        self._wraps = 0

    def _rebuild_sums(self) -> None:
        """Recompute the running sums from the buffer, relative to its oldest sample.

        Called every ``_REBUILD_EVERY`` windows of pushes: bounds the rounding drift of the
        add/subtract updates and keeps the reference time near the samples, so
        n*S_tt - S_t^2 does not cancel catastrophically however long the run.
        """
        t, f = self.window_samples()
        self._wraps = 0
        if not t:
            self._st = self._stt = self._sf = self._stf = 0.0
            return
        tr = self._t_ref = t[0]
        fr = self._f_ref = f[0]
        st = stt = sf = stf = 0.0
        for ti, fi in zip(t, f, strict=True):
            x = ti - tr
            y = fi - fr
            st += x
            stt += x * x
            sf += y
            stf += x * y
        self._st, self._stt, self._sf, self._stf = st, stt, sf, stf

    def _push(self, t: float, f: float) -> float:
        """Add one sample to the window; return the slope a of eq. (6) (N/s; NaN until
        the window is full). One call per sample: push, wrap and slope as three calls cost
        0.4 of the robust step's 12 us (mlicut bench monitor)."""
        w = self._w
        h = self._head
        if self._full:
            x = self._bt[h] - self._t_ref
            y = self._bf[h] - self._f_ref
            self._st -= x
            self._stt -= x * x
            self._sf -= y
            self._stf -= x * y
        else:
            if self._n == 0:
                self._t_ref = t
                self._f_ref = f
            self._n += 1
            self._full = self._n == w
        self._bt[h] = t
        self._bf[h] = f
        x = t - self._t_ref
        y = f - self._f_ref
        self._st += x
        self._stt += x * x
        self._sf += y
        self._stf += x * y
        if h + 1 < w:
            self._head = h + 1
        else:
            # The head wraps once per window of pushes: count it, rebuild now and then.
            self._head = 0
            self._wraps += 1
            if self._wraps >= _REBUILD_EVERY:
                self._rebuild_sums()
        if not self._full:
            return _NAN
        n = self._nf  # the slope property's formula, the same bits (a tested twin)
        st = self._st
        return (n * self._stf - st * self._sf) / (n * self._stt - st * st)

    # --- the per-sample step ------------------------------------------------------------
    def step(self, t: float, f_t: float, f_n: float, speed: float,
             in_contact: bool | None = None) -> MonitorOutput:
        """Process one sample and report the condition.

        Args:
            t: sample time (s), strictly increasing.
            f_t: measured force along the cut, positive opposing the motion (N).
            f_n: measured normal force, positive in compression, negative in tension (N).
            speed: cutter speed (m/s, >= 0).
            in_contact: contact flag if the caller knows it; None uses
                |F_n| >= contact_threshold.

        Returns:
            The :class:`MonitorOutput` of this sample.
        """
        # 0. Bad samples: NaN/inf or beyond the physical limits anywhere, or a time that
        # does not increase (NaN fails every comparison). sane(), inlined: the call would
        # cost a tenth of the whole step.
        fr = self._frange
        if not (self._t_last < t <= TIME_LIMIT and t >= -TIME_LIMIT and -fr < f_t < fr
                and -fr < f_n < fr and -SPEED_LIMIT <= speed <= SPEED_LIMIT):
            return self._fault(f_t, f_n)
        self._t_last = t

        # 1. Observability window: F_n joins the moving line fit of eq. (6).
        slope = self._push(t, f_n)

        # 2. Prediction from the last valid estimate, eq. (1) with |F_n|.
        fa = abs(f_n)
        m = self._m
        c = self._c
        f_hat = m * fa + c
        r = f_t - f_hat

        # 3. Throttling before detection: not moving, not in contact.
        if speed < self._motion:
            return MonitorOutput(_NORMAL, f_hat, r, m, c, slope, False, _NOT_MOVING,
                                 self._abort)
        if not (fa >= self._contact if in_contact is None else in_contact):
            return MonitorOutput(_NORMAL, f_hat, r, m, c, slope, False, _NO_CONTACT,
                                 self._abort)

        # 4. Table I.
        if r > self._obst:
            return self._anomaly(_BUNCHING, f_hat, r, m, c, slope)
        if f_n < 0.0 and r < self._ntear:
            return self._anomaly(_TEARING, f_hat, r, m, c, slope)
        if f_n > 0.0 and r < self._nslide:
            return self._anomaly(_SLIDING, f_hat, r, m, c, slope)

        # 5. The estimator updates only when observable (NaN while the window fills).
        if not (slope >= self._obs_thr or slope <= self._nobs_thr):
            return MonitorOutput(_NORMAL, f_hat, r, m, c, slope, False, _LOW_OBS,
                                 self._abort)
        if self._kalman:
            new = kalman_update(m, c, self._p11, self._p12, self._p22, fa, r, self._q1,
                                self._q2, self._r, self._pmax)
        else:
            new = paper_update(m, c, self._p11, self._p12, self._p22, fa, r, self._g11,
                               self._g12, self._g22)
        m2, c2 = new[0], new[1]
        # Physically unreasonable (negative, or non-finite after a wound-up RLS): rejected
        # whole, estimate and covariance.
        if not (m2 >= 0.0 and c2 >= 0.0 and m2 < _INF and c2 < _INF):
            return MonitorOutput(_NORMAL, f_hat, r, m, c, slope, False, _NEGATIVE,
                                 self._abort)
        self._m, self._c, self._p11, self._p12, self._p22 = new
        return MonitorOutput(_NORMAL, f_hat, r, m2, c2, slope, True, _UPDATED, self._abort)

    def sane(self, t: float, f_t: float, f_n: float, speed: float) -> bool:
        """Whether a sample passes step 0: t after the last good sample's and within
        ±TIME_LIMIT (s), both forces inside the full scale (N), |speed| <= SPEED_LIMIT
        (m/s); False for NaN anywhere."""
        fr = self._frange
        return (self._t_last < t <= TIME_LIMIT and t >= -TIME_LIMIT and -fr < f_t < fr
                and -fr < f_n < fr and -SPEED_LIMIT <= speed <= SPEED_LIMIT)

    def step_sensor(self, t: float, t_sample: float, seq: float, f_t: float, f_n: float,
                    f_y: float, speed: float, in_contact: bool | None = None
                    ) -> MonitorOutput | None:
        """On board: judge the sensor's health (monitor/health.py), then step on a new,
        healthy sample at the SENSOR's time.

        Args:
            t: the loop's time (s).
            t_sample: the sensor's time of its current sample (s).
            seq: the sensor's sequence number of that sample (1, 2, ...; 0 before the first).
            f_t, f_n: as for :meth:`step` (N).
            f_y: the third (lateral) force axis, for the stuck and saturation tests (N).
            speed, in_contact: as for :meth:`step`.

        Returns:
            The output of :meth:`step` at t_sample; a FAULT with the health Reason; or None
            when the sensor has no new sample yet (slower than the loop) and is not stale.
        """
        verdict = self._health.judge(t, t_sample, seq, f_t, f_n, f_y)
        if verdict is NEW:
            return self.step(t_sample, f_t, f_n, speed, in_contact)
        if verdict is REPEAT:
            return None
        return self._fault(f_t, f_n, verdict)

    def _anomaly(self, cond: Condition, f_hat: float, r: float, m: float, c: float,
                 slope: float) -> MonitorOutput:
        """A Table I anomaly: latch abort, no update."""
        self._abort = True
        return MonitorOutput(cond, f_hat, r, m, c, slope, False, _ANOMALY, True)

    def _fault(self, f_t: float, f_n: float, reason: Reason = _FAULT_REASON) -> MonitorOutput:
        """A bad sample: FAULT, abort latched, nothing else changes."""
        self._abort = True
        try:
            f_hat = self._m * abs(f_n) + self._c
        except TypeError:
            f_hat = _NAN
        try:
            r = f_t - f_hat
        except TypeError:
            r = _NAN
        return MonitorOutput(_FAULT, f_hat, r, self._m, self._c, self.slope, False, reason,
                             True)


_SLOTS = TaskMonitor.__slots__
# All slot values in one C-level call: copy() in half the time of a getattr loop.
_get_slots = operator.attrgetter(*_SLOTS)


class MonitorRun(NamedTuple):
    """The monitor's outputs over a whole trace, one numpy array per field.

    ``condition`` and ``reason`` are int8 codes (see :class:`Condition`, :class:`Reason`),
    ``updated`` and ``abort`` bool, the rest float64.
    """

    condition: np.ndarray
    f_t_hat: np.ndarray
    residual: np.ndarray
    mu_hat: np.ndarray
    fc_hat: np.ndarray
    slope: np.ndarray
    updated: np.ndarray
    reason: np.ndarray
    abort: np.ndarray


def run_monitor(monitor: TaskMonitor | MonitorParams, t: Sequence[float],
                f_t: Sequence[float], f_n: Sequence[float], speed: Sequence[float],
                in_contact: Sequence[bool] | None = None,
                s: Sequence[float] | None = None) -> MonitorRun:
    """Step a monitor over whole arrays (a replay). A MonitorParams gets a fresh monitor
    of the kind its ``estimator`` names (:func:`mlicut.monitor.robust.make_monitor`).

    Args:
        monitor: the monitor to step (it is advanced), or parameters for a new one.
        t, f_t, f_n, speed: equal-length sequences (s, N, N, m/s).
        in_contact: optional per-sample contact flags.
        s: optional blade positions along the seam (m); only the robust detector reads
            them (the paper's monitor has no such input).
    """
    if isinstance(monitor, TaskMonitor):
        mon = monitor
    else:
        from mlicut.monitor.robust import make_monitor  # robust.py builds on this module

        mon = make_monitor(monitor)
    cols = [np.asarray(a, dtype=float).tolist() for a in (t, f_t, f_n, speed)]
    if len({len(c) for c in cols}) != 1:
        raise ValueError("t, f_t, f_n and speed must have equal lengths")
    contact = (None if in_contact is None
               else [bool(x) for x in np.asarray(in_contact).tolist()])
    if contact is not None and len(contact) != len(cols[0]):
        raise ValueError("in_contact must have the length of t")
    position = None
    if s is not None and type(mon) is not TaskMonitor:
        position = np.asarray(s, dtype=float).tolist()
        if len(position) != len(cols[0]):
            raise ValueError("s must have the length of t")
    step = mon.step
    if position is not None:
        flags = contact if contact is not None else [None] * len(position)
        outs = [step(a, b, c, d, e, f)
                for a, b, c, d, e, f in zip(*cols, flags, position, strict=True)]
    elif contact is None:
        outs = [step(a, b, c, d) for a, b, c, d in zip(*cols, strict=True)]
    else:
        outs = [step(a, b, c, d, e) for a, b, c, d, e in zip(*cols, contact, strict=True)]
    if not outs:
        empty = np.zeros(0)
        return MonitorRun(empty.astype(np.int8), empty, empty, empty, empty, empty,
                          empty.astype(bool), empty.astype(np.int8), empty.astype(bool))
    cols_out = list(zip(*outs, strict=True))
    return MonitorRun(
        condition=np.array(cols_out[0], dtype=np.int8),
        f_t_hat=np.array(cols_out[1], dtype=float),
        residual=np.array(cols_out[2], dtype=float),
        mu_hat=np.array(cols_out[3], dtype=float),
        fc_hat=np.array(cols_out[4], dtype=float),
        slope=np.array(cols_out[5], dtype=float),
        updated=np.array(cols_out[6], dtype=bool),
        reason=np.array(cols_out[7], dtype=np.int8),
        abort=np.array(cols_out[8], dtype=bool),
    )
