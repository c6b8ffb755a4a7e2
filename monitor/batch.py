"""The Task Monitor over many parameter sets at once, vectorized with numpy (for tuning).

`run_monitor_batch(params_list, t, f_t, f_n, speed)` gives, for every parameter set p and
every sample k, exactly what ``run_monitor(params_list[p], t, f_t, f_n, speed)`` gives
(tests/test_monitor_batch.py checks it bit for bit). It loops over samples in Python and
does each sample's arithmetic on arrays of P parameter sets, so the per-sample Python cost
is paid once for all P sets: about 40 us per sample for P = 1000 instead of ~3 ms for a
thousand scalar monitors.

How equality is kept:

- The observability slope depends only on the window size and the F_n trace, not on the
  rest of the tuning. For each distinct window the slope (and the FAULT mask, which depends
  on the inputs alone) is taken from one scalar :class:`TaskMonitor` pass over the trace,
  so the running-sum arithmetic (with its periodic rebuilds) is the scalar one by
  construction; the vectorized part never recomputes it.
- The estimator arithmetic is written in the same operation order as
  ``TaskMonitor.step`` / ``estimators.kalman_update``: IEEE float64 element-wise numpy
  operations then give the same bits as the scalar Python floats.
- Each parameter set keeps its own estimate and covariance; an update is applied only where
  the scalar monitor would apply it (moving, in contact, NORMAL, observable, non-negative
  finite result), elsewhere the old values stay (``np.where``).

No reset: like :func:`run_monitor`, the abort is a latch over the whole trace (it does not
feed back into the conditions, so scoring needs only the conditions).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from mlicut.monitor.conditions import Condition, Reason
from mlicut.monitor.params import MonitorParams
from mlicut.monitor.task_monitor import SPEED_LIMIT, TaskMonitor

ALL_FIELDS = ("condition", "f_t_hat", "residual", "mu_hat", "fc_hat", "slope", "updated",
              "reason", "abort")


class BatchRun(NamedTuple):
    """Outputs of :func:`run_monitor_batch`: arrays of shape (samples, parameter sets).

    Fields not asked for are None. ``condition`` and ``reason`` are int8 codes,
    ``updated`` and ``abort`` bool, the rest float64 (N, or - for mu_hat, N/s for slope).
    """

    condition: np.ndarray | None
    f_t_hat: np.ndarray | None
    residual: np.ndarray | None
    mu_hat: np.ndarray | None
    fc_hat: np.ndarray | None
    slope: np.ndarray | None
    updated: np.ndarray | None
    reason: np.ndarray | None
    abort: np.ndarray | None


def window_pass(window: int, t: np.ndarray, f_t: np.ndarray, f_n: np.ndarray,
                speed: np.ndarray, force_range: float = MonitorParams().force_range
                ) -> tuple[np.ndarray, np.ndarray]:
    """(slope per sample (N/s), FAULT mask) of the scalar monitor with this window.

    The monitor never updates (every sane speed is replaced by -1 m/s, below any motion
    threshold; the others stay so the fault mask is kept): the slope and the fault decision
    do not depend on the estimate, only on the inputs, the window and the full scale (N).
    """
    speed = np.where(np.abs(speed) <= SPEED_LIMIT, -1.0, speed)
    mon = TaskMonitor(MonitorParams(window=int(window), force_range=force_range))
    step = mon.step
    slope = np.empty(len(t))
    fault = np.zeros(len(t), dtype=bool)
    fault_code = Condition.FAULT
    for k, (a, b, c, d) in enumerate(zip(t.tolist(), f_t.tolist(), f_n.tolist(),
                                         speed.tolist(), strict=True)):
        out = step(a, b, c, d)
        slope[k] = out.slope
        fault[k] = out.condition is fault_code
    return slope, fault


def _column(params: Sequence[MonitorParams], name: str) -> np.ndarray:
    return np.array([getattr(p, name) for p in params], dtype=float)


def run_monitor_batch(params_list: Sequence[MonitorParams], t: Sequence[float],
                      f_t: Sequence[float], f_n: Sequence[float], speed: Sequence[float],
                      in_contact: Sequence[bool] | None = None, *,
                      fields: Sequence[str] = ("condition",)) -> BatchRun:
    """Replay one trace through P monitors at once.

    Args:
        params_list: P parameter sets (any mix of estimators, windows, thresholds).
        t, f_t, f_n, speed: equal-length traces (s, N, N, m/s), as for ``run_monitor``.
        in_contact: optional per-sample contact flags (as for ``run_monitor``).
        fields: which outputs to return (names of :data:`ALL_FIELDS`); memory is
            samples x P per field, so a tuner asks only for ``condition``.

    Returns:
        A :class:`BatchRun` with (samples, P) arrays for the requested fields.
    """
    params = list(params_list)
    if not params:
        raise ValueError("params_list is empty")
    bad = set(fields) - set(ALL_FIELDS)
    if bad:
        raise ValueError(f"unknown output fields {sorted(bad)}")
    cols = [np.asarray(a, dtype=float) for a in (t, f_t, f_n, speed)]
    if len({c.shape for c in cols}) != 1 or cols[0].ndim != 1:
        raise ValueError("t, f_t, f_n and speed must be 1-D of equal length")
    t_a, ft_a, fn_a, sp_a = cols
    n, npar = len(t_a), len(params)
    contact = None
    if in_contact is not None:
        contact = np.asarray(in_contact).astype(bool)
        if contact.shape != t_a.shape:
            raise ValueError("in_contact must have the length of t")

    # Per-window slope and the fault mask (param-independent apart from the window).
    ranges = {p.force_range for p in params}
    if len(ranges) != 1:
        raise ValueError("all parameter sets must share force_range (it decides the FAULTs)")
    windows = sorted({p.window for p in params})
    slope_of: dict[int, np.ndarray] = {}
    fault = np.zeros(n, dtype=bool)
    for w in windows:
        slope_of[w], fault = window_pass(w, t_a, ft_a, fn_a, sp_a, params[0].force_range)
    # slope_mat[k, p]: the slope parameter set p sees at sample k.
    win_idx = np.array([windows.index(p.window) for p in params])
    slopes = np.stack([slope_of[w] for w in windows], axis=1)  # (n, n_windows)

    obst = _column(params, "obstruction_threshold")
    tear = _column(params, "tearing_threshold")
    slide = _column(params, "sliding_threshold")
    obs_thr = _column(params, "observability_threshold")
    motion = _column(params, "motion_threshold")
    contact_thr = _column(params, "contact_threshold")
    kalman = np.array([p.estimator == "kalman" for p in params])
    any_kalman, any_paper = bool(kalman.any()), bool((~kalman).any())
    lam_mu = _column(params, "lambda_mu")
    lam_fc = _column(params, "lambda_fc")
    g11 = 1.0 / (lam_mu * lam_mu)
    g12 = 1.0 / (lam_mu * lam_fc)
    g22 = 1.0 / (lam_fc * lam_fc)
    q = np.array([p.kalman_q for p in params], dtype=float)
    q1, q2 = q[:, 0], q[:, 1]
    kr = _column(params, "kalman_r")
    pmax = _column(params, "kalman_p_max")

    m = _column(params, "mu0")
    c = _column(params, "fc0")
    p11 = _column(params, "p0")
    p12 = np.zeros(npar)
    p22 = _column(params, "p0")
    abort = np.zeros(npar, dtype=bool)

    want = set(fields)
    out: dict[str, np.ndarray] = {}
    for name in want:
        dtype = {"condition": np.int8, "reason": np.int8, "updated": bool,
                 "abort": bool}.get(name, float)
        out[name] = np.empty((n, npar), dtype=dtype)

    NORMAL, BUNCHING, TEARING, SLIDING, FAULT = (int(Condition.NORMAL),
                                                 int(Condition.BUNCHING),
                                                 int(Condition.TEARING),
                                                 int(Condition.SLIDING),
                                                 int(Condition.FAULT))
    ftl, fnl, spl = ft_a.tolist(), fn_a.tolist(), sp_a.tolist()
    single_window = len(windows) == 1
    zeros_i8 = np.zeros(npar, dtype=np.int8)
    for k in range(n):
        f_t_k = ftl[k]
        f_n_k = fnl[k]
        slope = slopes[k, 0] if single_window else slopes[k, win_idx]
        if fault[k]:
            # As TaskMonitor._fault: nothing changes but the latch.
            abort[:] = True
            if want - {"condition", "abort", "reason", "updated"}:
                f_hat = m * abs(f_n_k) + c
                r = f_t_k - f_hat
            _store(out, k, condition=np.full(npar, FAULT, np.int8),
                   f_t_hat=f_hat if "f_t_hat" in want else None,
                   residual=r if "residual" in want else None, mu_hat=m, fc_hat=c,
                   slope=slope, updated=np.zeros(npar, bool),
                   reason=np.full(npar, int(Reason.FAULT), np.int8), abort=abort)
            continue
        fa = f_n_k if f_n_k >= 0.0 else -f_n_k
        f_hat = m * fa + c
        r = f_t_k - f_hat
        moving = ~(spl[k] < motion)
        in_c = (fa >= contact_thr) if contact is None else np.full(npar, bool(contact[k]))
        active = moving & in_c
        cond = zeros_i8.copy()
        bunch = active & (r > obst)
        cond[bunch] = BUNCHING
        rest = active & ~bunch
        if f_n_k < 0.0:
            tear_m = rest & (r < -tear)
            cond[tear_m] = TEARING
        elif f_n_k > 0.0:
            slide_m = rest & (r < -slide)
            cond[slide_m] = SLIDING
        anomaly = cond != NORMAL
        abort |= anomaly
        normal_active = active & ~anomaly
        # NaN slope (window not full) compares False both ways: not observable.
        observable = (slope >= obs_thr) | (slope <= -obs_thr)
        try_update = normal_active & observable
        if try_update.any():
            m2 = np.empty(npar)
            c2 = np.empty(npar)
            n11 = np.empty(npar)
            n12 = np.empty(npar)
            n22 = np.empty(npar)
            if any_paper:
                sel = ~kalman
                ph1 = p11[sel] * fa + p12[sel]
                ph2 = p12[sel] * fa + p22[sel]
                s = fa * ph1 + ph2 + 1.0
                k1 = ph1 / s
                k2 = ph2 / s
                m2[sel] = m[sel] + k1 * r[sel]
                c2[sel] = c[sel] + k2 * r[sel]
                n11[sel] = (p11[sel] - k1 * ph1) * g11[sel]
                n12[sel] = (p12[sel] - k1 * ph2) * g12[sel]
                n22[sel] = (p22[sel] - k2 * ph2) * g22[sel]
            if any_kalman:
                sel = kalman
                a, b_, cc, d, e = _kalman(m[sel], c[sel], p11[sel], p12[sel], p22[sel], fa,
                                          r[sel], q1[sel], q2[sel], kr[sel], pmax[sel])
                m2[sel], c2[sel], n11[sel], n12[sel], n22[sel] = a, b_, cc, d, e
            with np.errstate(invalid="ignore", over="ignore"):
                valid = (m2 >= 0.0) & (c2 >= 0.0) & (m2 - m2 == 0.0) & (c2 - c2 == 0.0)
            accept = try_update & valid
            m = np.where(accept, m2, m)
            c = np.where(accept, c2, c)
            p11 = np.where(accept, n11, p11)
            p12 = np.where(accept, n12, p12)
            p22 = np.where(accept, n22, p22)
        else:
            accept = try_update  # all False
        if "reason" in want:
            reason = np.full(npar, int(Reason.UPDATED), np.int8)
            reason[try_update & ~accept] = int(Reason.NEGATIVE_ESTIMATE)
            reason[normal_active & ~observable] = int(Reason.LOW_OBSERVABILITY)
            reason[anomaly] = int(Reason.ANOMALY)
            reason[moving & ~in_c] = int(Reason.NO_CONTACT)
            reason[~moving] = int(Reason.NOT_MOVING)
        else:
            reason = None
        _store(out, k, condition=cond, f_t_hat=f_hat, residual=r, mu_hat=m, fc_hat=c,
               slope=slope, updated=accept, reason=reason, abort=abort)
    return BatchRun(**{name: out.get(name) for name in ALL_FIELDS})


def _store(out: dict[str, np.ndarray], k: int, **values: np.ndarray | None) -> None:
    for name, arr in out.items():
        arr[k] = values[name]


def _kalman(m, c, p11, p12, p22, h1, e, q1, q2, r, p_max):
    """``estimators.kalman_update`` on arrays, in the same operation order (same bits)."""
    grow1 = p11 + q1
    p11 = np.where(grow1 <= p_max, grow1, np.where(p11 < p_max, p_max, p11))
    grow2 = p22 + q2
    p22 = np.where(grow2 <= p_max, grow2, np.where(p22 < p_max, p_max, p22))
    ph1 = p11 * h1 + p12
    ph2 = p12 * h1 + p22
    s = h1 * ph1 + ph2 + r
    k1 = ph1 / s
    k2 = ph2 / s
    return (m + k1 * e, c + k2 * e, p11 - k1 * ph1, p12 - k1 * ph2, p22 - k2 * ph2)
