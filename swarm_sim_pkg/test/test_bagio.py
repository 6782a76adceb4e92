"""bagio: write-then-read round trips with the CDR bytes rclpy produces, and the bag's metadata."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from ruamel.yaml import YAML

rclpy = pytest.importorskip("rclpy")

from ament_index_python.packages import get_package_share_directory  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, Header, UInt32  # noqa: E402

from swarm_msgs.msg import (  # noqa: E402
    AgentEstimate,
    FormationGoal,
    RadioConfig,
    RadioPacket,
    RadioStats,
    SimCommand,
    SwarmState,
    TargetMeasurements,
)
from swarm_sim_pkg import bagio, rundata  # noqa: E402


@pytest.fixture(scope="module")
def store():
    return bagio.make_typestore()


def filled():
    """One filled message of every type the stack publishes (every swarm_msgs type, Twist, Odometry,
    PoseWithCovarianceStamped, Clock, Header, UInt32, Float64; the targets and a robot's target
    readings too): {topic: (type, msg)}."""
    st = SwarmState()
    st.header.stamp.sec, st.header.stamp.nanosec, st.header.frame_id = 12, 345, "world"
    st.ids, st.active = [0, 1, 7], [True, False, True]
    st.x, st.y, st.theta = [0.1, -0.2, 1.5], [0.3, 0.4, -1.0], [0.0, 3.1, -3.1]
    goal = FormationGoal()
    goal.f_star = [0.1, 0.3, 0.13, 0.06, 0.12]
    goal.gamma_diag = [8.0, 8.0, 1e4, 1e4, 1e4]
    goal.lambda_diag = []
    goal.goal_id = 2
    pkt = RadioPacket()
    pkt.sender, pkt.seq, pkt.x, pkt.y, pkt.degree = 3, 99, 0.25, -0.5, 6
    pkt.layout_names, pkt.layout_sizes, pkt.data = ["v", "w"], [5, 5], [float(i) / 7 for i in range(10)]
    est = AgentEstimate()
    est.header.frame_id = "epuck_4/base"
    est.id, est.f_hat, est.neighbor_count, est.rejected_packets = 4, [1.0, 2.0, 3.0, 4.0, 5.0], 7, 2
    est.x, est.y, est.theta, est.ref_x, est.ref_y = 0.1, 0.2, 0.3, 0.135, 0.21
    est.layout_names, est.layout_sizes, est.data = ["lambda2", "target"], [1, 2], [0.83, -1.0, 2.5]
    stats = RadioStats()
    stats.sent, stats.delivered, stats.dropped_loss = 2**40 + 10, 7, 2
    stats.dropped_range, stats.dropped_invalid = 1, 0
    cmd = SimCommand()
    cmd.action, cmd.robot_id, cmd.x, cmd.y, cmd.theta = "add", 9, 0.5, -0.25, math.pi / 3
    cfg = RadioConfig()
    cfg.range_m, cfg.loss_prob, cfg.latency_s, cfg.jitter_s = 0.8, 0.1, 0.02, 0.005
    tw = Twist()
    tw.linear.x, tw.angular.z = 0.05, -0.7
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "epuck_1/odom", "epuck_1/base_link"
    odom.pose.pose.position.x, odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = 0.3, 0.6, 0.8
    odom.pose.covariance = [float(i) for i in range(36)]
    odom.twist.twist.linear.x = 0.01
    odom.twist.covariance = [float(-i) for i in range(36)]
    n = UInt32()
    n.data = 4_000_000_000
    cam = PoseWithCovarianceStamped()
    cam.header.stamp.sec, cam.header.frame_id = 41, "world"
    cam.pose.pose.position.x, cam.pose.pose.position.y, cam.pose.pose.orientation.w = -0.4, 0.25, 1.0
    cam.pose.covariance = [0.0004 * (i % 7 == 0) for i in range(36)]
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 123, 450_000_000
    tick = Header()  # the agents' lock-step report
    tick.stamp.sec, tick.stamp.nanosec, tick.frame_id = 123, 400_000_000, "epuck_1"
    rtf = Float64()
    rtf.data = 7.93
    tg = SwarmState()
    tg.header.stamp.sec, tg.header.frame_id = 12, "world"
    tg.ids, tg.active, tg.x, tg.y, tg.theta = [0, 4], [True, True], [1.0, -0.5], [1.25, 0.0], [0.0, 0.0]
    meas = TargetMeasurements()
    meas.header.stamp.sec, meas.header.frame_id = 12, "epuck_2/base_link"
    meas.robot_id, meas.kind = 2, "range_bearing"
    meas.target_ids, meas.ranges, meas.bearings = [0, 4], [0.5, 1.25], [0.3, -2.9]
    return {
        "/sim/ground_truth": ("swarm_msgs/msg/SwarmState", st),
        "/swarm/goal": ("swarm_msgs/msg/FormationGoal", goal),
        "/epuck_3/radio/tx": ("swarm_msgs/msg/RadioPacket", pkt),
        "/epuck_4/estimate": ("swarm_msgs/msg/AgentEstimate", est),
        "/radio/stats": ("swarm_msgs/msg/RadioStats", stats),
        "/sim/command": ("swarm_msgs/msg/SimCommand", cmd),
        "/radio/config": ("swarm_msgs/msg/RadioConfig", cfg),
        "/epuck_1/cmd_vel": ("geometry_msgs/msg/Twist", tw),
        "/epuck_1/odom": ("nav_msgs/msg/Odometry", odom),
        "/sim/contacts": ("std_msgs/msg/UInt32", n),
        "/epuck_1/camera_pose": ("geometry_msgs/msg/PoseWithCovarianceStamped", cam),
        "/clock": ("rosgraph_msgs/msg/Clock", clock),
        "/epuck_1/tick": ("std_msgs/msg/Header", tick),
        "/sim/rtf": ("std_msgs/msg/Float64", rtf),
        "/sim/targets": ("swarm_msgs/msg/SwarmState", tg),
        "/epuck_2/target_measurements": ("swarm_msgs/msg/TargetMeasurements", meas),
    }


def assert_same(rcl, rb, path="msg"):
    """Every field of the rclpy message equals the rosbags message's (recursively)."""
    fields = getattr(rcl, "get_fields_and_field_types", None)
    if fields is None:
        if isinstance(rcl, (list, tuple)) or hasattr(rcl, "typecode") or isinstance(rcl, np.ndarray):
            a, b = list(rcl), list(rb)
            assert len(a) == len(b), path
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_same(x, y, f"{path}[{i}]")
        else:
            assert rcl == rb, f"{path}: {rcl!r} != {rb!r}"
        return
    for name in fields():
        assert_same(getattr(rcl, name), getattr(rb, name), f"{path}.{name}")


def write_all(path, msgs, times, **kwargs):
    with bagio.BagWriter(path, **kwargs) as w:
        for topic, (mt, _) in msgs.items():
            w.add_topic(topic, mt)
        for k, t in enumerate(times):
            for topic, (_, m) in msgs.items():
                w.write(topic, t + k, serialize_message(m))
    return w


def test_round_trip_of_every_type_with_rclpy_cdr(tmp_path, store):
    msgs = filled()
    w = write_all(tmp_path / "bag", msgs, [1_000, 5_000])
    assert w.closed and w.counts == {t: 2 for t in msgs}
    got = list(bagio.read_bag(tmp_path / "bag", typestore=store))
    assert len(got) == 2 * len(msgs)
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)
    seen = {}
    for topic, t, m in got:
        mt, original = msgs[topic]
        assert m.__msgtype__ == mt
        assert_same(original, m, topic)
        # rosbags' serialization of what it read is what rclpy reads back
        assert deserialize_message(bytes(store.serialize_cdr(m, mt)), type(original)) == original
        seen.setdefault(topic, []).append(t)
    assert seen["/swarm/goal"] == [1_000, 5_001]


def test_topic_filter_and_counts(tmp_path):
    msgs = filled()
    write_all(tmp_path / "bag", msgs, [10, 20, 30])
    only = list(bagio.read_bag(tmp_path / "bag", ["/epuck_1/odom", "/sim/contacts"]))
    assert sorted({t for t, _, _ in only}) == ["/epuck_1/odom", "/sim/contacts"]
    assert len(only) == 6
    counts = bagio.topic_counts(tmp_path / "bag")
    assert counts["/epuck_1/cmd_vel"] == ("geometry_msgs/msg/Twist", 3)
    assert sum(n for _, n in counts.values()) == 3 * len(msgs)


def test_metadata_yaml_is_rosbag2_v9_mcap(tmp_path, store):
    msgs = filled()
    qos = [bagio.make_qos(reliability=1, durability=1, depth=1)]
    with bagio.BagWriter(tmp_path / "bag", custom_data={"scenario": "unit"}) as w:
        w.add_topic("/swarm/goal", "swarm_msgs/FormationGoal", qos=qos)
        w.add_topic("/epuck_1/cmd_vel", "geometry_msgs/msg/Twist",
                    qos=[bagio.make_qos(reliability=2, history=3, depth=0)])
        w.write("/swarm/goal", 2_000_000_000, serialize_message(msgs["/swarm/goal"][1]))
        for k in range(3):
            w.write("/epuck_1/cmd_vel", 2_500_000_000 + k, serialize_message(msgs["/epuck_1/cmd_vel"][1]))
    files = sorted(p.name for p in (tmp_path / "bag").iterdir())
    assert files == ["bag.mcap", "metadata.yaml"]
    assert (tmp_path / "bag" / "bag.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    info = YAML(typ="safe").load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag.mcap"]
    assert info["message_count"] == 4
    assert info["starting_time"]["nanoseconds_since_epoch"] == 2_000_000_000
    assert info["duration"]["nanoseconds"] == 500_000_002
    assert info["files"][0]["path"] == "bag.mcap" and info["files"][0]["message_count"] == 4
    # custom_data must be a mapping for rosbag2's yaml-cpp reader (rosbags writes null when empty)
    assert info["custom_data"] == {"writer": "swarm_sim_pkg.bagio", "scenario": "unit"}
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    goal = topics["/swarm/goal"]
    assert goal["message_count"] == 1
    assert goal["topic_metadata"]["type"] == "swarm_msgs/msg/FormationGoal"
    assert goal["topic_metadata"]["serialization_format"] == "cdr"
    (q,) = goal["topic_metadata"]["offered_qos_profiles"]  # v9: a YAML list, names not numbers
    assert (q["reliability"], q["durability"], q["history"], q["depth"]) == (
        "reliable", "transient_local", "keep_last", 1)
    assert q["deadline"] == {"sec": 0, "nsec": 0}
    (q2,) = topics["/epuck_1/cmd_vel"]["topic_metadata"]["offered_qos_profiles"]
    # unknown history / depth 0 (as DDS discovery reports them) are stored as keep_last / 10
    assert (q2["reliability"], q2["history"], q2["depth"]) == ("best_effort", "keep_last", 10)
    assert topics["/epuck_1/cmd_vel"]["message_count"] == 3


@pytest.mark.parametrize("pkg, name", [
    ("swarm_msgs", "SwarmState"), ("swarm_msgs", "FormationGoal"), ("swarm_msgs", "RadioPacket"),
    ("swarm_msgs", "AgentEstimate"), ("swarm_msgs", "RadioStats"), ("swarm_msgs", "SimCommand"),
    ("swarm_msgs", "RadioConfig"), ("swarm_msgs", "TargetMeasurements"), ("geometry_msgs", "Twist"),
    ("nav_msgs", "Odometry"),
    ("geometry_msgs", "PoseWithCovarianceStamped"), ("rosgraph_msgs", "Clock"), ("std_msgs", "Header"),
])
def test_type_hash_matches_the_installed_type_description(tmp_path, store, pkg, name):
    desc = json.loads((__import__("pathlib").Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json")
                      .read_text())
    want = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}[f"{pkg}/msg/{name}"]
    assert store.hash_rihs01(f"{pkg}/msg/{name}") == want
    with bagio.BagWriter(tmp_path / "bag", typestore=store) as w:
        w.add_topic("/t", f"{pkg}/{name}")
    info = YAML(typ="safe").load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["topics_with_message_count"][0]["topic_metadata"]["type_description_hash"] == want


def test_reader_uses_the_bags_own_definition_for_unknown_types(tmp_path, store):
    from rosbags.typesys import get_types_from_msg

    custom = bagio.make_typestore()
    custom.register(get_types_from_msg("float64 a\nstring b\nuint8[] c\n", "lab_msgs/msg/Thing"))
    thing = custom.types["lab_msgs/msg/Thing"](a=1.5, b="hi", c=np.array([1, 2, 3], dtype=np.uint8))
    with bagio.BagWriter(tmp_path / "bag", typestore=custom) as w:
        w.add_topic("/thing", "lab_msgs/msg/Thing")
        w.write("/thing", 7, custom.serialize_cdr(thing, "lab_msgs/msg/Thing"))
    ((topic, t, m),) = list(bagio.read_bag(tmp_path / "bag", typestore=store))
    assert (topic, t, m.a, m.b, list(m.c)) == ("/thing", 7, 1.5, "hi", [1, 2, 3])


def test_writer_errors(tmp_path, store):
    (tmp_path / "exists").mkdir()
    with pytest.raises(bagio.BagError, match="exists"):
        bagio.BagWriter(tmp_path / "exists", typestore=store)
    w = bagio.BagWriter(tmp_path / "bag", typestore=store)
    with pytest.raises(bagio.BagError, match="known to the typestore"):
        w.add_topic("/x", "nope_msgs/msg/Nothing")
    with pytest.raises(bagio.BagError, match="msgtype"):
        w.add_topic("/x", "not a type")
    with pytest.raises(bagio.BagError, match="absolute"):
        w.add_topic("relative", "std_msgs/msg/UInt32")
    w.add_topic("/x", "std_msgs/msg/UInt32")
    with pytest.raises(bagio.BagError, match="already added"):
        w.add_topic("/x", "std_msgs/msg/UInt32")
    with pytest.raises(bagio.BagError, match="added topics"):
        w.write("/y", 1, b"")
    with pytest.raises(bagio.BagError, match="t_ns"):
        w.write("/x", -1, serialize_message(UInt32()))
    w.close()
    w.close()  # idempotent
    with pytest.raises(bagio.BagError, match="closed"):
        w.write("/x", 1, serialize_message(UInt32()))
    assert list(bagio.read_bag(tmp_path / "bag")) == []
    with pytest.raises(bagio.BagError, match=r"metadata\.yaml"):
        list(bagio.read_bag(tmp_path / "nothing"))


def test_error_inside_with_still_leaves_a_readable_bag(tmp_path, store):
    with pytest.raises(RuntimeError), bagio.BagWriter(tmp_path / "bag", typestore=store) as w:
        w.add_topic("/n", "std_msgs/msg/UInt32")
        m = UInt32()
        m.data = 5
        w.write("/n", 3, serialize_message(m))
        raise RuntimeError("boom")
    ((topic, t, msg),) = list(bagio.read_bag(tmp_path / "bag", typestore=store))
    assert (topic, t, msg.data) == ("/n", 3, 5)


def test_deserialize_accepts_estimate_padding_only(store):
    goal = FormationGoal()
    goal.f_star, goal.gamma_diag, goal.lambda_diag, goal.goal_id = [1.0] * 5, [2.0] * 5, [], 41
    raw = serialize_message(goal)
    m = bagio.deserialize(store, raw, "swarm_msgs/msg/FormationGoal")
    assert m.goal_id == 41 and list(m.lambda_diag) == []
    with pytest.raises(bagio.BagError, match="padding"):
        bagio.deserialize(store, raw + bytes(8), "swarm_msgs/msg/FormationGoal")
    with pytest.raises(bagio.BagError, match="encapsulation"):
        bagio.deserialize(store, b"\x07\x07" + raw[2:], "swarm_msgs/msg/FormationGoal")


def _stamped(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(t * 1e9), 10**9)
    return msg


def _run_bag(path, base_ns, truth_stamp, goal_stamp, recv_lag=0.3):
    goal = FormationGoal()
    goal.f_star, goal.gamma_diag, goal.goal_id = [1.0, 0.0, 1.0, 0.0, 1.0], [1.0] * 5, 1
    with bagio.BagWriter(path) as w:
        for topic, mt in (("/sim/ground_truth", "swarm_msgs/msg/SwarmState"),
                          ("/swarm/goal", "swarm_msgs/FormationGoal"),
                          ("/epuck_0/estimate", "swarm_msgs/AgentEstimate"), ("/sim/contacts", "std_msgs/UInt32")):
            w.add_topic(topic, mt)
        w.write("/swarm/goal", base_ns + 5_000_000_000, serialize_message(_stamped(goal, goal_stamp)))
        for k in range(4):
            st = SwarmState()
            st.ids, st.active, st.x, st.y, st.theta = [0], [True], [0.1 * k], [0.0], [0.0]
            recv = base_ns + round((k + recv_lag) * 1e9)
            w.write("/sim/ground_truth", recv, serialize_message(_stamped(st, truth_stamp(k))))
            est = AgentEstimate()  # never stamped
            est.id, est.f_hat = 0, [float(k)] * 5
            w.write("/epuck_0/estimate", recv + 1000, serialize_message(est))
            n = UInt32()
            n.data = k
            w.write("/sim/contacts", recv + 2000, serialize_message(n))


def test_load_run_times_messages_by_their_header_stamps(tmp_path, store):
    # a sim-time bag whose receive times lag the stamps by 0.3 s, an initial goal stamped 0
    _run_bag(tmp_path / "sim", 0, truth_stamp=float, goal_stamp=0.0)
    run = rundata.load_run(tmp_path / "sim", typestore=store)
    assert run.t0_ns == 0 and run.stamps == "header"
    np.testing.assert_allclose(run.truth.t, [0.0, 1.0, 2.0, 3.0])
    assert run.goals.t.tolist() == [0.0]  # one message stamped 0: sim time 0, before the clock ran
    np.testing.assert_allclose(run.estimates.t, [0.3, 1.3, 2.3, 3.3], atol=1e-6)  # never stamped: received
    np.testing.assert_allclose(run.contacts.t, [0.3, 1.3, 2.3, 3.3], atol=1e-5)  # no header: received
    recv = rundata.load_run(tmp_path / "sim", stamps="receive", typestore=store)
    np.testing.assert_allclose(recv.truth.t, [0.3, 1.3, 2.3, 3.3])
    assert recv.goals.t.tolist() == [5.0]
    np.testing.assert_allclose(run.truth.x[:, 0], [0.0, 0.1, 0.2, 0.3])
    with pytest.raises(bagio.BagError, match="stamps"):
        rundata.load_run(tmp_path / "sim", stamps="guess", typestore=store)


def test_load_run_on_a_wall_clock_bag(tmp_path, store):
    base = 1_700_000_000 * 10**9
    # truth stamped on sim time while the recorder ran on the wall clock: receive times are used
    _run_bag(tmp_path / "wall", base, truth_stamp=float, goal_stamp=0.0)
    run = rundata.load_run(tmp_path / "wall", typestore=store)
    assert run.t0_ns == base + 300_000_000  # the first message
    np.testing.assert_allclose(run.truth.t, [0.0, 1.0, 2.0, 3.0], atol=1e-6)
    assert run.goals.t.tolist() == [pytest.approx(4.7)]  # zero stamp on a wall-clock bag: unset
    # stamped on the recorder's clock: the stamps win
    _run_bag(tmp_path / "wall2", base, truth_stamp=lambda k: base / 1e9 + k + 0.1, goal_stamp=base / 1e9 + 2.0)
    run2 = rundata.load_run(tmp_path / "wall2", t0_ns=base, typestore=store)
    np.testing.assert_allclose(run2.truth.t, [0.1, 1.1, 2.1, 3.1], atol=1e-6)
    assert run2.goals.t.tolist() == [pytest.approx(2.0, abs=1e-6)]


def _state(rng, loss, latency, jitter):
    m = RadioConfig()
    m.range_m, m.loss_prob, m.latency_s, m.jitter_s = rng, loss, latency, jitter
    return m


def _estimate(aid, f_hat, blocks):
    e = AgentEstimate()
    e.id, e.f_hat = aid, [float(v) for v in f_hat]
    e.layout_names = [n for n, _ in blocks]
    e.layout_sizes = [len(v) for _, v in blocks]
    e.data = [float(x) for _, v in blocks for x in v]
    return e


def test_radio_states_and_estimate_blocks(tmp_path, store):
    bag = tmp_path / "bag"
    with bagio.BagWriter(bag, typestore=store) as w:
        w.add_topic("/radio/state", "swarm_msgs/msg/RadioConfig")
        w.add_topic("/epuck_0/estimate", "swarm_msgs/msg/AgentEstimate")
        w.add_topic("/epuck_1/estimate", "swarm_msgs/msg/AgentEstimate")
        # the start state stamped 0 (published before the first /clock), received at 2 s by a recorder
        # that joined late (latched); a range change at 12.5 s; a legacy state: range 0 (all-to-all) and
        # keep markers (NaN, < 0), which take the previous state's values
        for stamp, recv, vals in [(0.0, 2.0, (math.inf, 0.2, 0.0, 0.01)), (12.5, 12.6, (0.8, 0.2, 0.0, 0.01)),
                                  (20.0, 20.1, (0.0, math.nan, -1.0, 0.05))]:
            w.write("/radio/state", round(recv * 1e9), serialize_message(_stamped(_state(*vals), stamp)))
        for k in range(5):
            t = 1.0 + k
            # agent 0: connectivity only (empty f_hat), its lambda2 / lambda2_ratio (NaN) / conn_x blocks
            e0 = _estimate(0, [], [("lambda2", [0.5 + k]), ("lambda2_ratio", [math.nan]), ("conn_x", [-0.1 * k])])
            w.write("/epuck_0/estimate", round((t + 0.05) * 1e9), serialize_message(_stamped(e0, t)))
            # agent 1: formation and connectivity, plus another task's two-value block
            e1 = _estimate(1, [0.1 * k] * 5, [("rx_latency_p50_p99", [0.01, 0.02 * k]), ("lambda2", [0.4 + k])])
            w.write("/epuck_1/estimate", round((t + 0.06) * 1e9), serialize_message(_stamped(e1, t + 0.01)))
        bad = _estimate(1, [1.0, 2.0, 3.0], [("lambda2", [9.0])])  # f_hat neither 5 values nor empty
        bad.layout_names, bad.layout_sizes = ["lambda2", "conn_x"], [1, 1]  # 2 sizes, 1 value: both left out
        w.write("/epuck_1/estimate", round(7.0 * 1e9), serialize_message(_stamped(bad, 7.0)))
        wrong = _estimate(0, [], [("lambda2", [1.0, 2.0]), ("conn_x", [0.3])])  # lambda2 of 2 values: left out
        w.write("/epuck_0/estimate", round(8.0 * 1e9), serialize_message(_stamped(wrong, 8.0)))
    run = rundata.load_run(bag, typestore=store)
    rs = run.radio_states
    np.testing.assert_array_equal(rs.t, [0.0, 12.5, 20.0])
    np.testing.assert_array_equal(rs.range_m, [math.inf, 0.8, math.inf])
    np.testing.assert_array_equal(rs.loss_prob, [0.2, 0.2, 0.2])
    np.testing.assert_array_equal(rs.latency_s, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(rs.jitter_s, [0.01, 0.01, 0.05])
    np.testing.assert_array_equal(rs.range_at([-1.0, 3.0, 12.4999, 12.5, 19.9, 25.0]),
                                  [math.inf, math.inf, math.inf, 0.8, 0.8, math.inf])
    # the helper: the same series; by receive times on request
    alone = rundata.radio_states(bag, typestore=store)
    np.testing.assert_array_equal(alone.t, rs.t)
    np.testing.assert_array_equal(alone.range_m, rs.range_m)
    np.testing.assert_allclose(rundata.radio_states(bag, stamps="receive", typestore=store).t, [2.0, 12.6, 20.1])
    assert rs.as_records()[1] == {"t": 12.5, "range_m": 0.8, "loss_prob": 0.2, "latency_s": 0.0, "jitter_s": 0.01}
    # blocks of every estimate, whatever its f_hat; f_hat only from the 5-value ones
    b = run.blocks
    assert sorted(b) == ["conn_x", "lambda2", "lambda2_ratio", "rx_latency_p50_p99"]
    lam = b["lambda2"]
    assert lam.agents == [0, 1] and lam.values.shape == (10, 1)
    t0, v0 = lam.of(0)
    np.testing.assert_allclose(t0, [1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(v0[:, 0], [0.5, 1.5, 2.5, 3.5, 4.5])
    t1, v1 = lam.of(1)
    np.testing.assert_allclose(t1, [1.01, 2.01, 3.01, 4.01, 5.01])
    np.testing.assert_array_equal(v1[:, 0], [0.4, 1.4, 2.4, 3.4, 4.4])
    assert np.isnan(b["lambda2_ratio"].values).all() and b["lambda2_ratio"].agents == [0]
    np.testing.assert_allclose(b["rx_latency_p50_p99"].values[:, 1], [0.0, 0.02, 0.04, 0.06, 0.08])
    np.testing.assert_allclose(b["conn_x"].values[:, 0], [0.0, -0.1, -0.2, -0.3, -0.4, 0.3])  # 8 s: kept
    assert run.skipped_blocks == 2 + 1  # the inconsistent message's two, the 2-value lambda2
    assert run.estimates.ids.tolist() == [1] * 5 and run.skipped_estimates == 1  # empty f_hat is not skipped
    # a bag without /radio/state
    _run_bag(tmp_path / "plain", 0, truth_stamp=float, goal_stamp=0.0)
    plain = rundata.load_run(tmp_path / "plain", typestore=store)
    assert plain.radio_states is None and plain.blocks == {} and plain.skipped_blocks == 0
    assert rundata.radio_states(tmp_path / "plain", typestore=store) is None


def test_ensure_type_registers_installed_definitions(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    bare = get_typestore(Stores.ROS2_JAZZY)
    with bagio.BagWriter(tmp_path / "bag", typestore=bare) as w:
        assert not w.knows("swarm_msgs/msg/AgentEstimate")
        assert w.ensure_type("swarm_msgs/AgentEstimate") and w.knows("swarm_msgs/msg/AgentEstimate")
        assert not w.ensure_type("no_such_pkg/msg/Thing")
        w.add_topic("/epuck_1/estimate", "swarm_msgs/msg/AgentEstimate")
        est = AgentEstimate()
        est.id, est.f_hat = 1, [1.0, 2.0, 3.0, 4.0, 5.0]
        w.write("/epuck_1/estimate", 9, serialize_message(est))
    ((_, _, m),) = list(bagio.read_bag(tmp_path / "bag"))
    assert m.id == 1 and list(m.f_hat) == [1.0, 2.0, 3.0, 4.0, 5.0]


# --------------------------------------------------------------------------- compression, stock readers


def mcap_file(bag):
    (f,) = sorted(bag.glob("*.mcap"))
    return f


@pytest.mark.parametrize("compression", bagio.COMPRESSIONS)
def test_every_topic_decodes_with_foxglove_mcap_ros2(tmp_path, compression):
    """Foxglove's mcap reader + ROS 2 decoder, from the schemas embedded in the file, on every type."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    msgs = filled()
    bag = tmp_path / "bag"
    n = 200
    with bagio.BagWriter(bag, compression=compression) as w:
        for topic, (mt, _) in msgs.items():
            w.add_topic(topic, mt)
        raw = {topic: serialize_message(m) for topic, (_, m) in msgs.items()}
        # 12 kB packets: several chunks (rosbags closes one at 1 MiB), later ones without the schemas
        big = RadioPacket()
        big.sender, big.data = 5, [0.37, -1.5]
        w.add_topic("/epuck_5/radio/tx", "swarm_msgs/msg/RadioPacket")
        for k in range(n):
            for topic, data in raw.items():
                w.write(topic, 1_000_000 * k, data)
            big.seq, big.layout_names = k, [f"{k:06d}" * 2000]
            w.write("/epuck_5/radio/tx", 1_000_000 * k + 1, serialize_message(big))
    expected_chunk = {"none": ""}.get(compression, compression)
    got: dict[str, list] = {}
    with mcap_file(bag).open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == n * (len(msgs) + 1)
        assert len(summary.chunk_indexes) >= 3
        for ci in summary.chunk_indexes:
            assert ci.compression == expected_chunk
            assert ci.message_index_offsets  # Foxglove's indexed reader walks the message indexes
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr"
            assert schema.name == (msgs[channel.topic][0] if channel.topic in msgs else "swarm_msgs/msg/RadioPacket")
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert sorted(got) == sorted([*msgs, "/epuck_5/radio/tx"])
    for topic, (_, original) in msgs.items():
        assert [t for t, _ in got[topic]] == [1_000_000 * k for k in range(n)]
        for _, decoded in got[topic][:: n // 4]:
            assert_same(original, decoded, topic)
    assert [(d.seq, d.layout_names, list(d.data)) for _, d in got["/epuck_5/radio/tx"]] == [
        (k, [f"{k:06d}" * 2000], [0.37, -1.5]) for k in range(n)]
    # the same bag through rosbags and the project's reader
    rows = list(bagio.read_bag(bag))
    assert len(rows) == n * (len(msgs) + 1)
    assert_same(msgs["/epuck_4/estimate"][1], next(m for t, _, m in rows if t == "/epuck_4/estimate"))


def test_compression_makes_smaller_bags_and_bag_stats_reports_them(tmp_path, store):
    msgs = filled()
    times = [100_000_000 * k for k in range(600)]  # 59.9 s of 10 Hz
    sizes = {}
    for compression in bagio.COMPRESSIONS:
        bag = tmp_path / compression
        write_all(bag, msgs, times, compression=compression, typestore=store)
        st = bagio.bag_stats(bag)
        files = [bag / f"{compression}.mcap", bag / "metadata.yaml"]  # only these two
        assert sorted(bag.iterdir()) == sorted(files)
        assert st.size_bytes == bagio.bag_size_bytes(bag) == sum(f.stat().st_size for f in files)
        assert bagio.bag_size_bytes(files[0]) == files[0].stat().st_size
        assert st.message_count == 600 * len(msgs)
        # times k * 0.1 s + k ns (write_all adds the index): the span from first to last message
        assert st.duration_s == pytest.approx(59.9 + 599e-9, abs=1e-12)
        assert st.mb_per_minute == pytest.approx(st.size_bytes / 1e6 / (st.duration_s / 60), rel=1e-12)
        assert st.bytes_per_message == pytest.approx(st.size_bytes / st.message_count)
        assert st.compression == compression
        assert st.chunk_raw_bytes > sum(len(serialize_message(m)) for _, m in msgs.values()) * 600
        if compression == "none":
            assert st.chunk_bytes == st.chunk_raw_bytes and st.compression_ratio == 1.0
        else:
            assert st.compression_ratio == pytest.approx(st.chunk_raw_bytes / st.chunk_bytes) and \
                st.compression_ratio > 3
        d = st.as_dict()
        assert d["size_bytes"] == st.size_bytes and d["compression"] == compression
        assert d["mb_per_minute"] == round(st.mb_per_minute, 3)
        json.dumps(d)
        sizes[compression] = st.size_bytes
        # the compressed bag reads back the same
        got = list(bagio.read_bag(bag, ["/epuck_1/odom"], typestore=store))
        assert len(got) == 600
        assert_same(msgs["/epuck_1/odom"][1], got[-1][2])
    assert sizes["zstd"] < sizes["lz4"] < sizes["none"] / 3
    # a given duration (the scenario's sim time) wins; a bag without messages has no rate
    st = bagio.bag_stats(tmp_path / "zstd", duration_s=120.0)
    assert st.duration_s == 120.0 and st.mb_per_minute == pytest.approx(st.size_bytes / 1e6 / 2.0)
    with bagio.BagWriter(tmp_path / "empty", typestore=store) as w:
        w.add_topic("/x", "std_msgs/msg/UInt32")
    empty = bagio.bag_stats(tmp_path / "empty")
    assert (empty.message_count, empty.duration_s, empty.mb_per_minute, empty.bytes_per_message) == (0, 0.0, None, None)
    assert empty.as_dict()["mb_per_minute"] is None
    with pytest.raises(bagio.BagError, match="duration_s"):
        bagio.bag_stats(tmp_path / "zstd", duration_s=-1.0)
    with pytest.raises(bagio.BagError, match=r"metadata\.yaml"):
        bagio.bag_stats(tmp_path / "nothing")
    with pytest.raises(bagio.BagError, match="does not exist"):
        bagio.bag_size_bytes(tmp_path / "nothing")


def test_compression_is_validated(tmp_path, store):
    with pytest.raises(bagio.BagError, match=r"compression: expected one of zstd, lz4, none, got 'gzip'"):
        bagio.BagWriter(tmp_path / "bag", compression="gzip", typestore=store)
    assert not (tmp_path / "bag").exists()


# --------------------------------------------------------------------------- truth from camera poses


def _cam(t, x, y, yaw, scale=1.0):
    m = PoseWithCovarianceStamped()
    m.header.frame_id = "world"
    _stamped(m, t)
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = scale * math.sin(yaw / 2), scale * math.cos(yaw / 2)
    return m


CAM_LAG = 0.2  # the recorder receives each pose 0.2 s after its stamp
# robot 0 is seen every second from 0 to 9 s, robot 2 from 3 s on (starts late), robot 5 every
# second from 0.5 s to 3.5 s and then never again (stops early; its frames are offset by half a period)
CAM_TIMES = {0: [float(k) for k in range(10)], 2: [float(k) for k in range(3, 10)], 5: [0.5, 1.5, 2.5, 3.5]}


def cam_pose(rid, t):
    """Robot rid's camera pose at time t: x, y (m), yaw in (-pi, pi]."""
    yaw = math.remainder(0.9 * t + rid, 2 * math.pi)
    return 0.1 * t + rid, -0.2 * t + 0.01 * rid, yaw


def _camera_bag(path, times=CAM_TIMES, with_truth=False):
    with bagio.BagWriter(path) as w:
        for rid in times:
            w.add_topic(f"/epuck_{rid}/camera_pose", "geometry_msgs/msg/PoseWithCovarianceStamped")
        w.add_topic("/epuck_9/camera_pose/raw", "geometry_msgs/msg/PoseWithCovarianceStamped")  # not a robot's
        w.write("/epuck_9/camera_pose/raw", 1_000_000_000, serialize_message(_cam(1.0, 9.0, 9.0, 0.0)))
        if with_truth:
            w.add_topic("/sim/ground_truth", "swarm_msgs/msg/SwarmState")
            for k in range(3):
                st = SwarmState()
                st.ids, st.active, st.x, st.y, st.theta = [7], [True], [0.5 * k], [1.0], [0.25]
                w.write("/sim/ground_truth", round((k + 0.1) * 1e9), serialize_message(_stamped(st, k + 0.1)))
        for rid, ts in times.items():
            for t in ts:
                w.write(f"/epuck_{rid}/camera_pose", round((t + CAM_LAG) * 1e9),
                        serialize_message(_cam(t, *cam_pose(rid, t))))


def test_load_run_without_ground_truth_uses_camera_poses(tmp_path, store):
    _camera_bag(tmp_path / "cam")
    run = rundata.load_run(tmp_path / "cam", typestore=store)
    assert run.truth_source == "camera_pose"
    tr = run.truth
    assert tr.ids.tolist() == [0, 2, 5]
    # the grid: every time a pose arrives (by its header stamp), each once
    want_t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    np.testing.assert_allclose(tr.t, want_t, atol=1e-9)
    row = {t: k for k, t in enumerate(want_t)}
    col = {0: 0, 2: 1, 5: 2}
    # (time, robot) -> the stamp of the pose it holds (None: not seen yet) and whether it is active;
    # written out by hand from CAM_TIMES and the 3 s limit
    expect = {
        (0.0, 0): (0.0, True), (0.0, 2): (None, False), (0.0, 5): (None, False),
        (0.5, 0): (0.0, True), (0.5, 5): (0.5, True),
        (2.5, 0): (2.0, True), (2.5, 2): (None, False), (2.5, 5): (2.5, True),
        (3.0, 2): (3.0, True), (3.0, 5): (2.5, True),
        (6.0, 5): (3.5, True),  # 2.5 s old: still active
        (7.0, 5): (3.5, False),  # 3.5 s old: stale, keeps its last pose but is inactive
        (9.0, 0): (9.0, True), (9.0, 2): (9.0, True), (9.0, 5): (3.5, False),
    }
    for (t, rid), (held, active) in expect.items():
        k, c = row[t], col[rid]
        assert bool(tr.active[k, c]) is active, (t, rid)
        if held is None:
            assert math.isnan(tr.x[k, c]) and math.isnan(tr.y[k, c]) and math.isnan(tr.theta[k, c]), (t, rid)
        else:
            x, y, yaw = cam_pose(rid, held)
            assert (tr.x[k, c], tr.y[k, c]) == (pytest.approx(x, abs=1e-12), pytest.approx(y, abs=1e-12)), (t, rid)
            assert tr.theta[k, c] == pytest.approx(yaw, abs=1e-12), (t, rid)
    # active robots per sample: 0 throughout, 5 from 0.5 s to 6 s, 2 from 3 s
    assert tr.active.sum(axis=1).tolist() == [1, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 2, 2, 2]
    assert run.end_s == pytest.approx(9.0 + CAM_LAG) and run.t0_ns == 0
    # each camera topic follows the stamp rules: with receive times the grid moves by the lag
    recv = rundata.load_run(tmp_path / "cam", stamps="receive", typestore=store)
    np.testing.assert_allclose(recv.truth.t, [t + CAM_LAG for t in want_t], atol=1e-9)
    assert recv.truth_source == "camera_pose"
    # a shorter staleness limit: robot 5 is off from 6 s (2.5 s old) on
    short = rundata.load_run(tmp_path / "cam", camera_stale_s=2.0, typestore=store)
    assert not short.truth.active[row[6.0], 2] and short.truth.active[row[4.0], 2]
    with pytest.raises(bagio.BagError, match="camera_stale_s"):
        rundata.load_run(tmp_path / "cam", camera_stale_s=0.0, typestore=store)


def test_ground_truth_wins_over_camera_poses(tmp_path, store):
    _camera_bag(tmp_path / "both", with_truth=True)
    run = rundata.load_run(tmp_path / "both", typestore=store)
    assert run.truth_source == "ground_truth"
    assert run.truth.ids.tolist() == [7]
    np.testing.assert_allclose(run.truth.t, [0.1, 1.1, 2.1])
    np.testing.assert_allclose(run.truth.x[:, 0], [0.0, 0.5, 1.0])
    assert run.truth.active.all()


def test_no_truth_at_all(tmp_path, store):
    _camera_bag(tmp_path / "none", times={})  # only the topic that is not a robot's camera pose
    run = rundata.load_run(tmp_path / "none", typestore=store)
    assert run.truth is None and run.truth_source == "none"
    assert list(bagio.read_bag(tmp_path / "none", [], typestore=store)) == []  # no topics: no messages


@pytest.mark.parametrize("yaw, scale", [(0.0, 1.0), (0.3, 1.0), (-1.2, 1.0), (math.pi / 2, 1.0), (3.1, 1.0),
                                        (-3.1, 1.0), (2.0, 0.5), (-2.5, 3.0)])
def test_camera_yaw_round_trips_through_the_quaternion(tmp_path, store, yaw, scale):
    # z = s sin(yaw / 2), w = s cos(yaw / 2): the yaw comes back whatever the quaternion's norm s
    with bagio.BagWriter(tmp_path / "bag", typestore=store) as w:
        w.add_topic("/epuck_3/camera_pose", "geometry_msgs/msg/PoseWithCovarianceStamped")
        w.write("/epuck_3/camera_pose", 2_000_000_000, serialize_message(_cam(2.0, 0.4, -0.3, yaw, scale)))
    tr = rundata.load_run(tmp_path / "bag", typestore=store).truth
    assert tr.ids.tolist() == [3] and tr.t.tolist() == [2.0] and tr.active.tolist() == [[True]]
    assert (tr.x[0, 0], tr.y[0, 0]) == (0.4, -0.3)
    assert tr.theta[0, 0] == pytest.approx(yaw, abs=1e-12)


def _targets_msg(t, ids, xy, active=None):
    m = SwarmState()
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), round((t - int(t)) * 1e9)
    m.ids, m.active = list(ids), [True] * len(ids) if active is None else list(active)
    m.x, m.y, m.theta = [p[0] for p in xy], [p[1] for p in xy], [0.0] * len(ids)
    return m


def _readings_msg(t, robot, kind, ids, ranges, bearings):
    m = TargetMeasurements()
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), round((t - int(t)) * 1e9)
    m.robot_id, m.kind = robot, kind
    m.target_ids, m.ranges, m.bearings = list(ids), list(ranges), list(bearings)
    return m


def test_targets_and_target_measurements_round_trip(tmp_path, store):
    bag = tmp_path / "bag"
    nan = float("nan")
    with bagio.BagWriter(bag, typestore=store) as w:
        w.add_topic("/sim/targets", "swarm_msgs/msg/SwarmState")
        for k in (0, 3, 12):
            w.add_topic(f"/epuck_{k}/target_measurements", "swarm_msgs/msg/TargetMeasurements")
        w.add_topic("/epuck_1/target_measurements_old", "swarm_msgs/msg/TargetMeasurements")  # not a robot's topic
        for i in range(4):
            t = 0.5 * i
            lag = 50_000_000  # receive times behind the stamps: the stamps win
            recv = round(t * 1e9) + lag
            xy = [(1.0 + 0.1 * i, 2.0), (-1.0, 0.5 * i)] if i != 2 else [(1.2, 2.0)]
            ids = [0, 9] if i != 2 else [0]  # target 9 missing from one sample
            act = None if i != 3 else [True, False]  # and inactive in another
            w.write("/sim/targets", recv, serialize_message(_targets_msg(t, ids, xy, act)))
            w.write("/epuck_3/target_measurements", recv + 1, serialize_message(
                _readings_msg(t, 3, "range_bearing", [0, 9][: i % 3], [0.4, 0.8][: i % 3], [0.1, -3.0][: i % 3])))
            w.write("/epuck_12/target_measurements", recv + 2, serialize_message(
                _readings_msg(t, 12, "range_only", [9], [1.5 + i], [nan])))
        w.write("/epuck_1/target_measurements_old", 10, serialize_message(_readings_msg(0.0, 1, "range_only", [], [],
                                                                                        [])))
    tg = rundata.targets(bag, typestore=store)
    assert tg.ids == (0, 9)
    np.testing.assert_allclose(tg.t, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(tg.xy[:, 0], [[1.0, 2.0], [1.1, 2.0], [1.2, 2.0], [1.3, 2.0]])
    assert np.isnan(tg.xy[2, 1]).all() and np.isnan(tg.xy[3, 1]).all()
    t9, xy9 = tg.track(9)
    np.testing.assert_allclose(t9, [0.0, 0.5])
    np.testing.assert_allclose(xy9, [[-1.0, 0.0], [-1.0, 0.5]])
    with pytest.raises(bagio.BagError, match="target 5"):
        tg.track(5)
    truth = tg.truth()  # what the localization metrics take
    assert truth.ids == (0, 9) and truth.column(9) == 1 and truth.xy.shape == (4, 2, 2)
    recv = rundata.targets(bag, stamps="receive", typestore=store)
    np.testing.assert_allclose(recv.t, [0.05, 0.55, 1.05, 1.55])
    rd = rundata.target_measurements(bag, typestore=store)
    assert sorted(rd) == [3, 12]  # robot 0's topic has no messages
    r3, r12 = rd[3], rd[12]
    assert r3.robot == 3 and r3.kind == "range_bearing"
    np.testing.assert_allclose(r3.message_t, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(r3.t, [0.5, 1.0, 1.0])  # 0, 1, 2, 0 readings
    assert r3.target_ids.tolist() == [0, 0, 9] and r3.ranges.tolist() == [0.4, 0.4, 0.8]
    assert r3.bearings.tolist() == [0.1, 0.1, -3.0]
    assert r12.kind == "range_only" and r12.ranges.tolist() == [1.5, 2.5, 3.5, 4.5] and np.isnan(r12.bearings).all()
    assert r12.target_ids.dtype == np.int64
    # a bag without them
    with bagio.BagWriter(tmp_path / "empty", typestore=store) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert rundata.targets(tmp_path / "empty", typestore=store) is None
    assert rundata.target_measurements(tmp_path / "empty", typestore=store) == {}


def test_a_repeated_instant_of_the_truth_and_the_targets_is_one_sample(tmp_path, store):
    """The simulator says an instant's state again (paused at t = 0; a lock-step wait for a
    sensor): the ground truth and the targets keep one sample per instant."""
    bag = tmp_path / "bag"
    with bagio.BagWriter(bag, typestore=store) as w:
        w.add_topic("/sim/ground_truth", "swarm_msgs/msg/SwarmState")
        w.add_topic("/sim/targets", "swarm_msgs/msg/SwarmState")
        for recv, t in enumerate((0.0, 0.0, 0.0, 0.1, 0.2, 0.2, 0.3)):
            for topic in ("/sim/ground_truth", "/sim/targets"):
                w.write(topic, 1_000 + recv, serialize_message(_targets_msg(t, [4], [(t, -t)])))
    run = rundata.load_run(bag, typestore=store)
    np.testing.assert_allclose(run.truth.t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(run.truth.x[:, 0], [0.0, 0.1, 0.2, 0.3])
    tg = rundata.targets(bag, typestore=store)
    np.testing.assert_allclose(tg.t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(tg.xy[:, 0, 1], [0.0, -0.1, -0.2, -0.3])
