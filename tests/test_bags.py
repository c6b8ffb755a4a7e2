"""ROS bags: `mlicut replay BAG` against CSV replay, `simulate --bag` against the on-board
monitor, and malformed bags. Bags are written with rosbags' own writers (not mlicut's)."""

from __future__ import annotations

import csv
import json
import shutil
import sys
from pathlib import Path

import mlicut.cli as cli
import numpy as np
import pytest
from mlicut.monitor import read_trace

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from tests.test_models import dh_fk  # noqa: E402
from tests.test_replay_cli import TRACE, read_csv, run_error  # noqa: E402

WRENCH, TWIST, POSE, JOINTS = ("geometry_msgs/msg/WrenchStamped",
                               "geometry_msgs/msg/TwistStamped",
                               "geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/JointState")
EPOCH = 1_700_000_000 * 10**9  # ns: a wall-clock bag


def known_trace(n: int = 3000):
    """The sample trace's first n samples with what real logs have: a repeated stamp, an
    irregular stamp, a NaN force and a run of repeated sensor values."""
    tr = read_trace(TRACE)
    t, f_t, f_n, sp = (a[:n].copy() for a in (tr.t, tr.f_t, tr.f_n, tr.speed))
    a, b, c, d = (n * k // 6 for k in (2, 3, 4, 5))
    t[a], sp[a] = t[a - 1], sp[a - 1]  # repeated stamp: FAULT in both replays
    t[c] += 0.003  # irregular (still increasing)
    f_t[b] = np.nan
    f_t[d:d + 20], f_n[d:d + 20] = f_t[d - 1], f_n[d - 1]  # the sensor repeats itself
    return t, f_t, f_n, sp


def header(T, ns: int, frame: str, ros1: bool):
    extra = {"seq": 0} if ros1 else {}
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id=frame, **extra)


def vec(T, x, y, z):
    return T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


class BagOut:
    """A bag written with rosbags' writers: kind ros1 (.bag), sqlite3 or mcap (ROS 2 dirs)."""

    def __init__(self, path: Path, kind: str, extra_types: dict | None = None) -> None:
        self.ros1 = kind == "ros1"
        self.store = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        if extra_types:
            self.store.register(extra_types)
        self.T = self.store.types
        if self.ros1:
            self.writer = Writer1(path)
        else:
            plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
            self.writer = Writer2(path, version=8, storage_plugin=plugin)
        self.conns: dict[str, object] = {}

    def __enter__(self):
        self.writer.open()
        return self

    def __exit__(self, *exc):
        self.writer.close()

    def write(self, topic: str, msgtype: str, ns: int, msg) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        ser = self.store.serialize_ros1 if self.ros1 else self.store.serialize_cdr
        self.writer.write(self.conns[topic], ns, ser(msg, msgtype))

    def wrench(self, topic, ns, force, *, stamp=None):
        T = self.T
        msg = T[WRENCH](header=header(T, ns if stamp is None else stamp, "ft", self.ros1),
                        wrench=T["geometry_msgs/msg/Wrench"](force=vec(T, *force),
                                                              torque=vec(T, 0, 0, 0)))
        self.write(topic, WRENCH, ns, msg)

    def twist(self, topic, ns, linear, *, stamp=None):
        T = self.T
        msg = T[TWIST](header=header(T, ns if stamp is None else stamp, "tool", self.ros1),
                       twist=T["geometry_msgs/msg/Twist"](linear=vec(T, *linear),
                                                           angular=vec(T, 0, 0, 0)))
        self.write(topic, TWIST, ns, msg)

    def pose(self, topic, ns, p):
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        self.write(topic, POSE, ns, T[POSE](header=header(T, ns, "base", self.ros1),
                                            pose=pose))

    def joints(self, topic, ns, names, q):
        T = self.T
        self.write(topic, JOINTS, ns, T[JOINTS](
            header=header(T, ns, "", self.ros1), name=list(names),
            position=np.asarray(q, float), velocity=np.zeros(0), effort=np.zeros(0)))


def bag_path(tmp_path: Path, kind: str, name: str = "run") -> Path:
    return tmp_path / (f"{name}.bag" if kind == "ros1" else name)


def write_trace_bag(path, kind, t, f_t, f_n, sp, *, origin=0, zero_stamps=False):
    """Wrench (F_t = -x, F_n = +z) and twist (x = speed) at the trace's times."""
    with BagOut(path, kind) as b:
        for tk, a, c, v in zip(t.tolist(), f_t.tolist(), f_n.tolist(), sp.tolist(),
                               strict=True):
            ns = origin + round(tk * 1e9)
            stamp = 0 if zero_stamps else None
            b.wrench("/ft_sensor/wrench", ns, (-a, 0.25, c), stamp=stamp)
            b.twist("/tool/twist", ns, (v, -0.001, 0.002), stamp=stamp)


def replay(args):
    assert cli.main(["replay", *map(str, args)]) == 0


def csv_replay(tmp_path, t, f_t, f_n, sp) -> Path:
    trace = tmp_path / "trace.csv"
    with trace.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "f_t", "f_n", "speed"])
        w.writerows(zip(*(map(repr, a.tolist()) for a in (t, f_t, f_n, sp)), strict=True))
    replay([trace, "--out", tmp_path / "csv", "--no-plot"])
    return tmp_path / "csv"


@pytest.mark.parametrize("kind, origin, zero_stamps", [
    ("ros1", 0, False), ("sqlite3", 0, False), ("mcap", EPOCH, False), ("mcap", 0, True),
])
def test_bag_replay_is_csv_replay_bit_for_bit(tmp_path, kind, origin, zero_stamps, capsys):
    t, f_t, f_n, sp = known_trace()
    ref = csv_replay(tmp_path, t, f_t, f_n, sp)
    bag = bag_path(tmp_path, kind)
    write_trace_bag(bag, kind, t, f_t, f_n, sp, origin=origin, zero_stamps=zero_stamps)
    if kind == "mcap":  # the bare .mcap file reads too, as Foxglove opens it
        bag = bag / "run.mcap"
    capsys.readouterr()
    replay([bag, "--out", tmp_path / "bag", "--no-plot"])
    text = capsys.readouterr().out
    assert "forces from /ft_sensor/wrench, speed from /tool/twist" in text
    assert (tmp_path / "bag" / "monitor.csv").read_bytes() == (ref / "monitor.csv").read_bytes()
    assert read_csv(ref / "monitor.csv")[1000]["condition"] == "FAULT"  # the trace's faults
    a = json.loads((tmp_path / "bag" / "events.json").read_text())
    b = json.loads((ref / "events.json").read_text())
    info = a.pop("bag")
    assert a == b and b["fault_samples"] == 2 and b["events"]
    assert info["time_origin_ns"] == origin and info["speed_axis"] == "+x"
    assert info["bag_time_topics"] == (["/ft_sensor/wrench", "/tool/twist"] if zero_stamps
                                       else [])
    # trace.csv holds the derived inputs: replaying it as a CSV gives the same again.
    replay([tmp_path / "bag" / "trace.csv", "--out", tmp_path / "again", "--no-plot"])
    assert ((tmp_path / "again" / "monitor.csv").read_bytes()
            == (ref / "monitor.csv").read_bytes())


def test_list_prints_topics_types_and_rates(tmp_path, capsys):
    t, f_t, f_n, sp = known_trace(500)
    bag = bag_path(tmp_path, "ros1")
    write_trace_bag(bag, "ros1", t, f_t, f_n, sp)
    capsys.readouterr()
    assert cli.main(["replay", str(bag), "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{bag}: 2 topics"
    wrench = next(x for x in lines if x.strip().startswith("/ft_sensor/wrench"))
    assert WRENCH in wrench and " 500 " in wrench and "default wrench" in wrench
    rate = float(wrench.split()[3])
    assert rate == pytest.approx(499 / (t[-1] - t[0]), rel=1e-6)


def test_faster_sensor_is_decimated_to_the_monitor_rate(tmp_path):
    bag = bag_path(tmp_path, "mcap")
    with BagOut(bag, "mcap") as b:
        for k in range(2000):  # 1 kHz wrench, 2 s; the 100 Hz twist
            ns = k * 10**6
            b.wrench("/w", ns, (-1.0 - k, 0.0, 2.0))
            if k % 10 == 0:
                b.twist("/v", ns, (0.004, 0.0, 0.0))
    replay([bag, "--out", tmp_path / "o", "--no-plot"])
    got = read_trace(tmp_path / "o" / "trace.csv")
    np.testing.assert_array_equal(got.t, np.arange(0, 1991, 10) / 1000)  # the twist's span
    np.testing.assert_array_equal(got.f_t, 1.0 + np.arange(0, 1991, 10))
    assert json.loads((tmp_path / "o" / "events.json").read_text())["bag"]["decimated"]


def test_speed_from_poses_along_the_tool_path(tmp_path):
    # A straight cut at 4 mm/s along u in the base frame, with a pause: the speed is the
    # rate of travel along u, whatever the frame.
    u = np.array([0.6, 0.0, -0.8])
    t = np.arange(0, 400) * 0.01
    s = 0.004 * np.minimum(t, 2.0) + 0.004 * np.maximum(t - 3.0, 0.0)
    bag = bag_path(tmp_path, "sqlite3")
    with BagOut(bag, "sqlite3") as b:
        for tk, sk in zip(t.tolist(), s.tolist(), strict=True):
            ns = round(tk * 1e9)
            b.wrench("/w", ns, (-2.0, 0.0, 3.0))
            b.pose("/p", ns, (0.5 + sk * u[0], 0.1, 0.3 + sk * u[2]))
    replay([bag, "--out", tmp_path / "o", "--no-plot"])
    got = read_trace(tmp_path / "o" / "trace.csv")
    expect = np.gradient(s, t)  # the oracle: the same differences on the path coordinate
    np.testing.assert_allclose(got.speed, expect, atol=1e-12)
    info = json.loads((tmp_path / "o" / "events.json").read_text())["bag"]
    np.testing.assert_allclose([float(x) for x in info["speed_axis"].split(",")], u, atol=1e-6)
    replay([bag, "--out", tmp_path / "n", "--no-plot", "--speed-axis", "norm"])
    np.testing.assert_allclose(read_trace(tmp_path / "n" / "trace.csv").speed,
                               np.abs(expect), atol=1e-12)


def test_speed_from_wam_joint_states_matches_dh_kinematics(tmp_path):
    # The oracle: the WAM's published DH table (tests/test_models.py) and the blade tip
    # 0.16 m down the flange's z axis, differentiated like a PoseStamped topic.
    q0 = np.array([0.1, 0.6, -0.2, 1.6, 0.1, 0.7, 0.2])
    dq = np.array([0.02, -0.01, 0.03, 0.015, 0.0, -0.02, 0.01])  # rad/s
    t = np.arange(0, 200) * 0.01
    names = ["wam_j7", "wam_j1", "wam_j2", "wam_j3", "wam_j4", "wam_j5", "wam_j6", "gripper"]
    bag = bag_path(tmp_path, "mcap")
    with BagOut(bag, "mcap") as b:
        for tk in t.tolist():
            ns = round(tk * 1e9)
            q = q0 + dq * tk
            b.wrench("/w", ns, (-2.0, 0.0, 3.0))
            b.joints("/joint_states", ns, names, [q[6], *q[:6], 0.5])
            b.pose("/dh_tip", ns, dh_fk(q)[7] @ np.array([0.0, 0.0, 0.16, 1.0]))
    out = {}
    for topic in ("/joint_states", "/dh_tip"):
        replay([bag, "--out", tmp_path / topic[1:], "--no-plot", "--speed-topic", topic,
                "--speed-axis", "norm"])
        out[topic] = read_trace(tmp_path / topic[1:] / "trace.csv").speed
    assert out["/dh_tip"].min() > 1e-3  # the tip moves
    np.testing.assert_allclose(out["/joint_states"], out["/dh_tip"], rtol=1e-8)


# --- simulate --bag -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    from mlicut.simulate import run_cut

    from tests.test_teleop_cut import short_scenario

    out = tmp_path_factory.mktemp("sim")
    # 10 s of the short scenario: approach, cutting from ~4 s, the bunching from ~7 s.
    result = run_cut(short_scenario().with_duration(10.0), out / "run", record=False,
                     bag=out / "run.mcap")
    return result, out / "run.mcap"


@pytest.mark.slow
def test_simulate_bag_topics(simulated):
    from mlicut.bags import SIM_TOPICS, open_bag

    result, bag = simulated
    with open_bag(bag) as reader:
        topics = {name: (info.msgtype, info.msgcount) for name, info in reader.topics.items()}
        assert {k: v[0] for k, v in topics.items()} == {k: v[0] for k, v in SIM_TOPICS.items()}
        n = len(result.log["t"])
        assert all(count == n for _, count in topics.values())
        conn = next(c for c in reader.connections if c.topic == "/mlicut/monitor")
        assert "float64 residual" in conn.msgdef.data  # the definition travels with it
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                reader.messages(connections=[conn])]
        js = next(reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/wam/joint_states"]))
    assert js.name == [f"wam_j{i}" for i in range(1, 8)] and len(js.position) == 7
    np.testing.assert_array_equal([m.condition for m in msgs], result.log["condition"])
    np.testing.assert_array_equal([m.residual for m in msgs], result.log["residual"])
    assert {m.condition_name for m in msgs} >= {"NORMAL", "BUNCHING"}


@pytest.mark.slow
def test_replaying_the_simulate_bag_reproduces_the_onboard_monitor(simulated, tmp_path):
    """With the default flags. ROS stamps are whole nanoseconds and about one Drake sample
    time in five (0.001 + k·0.01 in binary) is not the nearest double of one: replay's t
    is within 0.5 ns of the monitor's, so the observability slope (a fit over t) agrees to
    ~1e-12 and everything the slope only gates agrees bit for bit."""
    result, bag = simulated
    log = result.log
    replay([bag, "--out", tmp_path / "o", "--no-plot"])
    got = read_trace(tmp_path / "o" / "trace.csv")
    assert np.max(np.abs(got.t - log["t"])) <= 0.5e-9
    for name in ("f_t", "f_n", "speed"):  # the monitor's inputs, bit for bit
        np.testing.assert_array_equal(getattr(got, name), log[name], err_msg=name)
    rows = read_csv(tmp_path / "o" / "monitor.csv")
    cond = {"NORMAL": 0, "BUNCHING": 1, "TEARING": 2, "SLIDING": 3, "FAULT": 4}
    from mlicut.monitor import Reason

    reason = {r.label: int(r) for r in Reason}
    np.testing.assert_array_equal([cond[r["condition"]] for r in rows], log["condition"])
    np.testing.assert_array_equal([reason[r["reason"]] for r in rows], log["reason"])
    np.testing.assert_array_equal([int(r["updated"]) for r in rows], log["updated"])
    assert log["updated"].sum() > 20 and log["condition"].max() >= 1  # cutting and a bunching
    # The robust detector integrates its inputs over dt, which the whole-nanosecond stamps
    # change in the last bits: its estimates agree to 1e-12 relative, its decisions exactly.
    for name in ("mu_hat", "fc_hat", "f_t_hat", "residual"):
        np.testing.assert_allclose([float(r[name]) for r in rows], log[name], rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    slope = np.array([float(r["slope"]) for r in rows])
    np.testing.assert_allclose(slope, log["slope"], rtol=1e-9, atol=1e-12, equal_nan=True)


# --- malformed bags and missing pieces ----------------------------------------------------


@pytest.fixture
def good_bag(tmp_path):
    t, f_t, f_n, sp = known_trace(300)
    bag = bag_path(tmp_path, "mcap", "good")
    write_trace_bag(bag, "mcap", t, f_t, f_n, sp)
    return bag


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_truncated_bag(tmp_path, capsys, kind):
    t, f_t, f_n, sp = known_trace(300)
    bag = bag_path(tmp_path, kind)
    write_trace_bag(bag, kind, t, f_t, f_n, sp)
    file = bag if kind == "ros1" else bag / "run.mcap"
    data = file.read_bytes()
    file.write_bytes(data[: len(data) // 2])
    target = file if kind == "ros1" else bag
    err = run_error(["replay", str(target), "--out", str(tmp_path / "o")], capsys)
    assert "not a readable ROS bag" in err


def test_unknown_message_type(tmp_path, capsys):
    types = get_types_from_msg("float64 fx\nfloat64 fz\n", "acme_msgs/msg/Force")
    bag = bag_path(tmp_path, "mcap")
    with BagOut(bag, "mcap", extra_types=types) as b:
        b.write("/acme/force", "acme_msgs/msg/Force", 10**9,
                b.T["acme_msgs/msg/Force"](fx=1.0, fz=2.0))
        b.twist("/v", 10**9, (0.004, 0.0, 0.0))
    err = run_error(["replay", str(bag), "--out", str(tmp_path / "o"), "--wrench-topic",
                     "/acme/force"], capsys)
    assert "acme_msgs/msg/Force" in err and "'--wrench-topic'" in err and WRENCH in err
    err = run_error(["replay", str(bag), "--out", str(tmp_path / "o")], capsys)
    assert f"no {WRENCH} topic" in err


def test_missing_topic(good_bag, tmp_path, capsys):
    err = run_error(["replay", str(good_bag), "--out", str(tmp_path / "o"), "--speed-topic",
                     "/nope"], capsys)
    assert "'/nope'" in err and "/tool/twist" in err and str(good_bag) in err


def test_no_overlap_in_time(tmp_path, capsys):
    bag = bag_path(tmp_path, "ros1")
    with BagOut(bag, "ros1") as b:
        for k in range(100):
            b.wrench("/w", k * 10**7, (-1.0, 0.0, 2.0))
            b.twist("/v", 100 * 10**9 + k * 10**7, (0.004, 0.0, 0.0))
    err = run_error(["replay", str(bag), "--out", str(tmp_path / "o")], capsys)
    assert "no overlap in time" in err and "/w" in err and "/v" in err


def test_missing_bag_bad_axis_and_flags(good_bag, tmp_path, capsys):
    err = run_error(["replay", str(tmp_path / "absent.mcap"), "--out", str(tmp_path / "o")],
                    capsys)
    assert "absent.mcap" in err
    err = run_error(["replay", str(good_bag), "--out", str(tmp_path / "o"), "--cut-axis",
                     "sideways"], capsys)
    assert "'--cut-axis'" in err
    err = run_error(["replay", str(good_bag)], capsys)
    assert "'--out'" in err
    err = run_error(["replay", str(TRACE), "--list"], capsys)
    assert "needs a ROS bag" in err


def test_without_rosbags_one_line(good_bag, tmp_path, capsys, monkeypatch):
    for name in [m for m in sys.modules if m == "rosbags" or m.startswith("rosbags.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rosbags", None)  # import rosbags -> ImportError
    err = run_error(["replay", str(good_bag), "--out", str(tmp_path / "o")], capsys)
    assert "pip install 'mlicut[ros]'" in err
    err = run_error(["simulate", "--duration", "1", "--bag", str(tmp_path / "x.mcap"),
                     "--out", str(tmp_path / "s")], capsys)
    assert "pip install 'mlicut[ros]'" in err and not (tmp_path / "s").exists()


def test_simulate_bag_path_checked_before_simulating(tmp_path, capsys):
    err = run_error(["simulate", "--duration", "1", "--bag", str(tmp_path / "x.bag"),
                     "--out", str(tmp_path / "s")], capsys)
    assert "'--bag'" in err and ".mcap" in err and not (tmp_path / "s").exists()
    shutil.rmtree(tmp_path / "s", ignore_errors=True)


@pytest.mark.slow
def test_campaign_trial_writes_its_bag_on_request(tmp_path):
    from dataclasses import replace

    from mlicut.bags import open_bag
    from mlicut.campaign import design_trials, run_trial

    spec = design_trials(1, seed=0, max_duration=9.0, max_anomalies=1)[0]
    spec = replace(spec, scenario=spec.scenario.with_duration(3.0))
    task = {"index": 0, "seed": spec.seed, "spec": spec, "out_dir": str(tmp_path / "trial"),
            "compare": False, "replay_kalman": False, "bag": True}
    rec = run_trial(task)
    assert rec.status == "ok"
    with open_bag(tmp_path / "trial" / "monitor_on.mcap") as reader:
        assert reader.topics["/mlicut/monitor"].msgcount == 300  # 3 s at 100 Hz
    task.update(out_dir=str(tmp_path / "plain"), bag=False)
    run_trial(task)
    assert not (tmp_path / "plain" / "monitor_on.mcap").exists()
