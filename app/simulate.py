"""Run one simulated teleoperated cut and write its run folder.

A run folder holds `log.csv` (written while simulating), `summary.json`, `report.png`,
`replay.html` (a self-contained Meshcat recording) and `diagram.dot`/`diagram.svg`.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mlicut.diagrams.scenario import Scenario
from mlicut.run_log import (
    COLUMNS,
    LogWriter,
    json_safe,
    read_log,
    rows_from_logger,
    summarize,
)

ProgressFn = Callable[[float, float, float], None]  # (simulated s, total s, wall s)


@dataclass
class RunResult:
    """What one run produced: the folder, the summary and the log columns."""

    out_dir: Path
    summary: dict[str, Any]
    log: dict[str, np.ndarray]


def print_progress(prefix: str = "") -> ProgressFn:
    """A progress callback printing one line about every 2 s of wall time, to stderr."""
    last = [-1e9]

    def report(sim_t: float, total: float, wall: float) -> None:
        if wall - last[0] >= 2.0 or sim_t >= total:
            last[0] = wall
            rtf = sim_t / wall if wall > 0 else float("nan")
            print(f"{prefix}simulated {sim_t:6.1f} / {total:.1f} s  "
                  f"({rtf:4.1f}x real time)", file=sys.stderr, flush=True)

    return report


def write_graphviz(diagram, out_dir: Path) -> Path:
    """Save the diagram's wiring: SVG when Graphviz's `dot` is installed, else DOT."""
    dot_path = out_dir / "diagram.dot"
    dot_path.write_text(diagram.GetGraphvizString(max_depth=1))
    dot = shutil.which("dot")
    if dot is None:
        return dot_path
    svg_path = out_dir / "diagram.svg"
    try:
        subprocess.run([dot, "-Tsvg", str(dot_path), "-o", str(svg_path)], check=True,
                       capture_output=True, timeout=60)
    except (subprocess.SubprocessError, OSError):
        return dot_path
    return svg_path


def make_meshcat(*, live: bool = False):
    """A fresh headless Meshcat listening on localhost only (a published animation survives
    DeleteRecording, so every run gets its own). Live runs take the first free port from
    7000 so the URL is predictable; others an ephemeral one."""
    import logging

    from pydrake.geometry import Meshcat, MeshcatParams

    if not live:  # nobody will connect: the URL line is noise
        logging.getLogger("drake").setLevel(logging.WARNING)
    params = MeshcatParams(host="localhost", port=None if live else 0,
                           show_stats_plot=False)
    return Meshcat(params)


def run_cut(scenario: Scenario, out_dir: Path, *, monitor_enabled: bool = True,
            live: bool = False, meshcat=None, record: bool = True,
            progress: ProgressFn | None = None, chunk: float = 1.0,
            bag: Path | None = None) -> RunResult:
    """Simulate `scenario` and write the run folder `out_dir` (created if needed).

    `meshcat`: a Meshcat to draw into (a fresh headless one is made when `record` or
    `live` and none is given). `live` paces the simulation at real time and adds the
    tuning sliders. `log.csv` is flushed every `chunk` simulated seconds, so a run that
    fails keeps the rows it had simulated. `bag`: also write the run as a ROS 2 MCAP file
    there (mlicut.bags.SIM_TOPICS; needs the `ros` extra).
    """
    from mlicut.diagrams.teleop_cut import make_teleop_cut
    from pydrake.systems.analysis import Simulator

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if meshcat is None and (record or live):
        meshcat = make_meshcat(live=live)
    cut = make_teleop_cut(scenario=scenario, monitor_enabled=monitor_enabled,
                          meshcat=meshcat, live=live)
    write_graphviz(cut.diagram, out_dir)
    simulator = Simulator(cut.diagram)
    cut.initialize(simulator.get_mutable_context())
    simulator.set_target_realtime_rate(1.0 if live else 0.0)
    if live and meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr, flush=True)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=live)
    recorder = None
    if bag is not None:
        from mlicut.bags import BagRecorder

        recorder = BagRecorder(cut, simulator)
    writer = LogWriter(out_dir / "log.csv")
    log_sink = cut.log_sink
    root = simulator.get_context()
    total = scenario.duration
    wall0 = time.perf_counter()
    simulator.Initialize()
    try:
        t = 0.0
        while t < total - 1e-9:
            t = min(t + chunk, total)
            simulator.AdvanceTo(t)
            log = log_sink.FindMutableLog(root)
            block = rows_from_logger(log.sample_times(), log.data())
            log.Clear()
            writer.append(block)
            if progress is not None:
                progress(t, total, time.perf_counter() - wall0)
    finally:
        writer.close()
    wall = time.perf_counter() - wall0
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        (out_dir / "replay.html").write_text(meshcat.StaticHtml())
    data = read_log(out_dir / "log.csv")
    assert tuple(data) == COLUMNS, "logger layout and COLUMNS disagree"
    if recorder is not None:
        recorder.write(bag, data)
    summary = summarize(data, horizon=cut.horizon, resume_lag=scenario.link.latency)
    summary.update({
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "seed": scenario.seed,
        "monitor_enabled": monitor_enabled,
        "simulated_time_s": round(total, 6),
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(total / wall, 3) if wall > 0 else None,
        "link_latency_s": scenario.link.latency,
        "reaction_time_s": scenario.operator.reaction_time,
    })
    summary.update(cut_lengths(summary, scenario))
    write_summary(out_dir / "summary.json", summary)
    write_report(out_dir / "report.png", data, summary, cut.monitor_params,
                 title=f"{scenario.name} (seed {scenario.seed})"
                       + ("" if monitor_enabled else ", monitor off (shadow monitor shown)"))
    return RunResult(out_dir=out_dir, summary=summary, log=data)


def report_args(data: dict[str, np.ndarray], summary: dict[str, Any],
                params) -> dict[str, Any]:
    """Keyword arguments of `mlicut.report.plot_report` for a run: its log columns, its
    monitor parameters and the detections of its summary."""
    from mlicut.monitor.scoring import Event
    from mlicut.report import detection_bounds

    # The on-board monitor's inputs are the log's t, f_t, f_n and speed (a replay of them
    # reproduces it exactly), so its bound is recomputed from them.
    bound = detection_bounds(params, data["t"], data["f_t"], data["f_n"], data["speed"])
    return dict(t=data["t"], f_t=data["f_t"], f_t_hat=data["f_t_hat"], f_n=data["f_n"],
                mu_hat=data["mu_hat"], fc_hat=data["fc_hat"], slope=data["slope"],
                condition=data["condition"].astype(int), params=params, abort=data["abort"],
                reason=data["reason"].astype(int),
                events=[Event(d["kind"], d["start"], d["end"]) for d in summary["detections"]],
                truth=data["truth_kind"].astype(int), bound=bound)


def write_report(path: Path, data: dict[str, np.ndarray], summary: dict[str, Any],
                 params, *, title: str) -> Path:
    """report.png of a run (see :func:`report_args`)."""
    from mlicut.report import plot_report

    return plot_report(path, **report_args(data, summary, params), title=title)


JSON_DIGITS = 6  # decimals kept in summary.json: µs, µm, µN; no float noise


def rounded(x: Any, digits: int = JSON_DIGITS) -> Any:
    """Floats rounded to `digits` decimals, recursively (42.339999999999996 -> 42.34)."""
    if isinstance(x, float):
        return round(x, digits)
    if isinstance(x, dict):
        return {k: rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [rounded(v, digits) for v in x]
    return x


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """summary.json: strict JSON (NaN -> null), floats rounded (see :func:`rounded`)."""
    path.write_text(json.dumps(rounded(json_safe(summary)), indent=2) + "\n")


def cut_lengths(summary: dict[str, Any], scenario: Scenario) -> dict[str, float]:
    """The length cut and the length planned (m): `cut_progress_m` is the cut front's
    position along the seam, which starts at `cut.start`, not at 0."""
    front = float(summary["cut_progress_m"])
    cut = max(front - scenario.cut.start, 0.0) if front > 0 else 0.0
    return {"cut_length_m": round(cut, 6),
            "planned_length_m": float(scenario.cut.length) if scenario.cut.length > 0
            else None}
