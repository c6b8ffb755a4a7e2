"""The monitor report figure, in the manner of the paper's Fig. 7.

Panels, top to bottom, sharing the time axis:

1. measured F_t and the prediction F̂_t with a band: for the robust detector its own
   detection bound, F̂_t ± b(t) with b = sigma_k·σ + A(t) the bound each residual was judged
   against (:attr:`RobustTaskMonitor.bound`, recomputed by replaying the monitor on the
   logged inputs, which reproduces the on-board monitor exactly); for the paper's monitor,
   which has no σ, F̂_t ± k·σ_r with σ_r the running standard deviation of the residual
   r = F_t − F̂_t over its window (how far F_t scatters, not a covariance);
2. the residual r with the detection bound: ±b(t) for the robust detector, the paper's
   fixed thresholds (+obstruction, −sliding, −tearing) otherwise;
3. F_n; 4. μ̂_k; 5. F̂_c; 6. the observability slope a with its ±threshold;
7. a thin strip: why the estimator did not update (the monitor's `reason` code).

On every panel: the true anomalies shaded in the colour of their kind, the latched-abort
periods hatched grey, and each detection (the events of summary.json) as a bar drawn at
least ``MIN_BAR_PX`` pixels wide, so that a detection of one 10 ms sample stays visible on a
60 s axis; a triangle marks each detection's start above the F_t panel.
Used by `mlicut replay` and `mlicut simulate`. matplotlib only (Agg backend), no Drake.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mlicut.monitor.conditions import Reason
from mlicut.monitor.params import MonitorParams
from mlicut.monitor.scoring import Event, events_from_conditions

# Colours by anomaly code 1-3 (Condition/ANOMALY codes) and by kind name.
_COLORS = {1: "tab:red", 2: "tab:purple", 3: "tab:orange"}
_KINDS = {1: "bunching", 2: "tearing", 3: "sliding"}
_CODE_OF_KIND = {v: k for k, v in _KINDS.items()}
_REASON_COLORS = {
    Reason.UPDATED: "tab:green", Reason.NOT_MOVING: "0.75", Reason.NO_CONTACT: "0.45",
    Reason.LOW_OBSERVABILITY: "tab:olive", Reason.ANOMALY: "tab:red",
    Reason.NEGATIVE_ESTIMATE: "tab:pink", Reason.FAULT: "black",
    Reason.BEHIND_FRONT: "tab:cyan", Reason.SETTLING: "tab:purple", Reason.RUN_IN: "tab:brown",
    Reason.LIFTING: "tab:orange", Reason.RELEARNED: "gold",
}
MIN_BAR_PX = 5.0  # narrowest drawn detection bar (display pixels); a test asserts >= 3
BAND_K = 2.0  # the uncertainty band is F̂_t ± BAND_K·σ_r
DPI = 110


def _truth_intervals(t: np.ndarray, truth: Any) -> list[tuple[int, float, float]]:
    """(code, start, end) from per-sample anomaly codes (len(t) numbers) or Label-likes."""
    if truth is None:
        return []
    if isinstance(truth, np.ndarray) or (
            isinstance(truth, Sequence) and len(truth) == len(t) and len(truth) > 0
            and isinstance(truth[0], int | float | np.integer | np.floating)):
        codes = np.asarray(truth, dtype=float).astype(int)
        out = []
        for code in _KINDS:
            on = codes == code
            edges = np.diff(on.astype(np.int8), prepend=0, append=0)
            for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1,
                            strict=True):
                out.append((code, float(t[a]), float(t[b])))
        return out
    return [(_CODE_OF_KIND[lab.kind], float(lab.start), float(lab.end))
            for lab in truth]  # Label / Event: .kind, .start, .end


def _runs(on: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of the runs of True in a boolean array."""
    edges = np.diff(on.astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def running_std(x: np.ndarray, window: int) -> np.ndarray:
    """Standard deviation of the finite values of x over the last `window` samples
    (NaN until two finite values are in the window); same units as x."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    v = np.where(ok, x, 0.0)
    c = np.concatenate(([0.0], np.cumsum(ok)))
    s1 = np.concatenate(([0.0], np.cumsum(v)))
    s2 = np.concatenate(([0.0], np.cumsum(v * v)))
    hi = np.arange(1, len(x) + 1)
    lo = np.maximum(hi - int(window), 0)
    n = c[hi] - c[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (s1[hi] - s1[lo]) / n
        var = (s2[hi] - s2[lo]) / n - mean * mean
        return np.where(n >= 2, np.sqrt(np.maximum(var * n / (n - 1), 0.0)), np.nan)


def detection_bounds(params: MonitorParams, t: Sequence[float], f_t: Sequence[float],
                     f_n: Sequence[float], speed: Sequence[float],
                     in_contact: Sequence[bool] | None = None,
                     s: Sequence[float] | None = None, *,
                     monitor: Any = None) -> np.ndarray | None:
    """The robust detector's bound b(t) on |r| per sample (N, NaN where nothing was judged),
    from a replay of the monitor on its inputs; None for the paper's monitor (its thresholds
    are constants).

    Args:
        params: the monitor's parameters (the run's).
        t, f_t, f_n, speed: the monitor's inputs (s, N, N, m/s), as logged.
        in_contact, s: the optional contact flags and positions along the seam (m), as in
            :func:`mlicut.monitor.task_monitor.run_monitor`.
        monitor: a RobustTaskMonitor to step on (a streamed replay's chunks continue one);
            None: a fresh one.
    """
    if params.estimator != "robust":
        return None
    from mlicut.monitor.robust import RobustTaskMonitor

    mon = RobustTaskMonitor(params) if monitor is None else monitor
    n = len(t)
    contact = [None] * n if in_contact is None else [bool(x) for x in in_contact]
    pos = [None] * n if s is None else [float(x) for x in s]
    out = np.empty(n)
    for k, (a, b, c, d) in enumerate(zip(t, f_t, f_n, speed, strict=True)):
        mon.step(float(a), float(b), float(c), float(d), contact[k], pos[k])
        out[k] = mon.bound
    return out


def build_report_figure(*, t: Sequence[float], f_t: Sequence[float],
                        f_t_hat: Sequence[float], f_n: Sequence[float],
                        mu_hat: Sequence[float], fc_hat: Sequence[float],
                        slope: Sequence[float], condition: Sequence[int],
                        params: MonitorParams, abort: Sequence[float] | None = None,
                        reason: Sequence[int] | None = None,
                        events: Sequence[Event] | None = None,
                        truth: Iterable[Any] | np.ndarray | None = None, title: str = "",
                        bound: Sequence[float] | None = None):
    """The report as a matplotlib Figure (laid out, not saved); see :func:`plot_report`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    t = np.asarray(t, dtype=float)
    f_t = np.asarray(f_t, dtype=float)
    f_t_hat = np.asarray(f_t_hat, dtype=float)
    cond = np.asarray(condition, dtype=int)
    residual = f_t - f_t_hat
    if events is None:  # the same events as summary.json's "detections"
        events = events_from_conditions(t, cond)
    fig, axes = plt.subplots(
        7, 1, sharex=True, figsize=(10, 12), dpi=DPI, constrained_layout=True,
        gridspec_kw={"height_ratios": [3, 2, 2, 2, 2, 2, 0.45]})
    ax_ft, ax_r, ax_fn, ax_mu, ax_fc, ax_sl, ax_reason = axes
    t0, t1 = (float(t[0]), float(t[-1])) if t.size else (0.0, 1.0)
    ax_ft.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)

    ax_ft.plot(t, f_t, lw=0.8, color="0.3", label=r"$F_t$ measured", gid="f_t")
    ax_ft.plot(t, f_t_hat, lw=1.0, color="tab:blue", label=r"$\hat F_t$ predicted",
               gid="f_t_hat")
    ax_r.plot(t, residual, lw=0.8, color="0.3", label=r"$r = F_t - \hat F_t$", gid="residual")
    if bound is not None:
        b = np.asarray(bound, dtype=float)
        ax_ft.fill_between(t, f_t_hat - b, f_t_hat + b, color="tab:blue", alpha=0.18, lw=0,
                           gid="band",
                           label=r"$\hat F_t \pm b$ (the detector's bound; gaps: not judged)")
        ax_r.fill_between(t, -b, b, color="tab:blue", alpha=0.18, lw=0, gid="bound",
                          label=rf"$|r| \leq b = {params.sigma_k:g}\,\sigma + A(t)$: normal; "
                                r"above: bunching, below: sliding ($F_n>0$) / tearing ($F_n<0$)")
    else:
        sigma = running_std(residual, params.window)
        ax_ft.fill_between(t, f_t_hat - BAND_K * sigma, f_t_hat + BAND_K * sigma,
                           color="tab:blue", alpha=0.18, lw=0, gid="band",
                           label=rf"$\hat F_t \pm {BAND_K:g}\sigma_r$ ($\sigma_r$: running "
                                 rf"std of $r$ over {params.window} samples)")
        ax_r.axhline(params.obstruction_threshold, color=_COLORS[1], ls="--", lw=0.9,
                     label=rf"bunching: $r > {params.obstruction_threshold:g}$ N")
        ax_r.axhline(-params.sliding_threshold, color=_COLORS[3], ls="--", lw=0.9,
                     label=rf"sliding ($F_n > 0$): $r < -{params.sliding_threshold:g}$ N")
        ax_r.axhline(-params.tearing_threshold, color=_COLORS[2], ls=":", lw=1.2,
                     label=rf"tearing ($F_n < 0$): $r < -{params.tearing_threshold:g}$ N")
    ax_ft.set_ylabel(r"$F_t$ (N)")
    ax_r.set_ylabel(r"$r$ (N)")

    ax_fn.plot(t, f_n, lw=0.8, color="tab:green", gid="f_n")
    ax_fn.axhline(0.0, color="0.6", lw=0.5)
    ax_fn.set_ylabel(r"$F_n$ (N)")
    ax_mu.plot(t, mu_hat, lw=1.0, color="tab:brown", gid="mu_hat")
    ax_mu.set_ylabel(r"$\hat\mu_k$ (-)")
    ax_fc.plot(t, fc_hat, lw=1.0, color="tab:cyan", gid="fc_hat")
    ax_fc.set_ylabel(r"$\hat F_c$ (N)")
    ax_sl.plot(t, slope, lw=0.8, color="tab:gray", gid="slope")
    th = params.observability_threshold
    ax_sl.axhline(th, color="k", ls="--", lw=0.8,
                  label=rf"observability threshold $\pm{th:g}$ N/s")
    ax_sl.axhline(-th, color="k", ls="--", lw=0.8)
    ax_sl.set_ylabel(r"slope $a$ (N/s)")

    # The reason strip: one coloured span per run of equal reason codes.
    reason_handles = []
    if reason is not None:
        codes = np.asarray(reason, dtype=int)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
        for r in Reason:
            on = codes == int(r)
            if not on.any():
                continue
            colour = _REASON_COLORS.get(r, f"C{int(r) % 10}")  # a reason added later
            for a, b in _runs(on):
                ax_reason.axvspan(t[a] - dt / 2, t[b] + dt / 2, color=colour, lw=0)
            reason_handles.append(Patch(color=colour, label=r.label.replace("_", " ")))
    ax_reason.set_yticks([])
    ax_reason.set_ylabel("no update:", rotation=0, ha="right", va="center")
    ax_reason.set_xlabel(r"$t$ (s)")

    truth_kinds = set()
    for code, a, b in _truth_intervals(t, truth):
        truth_kinds.add(code)
        for ax in axes[:-1]:
            ax.axvspan(a, b, color=_COLORS[code], alpha=0.12, lw=0)
    abort_on = np.asarray(abort, dtype=float) > 0.5 if abort is not None else np.zeros(0, bool)
    for a, b in _runs(abort_on):
        for ax in axes[:-1]:
            ax.axvspan(t[a], t[b], facecolor="none", edgecolor="0.55", hatch="///", lw=0)
    handles, _ = ax_ft.get_legend_handles_labels()
    detected_kinds = sorted({_CODE_OF_KIND[e.kind] for e in events})
    for code in detected_kinds:
        handles.append(Patch(color=_COLORS[code], alpha=0.75,
                             label=f"detected {_KINDS[code]} (bar ≥ {MIN_BAR_PX:g} px)"))
    for code in sorted(truth_kinds):
        handles.append(Patch(color=_COLORS[code], alpha=0.12, label=f"true {_KINDS[code]}"))
    if abort_on.any():
        handles.append(Patch(facecolor="none", edgecolor="0.55", hatch="///",
                             label="abort latched"))
    fault = cond == 4
    if fault.any():
        handles.append(Patch(color="black", alpha=0.5, label="FAULT"))
    ax_ft.legend(handles=handles, loc="upper left", fontsize=7, ncol=3, framealpha=0.85)
    ax_r.legend(loc="upper left", fontsize=7, ncol=3, framealpha=0.85)
    ax_sl.legend(loc="upper left", fontsize=7, framealpha=0.85)
    if reason_handles:
        ax_reason.legend(handles=reason_handles, loc="upper center", fontsize=7,
                         ncol=len(reason_handles), bbox_to_anchor=(0.5, -0.9), frameon=False)
    if title:
        fig.suptitle(title)
    # Lay the figure out now, with its legends, so that pixel widths in data units are
    # final; the layout is then frozen so that savefig draws exactly this geometry.
    fig.canvas.draw()
    px_per_s = ax_ft.get_window_extent().width / (ax_ft.get_xlim()[1] - ax_ft.get_xlim()[0])
    min_w = MIN_BAR_PX / px_per_s
    fig.set_layout_engine("none")
    for k, e in enumerate(events):
        code = _CODE_OF_KIND[e.kind]
        mid, half = 0.5 * (e.start + e.end), 0.5 * max(e.end - e.start, min_w)
        for ax in axes[:-1]:
            ax.axvspan(mid - half, mid + half, color=_COLORS[code], alpha=0.75, lw=0,
                       gid=f"detection:{k}" if ax is ax_ft else None)
        ax_ft.plot([e.start], [1.0], marker="v", ms=8, color=_COLORS[code], clip_on=False,
                   transform=ax_ft.get_xaxis_transform(), ls="none")
    for a, b in _runs(fault):
        ax_ft.axvspan(t[a], max(t[b], t[a] + min_w), color="black", alpha=0.5, lw=0)

    return fig


def plot_report(path: str | Path, *, t: Sequence[float], f_t: Sequence[float],
                f_t_hat: Sequence[float], f_n: Sequence[float], mu_hat: Sequence[float],
                fc_hat: Sequence[float], slope: Sequence[float], condition: Sequence[int],
                params: MonitorParams, abort: Sequence[float] | None = None,
                reason: Sequence[int] | None = None, events: Sequence[Event] | None = None,
                truth: Iterable[Any] | np.ndarray | None = None, title: str = "",
                bound: Sequence[float] | None = None) -> Path:
    """Write the report PNG to ``path`` and return the path.

    Args:
        t: monitor sample times (s).
        f_t, f_t_hat: measured and predicted cutting force (N).
        f_n: measured normal force (N, + compression).
        mu_hat, fc_hat: estimates (-, N).
        slope: observability slope a (N/s), NaN where undefined.
        condition: per-sample condition codes (0 NORMAL, 1-3 anomalies, 4 FAULT).
        params: the monitor's parameters (thresholds, window).
        abort: optional per-sample latched-abort flag (1 while latched); hatched.
        reason: optional per-sample estimator reason codes (Reason); the bottom strip.
        events: the detections to draw; default ``events_from_conditions(t, condition)``,
            as in summary.json.
        truth: optional ground truth, either per-sample anomaly codes (len(t)) or objects
            with ``kind``, ``start``, ``end`` (mlicut.monitor.scoring.Label).
        title: figure title.
        bound: optional per-sample detection bound on |r| (N; :func:`detection_bounds`):
            drawn instead of the paper's fixed thresholds.
    """
    import matplotlib.pyplot as plt

    fig = build_report_figure(t=t, f_t=f_t, f_t_hat=f_t_hat, f_n=f_n, mu_hat=mu_hat,
                              fc_hat=fc_hat, slope=slope, condition=condition, params=params,
                              abort=abort, reason=reason, events=events, truth=truth,
                              title=title, bound=bound)
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
