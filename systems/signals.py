"""Layouts of the vector signals that cross the teleop link and join the systems.

One place for the indices, so that the operator, the channels, the gate, the controller and
the ground side agree. Units SI, vectors in the world frame W unless stated.
"""

from __future__ import annotations

# --- Command packet payload, ground -> robot (through the uplink channel) -----------------
CMD_P = slice(0, 3)  # p_WT_des: blade-tip position set point, W (m)
CMD_V = slice(3, 6)  # v_WT_des: blade-tip velocity feed-forward, W (m/s)
CMD_NORMAL_MODE = 6  # NORMAL_MODE_POSITION or NORMAL_MODE_FORCE
CMD_F_N = 7  # normal-force set point (N, + compression, - tension); used in force mode
CMD_RESUME = 8  # resume counter: the motion gate re-arms when it exceeds the value at abort
CMD_SIZE = 9

NORMAL_MODE_POSITION = 0.0  # the operator sets the depth along the surface normal
NORMAL_MODE_FORCE = 1.0  # the controller regulates the normal force to CMD_F_N

# --- Telemetry packet payload, robot -> ground (through the downlink channel) -------------
TLM_CONDITION = 0  # monitor condition code (monitor.Condition)
TLM_ABORT = 1  # 1.0 while the on-board abort is latched
TLM_F_T = 2  # measured cutting force (N, + opposing motion)
TLM_F_N = 3  # measured normal force (N, + compression)
TLM_P = slice(4, 7)  # measured blade-tip position, W (m)
TLM_TRUTH = 7  # scored kind visible in the video (monitor.Condition code), the operator's cue
TLM_SIZE = 8

# --- The per-sample log (log.csv) ---------------------------------------------------------
# The builder logs one vector: these groups, each an output port of the Diagram's systems,
# in this order (the Diagram packs them by name); mlicut.run_log writes and reads log.csv
# from the same layout.
TIP_COLUMNS = ("s", "y", "z", "s_dot", "y_dot", "z_dot")  # blade tip, seam frame (m, m/s)
TRUE_FORCE_COLUMNS = ("f_x_true", "f_y_true", "f_z_true")  # on the blade, frame T (N)
# The Task Monitor's per-sample output (TaskMonitorSystem's monitor_output) then its sample
# time, which becomes the row's `t`.
MONITOR_COLUMNS = ("condition", "abort", "f_t", "f_n", "f_t_hat", "residual", "mu_hat",
                   "fc_hat", "slope", "updated", "reason", "speed")
# sensor_fault: the injected sensor fault acting on the monitor's last sample (ForceSensor's
# fault_truth: 0 healthy, else systems/sensor_faults.py's FAULT_KINDS.index(kind) + 1); logs
# written before it have no such column, and readers treat it as optional.
EXTRA_COLUMNS = ("truth_kind", "truth_mechanism", "cut_progress", "gate_latched",
                 "operator_phase", "uplink_outage", "sensor_fault")
LOG_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("tip_state_S", TIP_COLUMNS),
    ("cutter_force_T", TRUE_FORCE_COLUMNS),
    ("monitor_output", MONITOR_COLUMNS + ("t_sample",)),
    ("anomaly_truth", EXTRA_COLUMNS[0:2]),
    ("cut_progress", EXTRA_COLUMNS[2:3]),
    ("gate_latched", EXTRA_COLUMNS[3:4]),
    ("operator_phase", EXTRA_COLUMNS[4:5]),
    ("uplink_outage", EXTRA_COLUMNS[5:6]),
    ("sensor_fault", EXTRA_COLUMNS[6:7]),
)
LOGGED = tuple(c for _, cols in LOG_GROUPS for c in cols)  # the logged vector's entries
LOGGED_T_SAMPLE = LOGGED.index("t_sample")
# log.csv: `t` is the time of the monitor sample a row holds (what the monitor's step was
# given); `t_log` is when the row was logged (the plant-side columns' time): the logger
# publishes before the monitor's next update, so t_log - t is one monitor period less its
# offset.
COLUMNS = ("t",) + tuple(c for c in LOGGED if c != "t_sample") + ("t_log",)
INTEGER_COLUMNS = frozenset({"condition", "abort", "updated", "reason", "truth_kind",
                             "truth_mechanism", "gate_latched", "operator_phase",
                             "uplink_outage", "sensor_fault"})
