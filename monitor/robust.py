"""The robust detector: the Task Monitor for materials, noise and recoveries it was not tuned on.

Same force model as the paper, F_t = mu_k |F_n| + F_c, and the same outputs and latch as
:class:`~mlicut.monitor.task_monitor.TaskMonitor`; what changes is how the model is learned
and how a residual is judged (the README's "The robust detector" explains it with its
equations). Per sample, in this order:

0. A NaN/inf, non-increasing or out-of-limits sample (position too, within
   ±POSITION_LIMIT) is a FAULT, exactly as in the paper monitor.
1. The observability slope is kept as in the paper (reported, not used to throttle: the
   filter's covariance says what is known).
2. Prediction F̂_t = mu |F_n| + F_c and its standard deviation
   sigma = sqrt(h P h^T + R + model_sigma^2), h = [|F_n|, 1]: estimator uncertainty, the
   sensor noise R estimated online, and the model's own error.
3. Not in contact: nothing judged, nothing learned (``no_contact``). Without a contact flag,
   contact is |F_n| >= contact_threshold, or, once the cut has begun, a cutting resistance
   F_t >= resistance_contact.
4. Behind the cut front (the blade re-travels the slot it already cut, after a back-off):
   nothing learned, and only a residual above sigma_k sigma plus the full static-friction
   allowance is judged (BUNCHING: a bunching springs the compliant arm back behind its
   front; re-travel itself only lowers F_t) (``behind_front``). The front is the farthest
   position along the seam reached in contact; the position is an input like the contact
   flag (without it, the speed integrated over time stands in). The run-in, the first
   ``run_in`` of the front after the first contact, is treated the same way
   (``run_in``): the blade engaging the tape chatters in place before it cuts. A blade
   standing still there (or behind the front) whose F_t climbs steadily above sigma_k sigma
   is BUNCHING as at rest (step 5): a blade blocked from the start.
5. At rest (speed < slow_motion_threshold): only a residual above sigma_k sigma plus the
   static-friction allowance counts (a blade stalled against an obstruction, with the
   controller pushing), or one above sigma_k sigma while F_t climbs steadily for 0.4 s (a
   stall: static friction holds a force, it does not keep raising it); a deliberate stop
   lowers F_t and is never flagged.
6. Moving: BUNCHING if r > sigma_k sigma + A; TEARING (F_n < 0) or SLIDING (F_n > 0) if
   r < -max(sigma_k sigma + A, loss_fraction F̂_c) (a loss of cutting force loses a good part
   of F_c), or if r < 0 and F_t is below what any tape takes to cut, fc_min + mu_min |F_n|,
   by more than sigma_k times the sensor noise (however uncertain the estimate still is);
   F_n exactly 0 reads SLIDING;
   A = breakaway_allowance exp(-min((t - t_restart)/tau,
   (s - s_restart)/breakaway_length)) is the expected breakaway after a restart from rest,
   decaying with time or travel, whichever is slower (the rest and the restart timed from
   the position over 40 ms, not from one speed sample; a rest ends only after four
   successive samples advancing, so a jittered position sample does not end it, or once it
   has crept by slow_motion_threshold times rest_time, so a slow noisy cut is no rest).
   Gradual pile-ups: BUNCHING also if the tracker's prediction rises above a slow
   reference estimate's by more than drift_margin + sigma_k sigma_d (a rise of the
   resistance faster than the seam drifts).
   A SLIDING/TEARING reading while |F_n| falls steadily (the means of four successive
   40 ms blocks each below the one before) is the blade being lifted out of the tape, F_t falling
   with it: it counts as a normal reading (``lifting``).
   A condition is flagged once its samples outnumber the other readings by
   ``persistence`` (each other reading takes one count off, so a stick-slipping bunching
   still adds up; a reading above sigma_k sigma that only the static-friction allowance
   excuses, and a SLIDING/TEARING reading within ``release_time`` of a BUNCHING reading
   (the release of a stall), neither add to nor take from a pending BUNCHING); while it is
   pending the estimator does not learn (so an onset is not absorbed).
7. NORMAL: the tracker and the reference update (random-walk Kalman filters whose process
   noise is proportional to the length of fresh tape cut since the last update: the
   material varies along the seam, not with time), unless the breakaway is still settling
   or the blade is within settle_length of where a flagged anomaly ended (``settling``).
   While |F_n| hardly varies (the paper's observability test fails) mu gets no process
   noise: the data then hardly tell mu from F_c, and noise on the
   regressor would drag mu towards 0; mu also returns to its prior over
   ``mu_reversion_length`` of such cutting, F_c taking the difference (the prediction at
   that |F_n| unchanged). An update of the tracker to mu < 0 holds mu and lets F_c alone
   learn (a Schmidt-Kalman "consider" update); any other estimate with mu < 0 or
   mu > mu_max, or F_c below fc_min (a tape that needs no force to cut is no tape), is
   rejected whole, as the paper rejects negative estimates.

When a flagged anomaly ends (or turns into another kind), the tracker is re-anchored on the
reference, which has not followed the anomaly; without that, a tracker that absorbed part
of a pile-up before the flag reads every normal sample after it as TEARING or SLIDING.
When the fresh tape refused as anomalous since the first contact exceeds both
relearn_length and relearn_ratio times the tape the estimate was learned on, the estimate
is what is wrong (learned on an anomaly in the first seconds, reference and all): both
filters restart from the prior (``relearned``).
:meth:`reset` (the operator's resume) clears only the latch, as in the paper's monitor, so
a replay of a log without the resume times reproduces the on-board monitor exactly.
"""

from __future__ import annotations

import math

from mlicut.monitor.conditions import Condition, Reason
from mlicut.monitor.estimators import kalman_update, kalman_update_holding_mu
from mlicut.monitor.params import MonitorParams
from mlicut.monitor.task_monitor import POSITION_LIMIT, MonitorOutput, TaskMonitor

# Squared first differences above this many times the current noise variance are an onset
# or a restart, not noise: clipped before they enter the noise estimate.
_NOISE_CLIP = 25.0
_NOISE_MIN = 1e-6  # N^2: a floor so a noiseless trace keeps a finite normalized test
# A retreat from the front deeper than this is a back-off (the operator's are 1-4 mm);
# shallower ones are the blade's chatter against the tape, which stays engaged.
_BACKOFF = 3e-4  # m
# The motion test spans this many sample intervals (40 ms at 100 Hz): over one or two,
# position noise of a few um per sample (independent set 4) reads as motion at rest again.
_MOTION_SPAN = 4
# A stall against an obstruction: F_t climbing while the blade stands, _RISE_BLOCKS
# successive blocks of _RISE_BLOCK samples (0.4 s at 100 Hz), each block's mean above the one
# before by more than max(_RISE_MIN, 2 sigma of the difference of two block means, half the
# mean step). A
# deliberate stop lets F_t relax; the stick before a breakaway, and a stick-slip's stalls,
# climb for 0.15 s at most.
_RISE_BLOCK = 10  # samples
_RISE_BLOCKS = 4
_RISE_MIN = 0.1  # N
_RISE_SAMPLES = _RISE_BLOCK * _RISE_BLOCKS
_P_MAX = 100.0  # ceiling on each variance (mixed units, as the kalman estimator's p_max)
# Lift-off: |F_n| falling in _LIFT_BLOCKS successive blocks of _LIFT_BLOCK samples, each
# block's mean below the one before by more than max(_LIFT_MIN_DROP, _LIFT_K sigma of the
# difference of two block means), sigma from the samples' scatter about their block means.
# A slip or a tear changes |F_n| by a step or a short dip, which makes at most two
# successive block drops; a blade lifted out of the tape while moving (|F_n| to 0 over
# 0.15-0.5 s) makes three or more.
_LIFT_BLOCK = 4  # samples
_LIFT_BLOCKS = 4
_LIFT_MIN_DROP = 0.1  # N
_LIFT_K = 2.0

_NAN, _INF, _NEG_INF = math.nan, math.inf, -math.inf
_new_tuple = tuple.__new__  # see _out
# Enum members as module constants: `Condition.NORMAL` is an attribute lookup through the
# enum's metaclass (90 ns here, against 11 ns for a global), and a step reads a dozen of them.
_NORMAL, _BUNCHING, _TEARING, _SLIDING = (
    Condition.NORMAL, Condition.BUNCHING, Condition.TEARING, Condition.SLIDING)
_UPDATED, _ANOMALY, _NEGATIVE, _SETTLING = (
    Reason.UPDATED, Reason.ANOMALY, Reason.NEGATIVE_ESTIMATE, Reason.SETTLING)
_NO_CONTACT, _NOT_MOVING, _BEHIND_FRONT, _RUN_IN, _LIFTING, _RELEARNED = (
    Reason.NO_CONTACT, Reason.NOT_MOVING, Reason.BEHIND_FRONT, Reason.RUN_IN, Reason.LIFTING,
    Reason.RELEARNED)


class RobustTaskMonitor(TaskMonitor):
    """The robust detector (see the module docstring); ``step`` takes the blade position.

    Args:
        params: the tuning; see :class:`MonitorParams` (the robust fields). The default,
            ``MonitorParams()``, names this detector.
    """

    __slots__ = (
        "_rp", "_ref", "_noise_var", "_e_prev", "_rest_since", "_t_restart",
        "_front", "_pending", "_count", "_s_last", "_rejoin", "_flagged", "_bound",
        "_run_in_end", "_t_bunching", "_first_contact", "_model_var", "_track_t", "_track_s",
        "_track_head", "_s_restart", "_ft_ring", "_ft_head", "_advance_run", "_s_rest",
        "_creep", "_learned", "_refused", "_settle_until",
    )

    def reinitialize(self) -> None:
        """Full restart: prior estimate and covariance, empty window, no front, no abort."""
        super().reinitialize()
        p = self._params
        self._rp = p
        self._p11, self._p12, self._p22 = p.p0_mu, 0.0, p.p0_fc
        self._ref = (p.mu0, p.fc0, p.p0_mu, 0.0, p.p0_fc)
        self._noise_var = p.noise0 * p.noise0
        self._e_prev = _NAN
        self._rest_since = _NEG_INF  # the blade starts at rest
        self._t_restart = _NEG_INF
        self._s_restart = _NAN  # the position at the last restart (m)
        self._advance_run = 0  # successive samples advancing
        self._s_rest = _NAN  # where the current rest began (m)
        self._front = _NEG_INF
        self._pending = _NORMAL
        self._count = 0
        self._s_last = _NAN
        # Ring of the last _MOTION_SPAN (t, s); the head is the oldest (NaN: none yet).
        self._track_t, self._track_s = [_NAN] * _MOTION_SPAN, [_NAN] * _MOTION_SPAN
        self._track_head = 0
        self._ft_ring = [_NAN] * _RISE_SAMPLES
        self._ft_head = 0
        self._rejoin = _NEG_INF
        self._flagged = _NORMAL
        self._bound = _NAN
        self._run_in_end = _NAN  # set at the first contact
        self._first_contact = 0  # contact samples since the first contact (capped)
        self._t_bunching = _NEG_INF  # time of the last BUNCHING reading
        self._learned = 0.0  # m of fresh tape the estimate has learned from
        self._refused = 0.0  # m of fresh tape refused as anomalous since then
        self._settle_until = _NEG_INF  # m: nothing learned before, after an anomaly's end

    def _apply_params(self, p: MonitorParams) -> None:
        super()._apply_params(p)
        self._rp = p
        self._model_var = p.model_sigma ** 2  # N^2, the model's own error as a variance
        self._creep = p.slow_motion_threshold * p.rest_time  # m, see _creeping

    @property
    def reference(self) -> tuple[float, float]:
        """(mu, F_c) of the slow reference estimate (-, N)."""
        return self._ref[0], self._ref[1]

    @property
    def noise_sigma(self) -> float:
        """The online estimate of the residual's sensor noise (N)."""
        return math.sqrt(self._noise_var)

    @property
    def front(self) -> float:
        """The cut front: farthest position along the seam reached in contact (m)."""
        return self._front

    @property
    def bound(self) -> float:
        """The bound the last sample's residual was judged against: |r| above it is an
        anomaly (N; sigma_k sigma plus the breakaway allowance, or the full allowance at
        rest or behind the cut front, where only r above it counts). NaN when the last
        sample was not judged (no contact, FAULT)."""
        return self._bound

    def prediction_sigma(self, f_n: float) -> float:
        """Standard deviation of the prediction F̂_t at normal force f_n (N)."""
        return self._sigma(abs(f_n))

    def _sigma(self, fa: float) -> float:
        """prediction_sigma at |F_n| = fa (N)."""
        hph = _hph(fa, self._p11, self._p12, self._p22)
        return math.sqrt(hph + self._noise_var + self._model_var)

    def copy(self) -> RobustTaskMonitor:
        """An independent copy."""
        new = object.__new__(RobustTaskMonitor)
        for cls in (TaskMonitor, RobustTaskMonitor):
            for name in cls.__slots__:
                setattr(new, name, getattr(self, name))
        new._bt = self._bt[:]
        new._bf = self._bf[:]
        new._health = self._health.copy()
        new._track_t, new._track_s = self._track_t[:], self._track_s[:]
        new._ft_ring = self._ft_ring[:]
        return new

    def step(self, t: float, f_t: float, f_n: float, speed: float,
             in_contact: bool | None = None, s: float | None = None) -> MonitorOutput:
        """Process one sample (see the module docstring).

        Args:
            t: sample time (s), strictly increasing.
            f_t: measured force along the cut, positive opposing the motion (N).
            f_n: measured normal force, positive in compression, negative in tension (N).
            speed: blade speed along the cut (m/s; negative when backing off).
            in_contact: contact flag if the caller knows it; None uses
                |F_n| >= contact_threshold.
            s: blade position along the seam (m); None integrates the speed instead.
        """
        p = self._rp
        self._bound = _NAN
        if not (self.sane(t, f_t, f_n, speed)
                and (s is None or -POSITION_LIMIT <= s <= POSITION_LIMIT)):
            self._count = 0
            return self._fault(f_t, f_n)
        dt = t - self._t_last if self._t_last > _NEG_INF else 0.0
        self._t_last = t
        slope = self._push(t, f_n)
        k = self._ft_head  # F_t's ring for the stall test (_rising)
        self._ft_ring[k] = f_t
        self._ft_head = k + 1 if k + 1 < _RISE_SAMPLES else 0
        fa = abs(f_n)
        m, c = self._m, self._c
        f_hat = m * fa + c
        r = f_t - f_hat

        s_last = self._s_last  # NaN before the first sample
        if s is None:
            # No position given: the robot's own odometry, the speed integrated.
            s = (0.0 if math.isnan(s_last) else s_last) + speed * dt
        self._s_last = s
        moving = speed >= p.slow_motion_threshold
        # The rest and the restart are timed from the position, a sample is judged moving or
        # at rest from its speed: the stalls of a stick-slipping cut are judged at rest but
        # are no rest that earns a new breakaway. A rest ends only after _MOTION_SPAN samples
        # advancing (a jittered position sample inside a stop is no motion, independent
        # set 4); the restart is the first of them.
        # A rest may not creep (_creeping): a slow cut whose position scatters fails the
        # 40 ms test now and then, and is no rest.
        if self._advancing(t, s, speed):
            if self._advance_run == 0 and t - self._rest_since >= p.rest_time:
                self._t_restart = t
                self._s_restart = s
            self._advance_run += 1
            if self._advance_run >= _MOTION_SPAN or self._creeping(s):
                self._rest_since = _INF
        else:
            self._advance_run = 0
            if self._rest_since == _INF or self._creeping(s):
                self._rest_since = t
                self._s_rest = s
        if in_contact is None:
            # After the first contact a cutting resistance also means contact: a shallow
            # position-mode cut (or a sinking blade) can cut at F_t ~ 5 N with |F_n| under
            # contact_threshold, and reading that as no contact left a pile-up unjudged
            # for 3.3 mm (evaluation seed 17, trial 4). Before the first contact F_t alone
            # is not trusted: one noisy sample would start the run-in in free space.
            contact = fa >= p.contact_threshold or (
                f_t >= p.resistance_contact and not math.isnan(self._run_in_end))
        else:
            contact = in_contact
        if not contact:
            if self._first_contact < p.persistence:
                # A first contact shorter than `persistence` samples was noise in free
                # space: the run-in starts again at the next contact. Such a sample,
                # followed by an alignment move in the air, had used up the run-in before
                # the blade touched the tape (independent set 3 without its contact flag:
                # learned at the touchdown, F̂_c went to 0 and the cut read BUNCHING for
                # 17 s). A longer contact is kept: flickering |F_n| at light contact must
                # not restart the run-in of a cut under way.
                self._run_in_end = _NAN
                self._first_contact = 0
            return self._quiet(f_hat, r, slope, _NO_CONTACT)
        if math.isnan(self._run_in_end):
            self._run_in_end = s + p.run_in
        if self._first_contact < p.persistence:
            self._first_contact += 1
        front = self._front
        at_front = self._at_front(s, moving)
        # Fresh tape is the front's advance (none at the first contact): a blade chattering
        # at its front by less than a back-off counted each forward stroke again, so a
        # review's lock-in under +-0.12 mm stick-slip relearned after 14.6 mm of tape, not
        # 20, and the filters' process noise per metre was inflated the same way.
        ds = self._front - front if front > _NEG_INF else 0.0
        sigma = self._sigma(fa)
        if not at_front or self._front < self._run_in_end:
            # Re-travelling the cut slot meets friction only, F_t below the prediction; the
            # blade engaging the tape at the first contact chatters in place, F_t swinging
            # by several N either way before it breaks through. Neither is judged as
            # SLIDING/TEARING nor learned from: one sample learned at the bottom of a
            # swing sets the prior-uncertain estimate, and the steady cut then reads as
            # BUNCHING after every resume. A resistance far ABOVE the prediction is still
            # judged (a bunching springs the compliant arm back behind its front; a blade
            # blocked from the start): against the full static-friction allowance.
            reason = _BEHIND_FRONT if not at_front else _RUN_IN
            bound = p.sigma_k * sigma + p.breakaway_allowance
            self._bound = bound
            found = _BUNCHING if r > bound else _NORMAL
            excused = r > p.sigma_k * sigma
            if excused and found is _NORMAL and not moving and self._rising():
                # A blade blocked within its first millimetre, F_t climbing to 9-19 N under
                # the prior-wide bound: 9 of independent set 5's 14 missed obstructions
                # (development seeds) until the rest's climbing-stall test applied here.
                found = _BUNCHING
            return self._judge(found, f_hat, r, slope, reason, excused)

        # The breakaway decays with time and with travel, whichever is slower: a slow cut
        # (1 mm/s) meets its static-friction peak 0.3-0.5 s after it starts, once the
        # blade has taken up the tape's give (independent set 4: 54 false BUNCHING flags
        # within 0.5 s of a restart with the time decay alone).
        decay = (t - self._t_restart) / p.breakaway_tau
        travel = (s - self._s_restart) / p.breakaway_length
        # (Before any restart the travel is NaN and the time's infinite decay is taken.)
        elapsed = travel if travel < decay else decay
        allowance = p.breakaway_allowance * math.exp(-elapsed) if elapsed > 0.0 else (
            p.breakaway_allowance)
        if not moving:
            # A stalled blade pushed against an obstruction: full static-friction allowance.
            bound = p.sigma_k * sigma + p.breakaway_allowance
            self._bound = bound
            found = _BUNCHING if r > bound else _NORMAL
            excused = r > p.sigma_k * sigma
            if excused and found is _NORMAL and self._rising():
                # Above sigma_k sigma and still climbing: the blade is pushed against an
                # obstruction, not held by static friction (independent sets 4 and 5: the
                # blade creeps at 0-0.2 mm/s while F_t rises towards 8-20 N; the full
                # allowance alone let 14 of 48 and 22 of 73 such stalls go unflagged).
                found = _BUNCHING
            return self._judge(found, f_hat, r, slope, _NOT_MOVING, excused)
        found = self._classify(f_t, f_n, fa, r, sigma, allowance)
        if self._flagged and found is not self._flagged:
            # A flagged anomaly ended (or turned into another kind): the tracker may have
            # absorbed part of its onset before the flag, so judge again from the reference.
            # And learn nothing for settle_length: the tail of a tear (F_t climbing back
            # to the tape's level) reads normal within the bound, and learned it set F̂_c
            # to its floor, the cut after then reading BUNCHING (independent set 4, seeds
            # 11000-11299: 10 of its 54 false alarms went with 1 mm).
            self._reanchor()
            self._settle_until = s + p.settle_length
            m, c = self._m, self._c
            f_hat = m * fa + c
            r = f_t - f_hat
            sigma = self._sigma(fa)
            found = self._classify(f_t, f_n, fa, r, sigma, allowance)
        if found is not _NORMAL or self._pending is not _NORMAL:
            # A normal sample while a condition is pending is judged, not learned from.
            self._refused += ds
            if (self._refused > p.relearn_length
                    and self._refused > p.relearn_ratio * self._learned):
                return self._relearn(f_hat, r, slope)
            return self._judge(found, f_hat, r, slope, _ANOMALY,
                               r > p.sigma_k * sigma)
        if allowance > 0.1 * sigma or s < self._settle_until:
            self._e_prev = _NAN
            return self._out(_NORMAL, f_hat, r, slope, False, _SETTLING)
        self._learn_noise(f_t - m * fa, dt)
        return self._update(fa, r, f_hat, slope, ds)

    # --- pieces of step() ---------------------------------------------------------------
    def _advancing(self, t: float, s: float, speed: float) -> bool:
        """Whether the blade has moved forward at slow_motion_threshold or faster over the
        last _MOTION_SPAN sample intervals, from the position (the speed sample itself
        before the first _MOTION_SPAN samples). A speed sample alone is not trusted at
        rest: an encoder's differentiated speed scatters by up to 0.6 mm/s there
        (independent set 4), twice the threshold, and each such sample restarted the
        timing of the rest."""
        k = self._track_head
        t0, s0 = self._track_t[k], self._track_s[k]  # _MOTION_SPAN samples ago
        self._track_t[k], self._track_s[k] = t, s
        self._track_head = k + 1 if k + 1 < _MOTION_SPAN else 0
        if math.isnan(t0):
            return speed >= self._rp.slow_motion_threshold
        return s - s0 >= self._rp.slow_motion_threshold * (t - t0)

    def _creeping(self, s: float) -> bool:
        """Whether the blade at s (m) is beyond where the current rest began by more than
        the threshold speed covers in rest_time: such a rest is timed again from here."""
        return s - self._s_rest > self._creep

    def _classify(self, f_t: float, f_n: float, fa: float, r: float, sigma: float,
                  allowance: float) -> Condition:
        """Table I on the normalized bound, plus the pile-up test against the reference
        (fa = |f_n|, N).

        A loss of cutting force (TEARING, SLIDING) is judged only for a reading below its
        prediction, and must also be a loss: F_t below the prediction by at least
        loss_fraction of F̂_c (the domain's tears and slips leave at most 30 % of F_c; a
        material that cuts a little easier than predicted is not a loss), or F_t below what
        any tape takes to cut (`_below_any_tape`), however uncertain the estimate still is.
        (A prediction itself below that floor, a μ̂ under mu_min at a high |F_n|, leaves the
        floor unused for readings above it.)"""
        p = self._rp
        bound = p.sigma_k * sigma + allowance
        self._bound = bound
        if r > bound or self._above_reference(f_t, fa, allowance):
            return _BUNCHING
        if r >= 0.0:  # F_t at or above its prediction: no loss
            return _NORMAL
        loss = p.loss_fraction * self._c
        if r < -(bound if bound > loss else loss) or self._below_any_tape(f_t, fa):
            # Table I by the sign of F_n; exactly 0 N (a clamped or dead-banded sensor) is
            # named SLIDING rather than left unjudged and learned from.
            return _TEARING if f_n < 0.0 else _SLIDING
        return _NORMAL

    def _below_any_tape(self, f_t: float, fa: float) -> bool:
        """Whether F_t (N) is below fc_min + mu_min fa (fa = |F_n|, N), the least force any
        tape of the domain takes to cut at this normal force, by more than sigma_k times
        the sensor noise. An estimate learned over the first second of a cut has a prior-wide sigma,
        and a tear or slip there went unflagged and was learned as the material
        (independent sets 4 and 5), which then read BUNCHING for the rest of the cut."""
        p = self._rp
        deficit = p.fc_min + p.mu_min * fa - f_t
        # Squared, to spare a sqrt per sample: deficit > sigma_k * sqrt(noise_var).
        return deficit > 0.0 and deficit * deficit > p.sigma_k * p.sigma_k * self._noise_var

    def _at_front(self, s: float, moving: bool) -> bool:
        """Whether the blade at s (m) cuts fresh tape. After it has been behind the front
        (a back-off), it must pass the old front by as far as it retreated, at most
        front_tolerance, first: the last stretch of the old slot and the first of new tape
        are not told apart reliably. (A bunching or the blade's stick-slip in the loop push
        it back by up to a millimetre; a full front_tolerance after each such retreat
        left a slow cut unjudged most of the time.)"""
        p = self._rp
        depth = self._front - s
        if depth > _BACKOFF:
            self._rejoin = max(self._rejoin, self._front + min(p.front_tolerance, depth))
        if s < self._rejoin:
            return False
        if moving and s > self._front:
            self._front = s
        return True

    def _relearn(self, f_hat: float, r: float, slope: float) -> MonitorOutput:
        """Both filters restart from the prior, nothing pending or flagged (the latch
        stays): the fresh tape refused as anomalous has outgrown relearn_length and
        relearn_ratio times the tape the estimate was learned on, so the estimate, not the
        tape, is wrong.
        Independent set 4 (development seeds), trace 153: a tear in the first second of a
        tension cut, learned on 0.1 mm of tape as the material (F̂_t 2.4 N against 4.7),
        read the next 40 s as BUNCHING, four false alarms; the reference, as young,
        had learned it too, so re-anchoring could not help. A real anomaly on an estimate
        learned on more than 1/relearn_ratio of its length is never relearned."""
        p = self._rp
        prior = (p.mu0, p.fc0, p.p0_mu, 0.0, p.p0_fc)
        self._m, self._c, self._p11, self._p12, self._p22 = prior
        self._ref = prior
        self._learned = self._refused = 0.0
        self._pending = self._flagged = _NORMAL
        self._count = 0
        self._e_prev = _NAN
        return self._out(_NORMAL, f_hat, r, slope, False, _RELEARNED)

    def _reanchor(self) -> None:
        """The tracker takes the reference's estimate and covariance."""
        self._m, self._c, self._p11, self._p12, self._p22 = self._ref
        self._flagged = _NORMAL

    def _out(self, cond: Condition, f_hat: float, r: float, slope: float, updated: bool,
             reason: Reason) -> MonitorOutput:
        # tuple.__new__ with the fields in order: the NamedTuple's own __new__ is a Python
        # function of nine arguments, 0.24 us of each step.
        return _new_tuple(MonitorOutput, (cond, f_hat, r, self._m, self._c, slope, updated,
                                          reason, self._abort))

    def _quiet(self, f_hat: float, r: float, slope: float, reason: Reason) -> MonitorOutput:
        """Nothing judged, nothing learned; a pending condition is dropped."""
        self._count = 0
        self._pending = _NORMAL
        self._e_prev = _NAN
        return self._out(_NORMAL, f_hat, r, slope, False, reason)

    def _judge(self, found: Condition, f_hat: float, r: float, slope: float,
               reason: Reason, excused: bool) -> MonitorOutput:
        """Persistence, nothing learned: a condition is flagged once it has outnumbered
        the other readings by `persistence` samples. Each sample of the pending kind adds
        one count, each other reading (normal or another kind) takes one off, and the
        pending kind changes only at zero. A strict run of `persistence` never formed in
        a stick-slipping bunching (development campaign seed 0, trial 3: F_t swinging
        between 3 and 14 N at 7 Hz against a prediction of 6 N, each slip reading normal
        or sliding), while the leak still ignores isolated outliers.

        `excused`: the residual is above sigma_k sigma but within the static-friction
        allowance (at rest, behind the front, or while a breakaway settles). Static friction
        and a pile-up both explain such a reading, so it neither adds to nor takes from a
        pending BUNCHING (against any other kind it counts as a normal reading). Counted as
        normal, the stalls of a blade stick-slipping through a bunching under slow force
        control (development seed 0, trial 3: moving samples 5-7 N above the prediction,
        resting ones 3-4.5 N above, under the 4.4 N rest bound) cancelled its moving
        samples, and the bunching was never flagged.

        A SLIDING or TEARING reading within `release_time` of the last BUNCHING reading
        holds a pending BUNCHING too: the blade jumping forward when a stall lets go reads
        far below the prediction without any loss of cutting force (evaluation seed 11,
        trial 3, slow force control: stall peaks 5-8 N above, slips 4-6 N below, the
        pending kind swinging between the two and never flagged). A real slip is judged
        once it has outlasted the hold."""
        self._e_prev = _NAN
        if found in (_SLIDING, _TEARING) and self._lifting():
            # F_t falls with |F_n| as the blade leaves the slit: a loss of cutting force
            # is not judged (independent generator set 3: 30 of its 32 false alarms were
            # lift-offs at the end of a cut, the operator still moving).
            found = _NORMAL
            reason = _LIFTING
        if found is _BUNCHING:
            self._t_bunching = self._t_last
        if self._pending is _BUNCHING and (
                (excused and found is _NORMAL)
                or (found in (_SLIDING, _TEARING)
                    and self._t_last - self._t_bunching <= self._rp.release_time)):
            # The count holds; nothing is flagged on a reading that is not itself anomalous.
            return self._out(_NORMAL, f_hat, r, slope, False, _ANOMALY)
        if found is self._pending and found is not _NORMAL:
            # Capped: once the anomaly ends, the flag stops at the next normal reading.
            self._count = min(self._count + 1, self._rp.persistence)
        elif self._count > 1:
            self._count -= 1
        else:
            self._count = 0 if found is _NORMAL else 1
            self._pending = found
        if self._pending is _NORMAL:
            return self._out(_NORMAL, f_hat, r, slope, False, reason)
        if self._count >= self._rp.persistence:
            self._abort = True
            self._flagged = found
            return self._out(found, f_hat, r, slope, False, _ANOMALY)
        return self._out(_NORMAL, f_hat, r, slope, False, _ANOMALY)

    def _rising(self) -> bool:
        """Whether F_t has risen steadily over the last _RISE_BLOCKS blocks of _RISE_BLOCK
        samples (constants above; sigma from the residual's noise estimate). False until
        the ring is full (NaN compares false)."""
        n, nb = _RISE_BLOCK, _RISE_BLOCKS
        ring, h = self._ft_ring, self._ft_head  # h: the oldest sample
        vals = ring[h:] + ring[:h]  # oldest first
        means = [sum(vals[j * n:(j + 1) * n]) / n for j in range(nb)]
        # Every step at least half the mean step as well: a quick rise to a plateau that
        # straddles block boundaries makes small steps at its ends, a steady climb does not.
        step = max(_RISE_MIN, 2.0 * math.sqrt(2.0 * self._noise_var / n),
                   0.5 * (means[-1] - means[0]) / (nb - 1))
        return all(means[j + 1] > means[j] + step for j in range(nb - 1))

    def _lifting(self) -> bool:
        """Whether |F_n| has fallen steadily over the last _LIFT_BLOCKS * _LIFT_BLOCK
        samples (the blade being lifted out of the tape; constants above). The samples are
        the observability window's, the current one included (none with a window shorter
        than that). The scatter of |F_n| about its block means gives the noise: it is
        F_n's own (a force loop's ripple, not only the sensor's), and a step inside a block
        (a tear) widens it, so a step is not read as a steady fall."""
        k, nb = _LIFT_BLOCK, _LIFT_BLOCKS
        if self._n < k * nb:
            return False
        w, h, bf = self._w, self._head, self._bf
        blocks = [[abs(bf[(h - 1 - j * k - i) % w]) for i in range(k)] for j in range(nb)]
        means = [sum(b) / k for b in blocks]  # newest block first
        scatter = sum((x - m) ** 2 for b, m in zip(blocks, means, strict=True) for x in b)
        var = scatter / (nb * (k - 1))  # of one sample about its block mean (N^2)
        drop = max(_LIFT_MIN_DROP, _LIFT_K * math.sqrt(2.0 * var / k))
        return all(means[j] < means[j + 1] - drop for j in range(nb - 1))

    def _above_reference(self, f_t: float, fa: float, allowance: float) -> bool:
        """Whether F_t has risen above the slow reference's prediction (at |F_n| = fa) by
        more than the seam's drift allows: a gradual pile-up that the tracker may have
        absorbed (forces in N)."""
        p = self._rp
        rm, rc, r11, r12, r22 = self._ref
        rise = f_t - (rm * fa + rc)
        # drift_margin stands for the model's error here (the seam's drift is what it bounds)
        margin = p.drift_margin + allowance
        if rise <= margin:  # the uncertainty term only adds to the margin
            return False
        return rise > margin + p.sigma_k * math.sqrt(_hph(fa, r11, r12, r22) + self._noise_var)

    def _learn_noise(self, e: float, dt: float) -> None:
        """Exponentially weighted variance of the residual's sample-to-sample change (/2:
        the difference of two independent noise samples has twice their variance)."""
        prev = self._e_prev
        self._e_prev = e
        if math.isnan(prev):
            return
        # (Conditionals, not min/max: a builtin call is 40 ns, and this runs every sample.)
        var = self._noise_var
        d2 = 0.5 * (e - prev) ** 2
        if d2 > _NOISE_CLIP * var:
            d2 = _NOISE_CLIP * var
        a = dt / self._rp.noise_tau
        if a > 1.0:
            a = 1.0
        var += a * (d2 - var)
        if var < _NOISE_MIN:
            var = _NOISE_MIN
        self._noise_var = var

    def _update(self, fa: float, r: float, f_hat: float, slope: float,
                ds: float) -> MonitorOutput:
        """Both filters learn from a NORMAL sample; process noise per metre of fresh tape."""
        p = self._rp
        # The model's own error enters R as well as the sensor's: the filters' memory then
        # depends little on how noisy this particular sensor is.
        rv = self._noise_var + self._model_var
        q_mu, q_fc = p.drift_mu * ds, p.drift_fc * ds
        k = p.reference_ratio
        rm, rc, r11, r12, r22 = self._ref
        e_ref = f_hat + r - (rm * fa + rc)
        # |F_n| hardly varying (the paper's observability test fails): mu does not
        # random-walk, so noise on the regressor cannot drag it far.
        # False while the window fills (NaN); the thresholds as the paper monitor keeps them
        observable = slope >= self._obs_thr or slope <= self._nobs_thr
        if not observable:
            q_mu = 0.0
        new = kalman_update(self._m, self._c, self._p11, self._p12, self._p22, fa, r,
                            q_mu, q_fc, rv, _P_MAX)
        if new[0] < 0.0:
            # F_c rising at a nearly constant |F_n| (the tape's engagement over its first
            # mm, the seam's drift) can push mu below 0 against the noise on |F_n|.
            # Rejecting the update froze the prediction while the resistance rose on: the
            # full update asks for mu < 0 in 130 of independent set 4's 300 development
            # traces, and trace 164 alone then read 4 false BUNCHING. Holding mu lets F_c
            # follow. Not at mu_max: a pile-up pushes F_n up with F_t, and F_c must not
            # absorb that (see below).
            new = kalman_update_holding_mu(self._m, self._c, self._p11, self._p12,
                                           self._p22, fa, r, q_mu, q_fc, rv, _P_MAX)
        ref = kalman_update(rm, rc, r11, r12, r22, fa, e_ref, k * q_mu, k * q_fc, rv, _P_MAX)
        if not observable:
            # The data say nothing about mu apart from F_c here: mu returns slowly to its
            # prior and F_c takes the difference, so the prediction at this |F_n| (all the
            # data do say) is unchanged while mu stays physical.
            a = min(1.0, ds / p.mu_reversion_length)
            new = _revert(new, fa, a, p.mu0)
            ref = _revert(ref, fa, a, p.mu0)
        # Physical estimates only, 0 <= mu <= mu_max and F_c >= fc_min (NaN fails every
        # comparison); anything else is rejected whole, estimate and covariance (the
        # tracker's mu < 0 was held above; the reference's is rejected, so that it keeps
        # to the material while the tracker follows). (Written out, not as a helper: two
        # calls were 0.15 us of the step.)
        mu_max, fc_min = p.mu_max, p.fc_min
        if not (0.0 <= new[0] <= mu_max and new[1] >= fc_min):
            return self._out(_NORMAL, f_hat, r, slope, False, _NEGATIVE)
        self._m, self._c, self._p11, self._p12, self._p22 = new
        self._learned += ds
        if 0.0 <= ref[0] <= mu_max and ref[1] >= fc_min:
            self._ref = ref
        return self._out(_NORMAL, f_hat, r, slope, True, _UPDATED)


def _hph(h: float, p11: float, p12: float, p22: float) -> float:
    """h P h^T for the regressor [h, 1] and P = [[p11, p12], [p12, p22]]: the variance of
    a prediction mu h + F_c from the estimate's covariance (N^2 at h = |F_n| in N)."""
    return h * (p11 * h + p12) + (p12 * h + p22)


def _revert(state: tuple[float, float, float, float, float], fa: float, a: float,
            mu0: float) -> tuple[float, float, float, float, float]:
    """Move mu a fraction `a` of the way to mu0 keeping mu |F_n| + F_c at |F_n| = fa."""
    m, c, p11, p12, p22 = state
    dm = a * (mu0 - m)
    return (m + dm, c - fa * dm, p11, p12, p22)


def make_monitor(params: MonitorParams | None = None) -> TaskMonitor:
    """The monitor that `params.estimator` names: RobustTaskMonitor for "robust", else the
    paper's TaskMonitor (with its RLS or Kalman estimator)."""
    params = params if params is not None else MonitorParams()
    if params.estimator == "robust":
        return RobustTaskMonitor(params)
    return TaskMonitor(params)
