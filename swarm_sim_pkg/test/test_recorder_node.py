"""recorder_node as a real process: discovery, QoS matching, sim time, clean close on SIGINT / SIGTERM,
and the radio node's latched /radio/state recorded though published before the recorder started."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Twist  # noqa: E402
from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header, UInt32  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioConfig, SwarmState  # noqa: E402
from swarm_sim_pkg import bagio, rundata  # noqa: E402
from swarm_sim_pkg.recorder_node import (  # noqa: E402
    DEFAULT_EXCLUDE,
    is_lockstep_topic,
    subscription_policy,
    topic_wanted,
)

REL, BE = QoSReliabilityPolicy.RELIABLE.value, QoSReliabilityPolicy.BEST_EFFORT.value
TL, VOL = QoSDurabilityPolicy.TRANSIENT_LOCAL.value, QoSDurabilityPolicy.VOLATILE.value


def test_subscription_policy_matches_every_publisher():
    assert subscription_policy([REL, REL], [TL, TL]) == subscription_policy([REL], [TL])
    p = subscription_policy([REL, REL], [TL, TL])
    assert (p.reliable, p.transient_local) == (True, True)
    p = subscription_policy([REL, BE], [TL, TL])
    assert (p.reliable, p.transient_local) == (False, True)
    p = subscription_policy([REL, REL], [TL, VOL])  # a latched and a volatile publisher: volatile
    assert (p.reliable, p.transient_local) == (True, False)
    p = subscription_policy([], [])
    assert (p.reliable, p.transient_local) == (True, False)
    assert subscription_policy([BE], [VOL]).weaker_than(subscription_policy([REL], [VOL]))
    assert not subscription_policy([REL], [TL]).weaker_than(subscription_policy([BE], [VOL]))


def test_topic_filter():
    exclude = re.compile(DEFAULT_EXCLUDE)
    assert topic_wanted("/epuck_1/odom", None, exclude)
    assert not topic_wanted("/rosout", None, exclude)
    assert not topic_wanted("/parameter_events", None, exclude)
    assert topic_wanted("/rosout_agg", None, exclude)
    inc = re.compile(r"^/epuck_\d+/")
    assert topic_wanted("/epuck_12/estimate", inc, exclude) and not topic_wanted("/sim/clock", inc, exclude)


@pytest.mark.parametrize("name, lockstep", [
    ("/epuck_0/tick", True), ("/epuck_12/tick", True), ("/robots/a/b/tick", True), ("/tick", True),
    ("/sim/lockstep", True), ("/sim/lockstep/ready", True),
    ("/clock", False), ("/epuck_0/ticks", False), ("/epuck_0/tick_rate", False), ("/epuck_0/stick", False),
    ("/sim/lockstep_period", False), ("/lockstep", False), ("/epuck_0/radio/rx", False), ("/sim/ground_truth", False),
])
def test_lockstep_topics(name, lockstep):
    assert is_lockstep_topic(name) is lockstep


def start_recorder(out, domain, tmp_path, *extra):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    log = open(tmp_path / f"recorder-{domain}.log", "w")  # noqa: SIM115 - closed by the caller
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarm_sim_pkg.recorder_node", "--ros-args", "-p", f"output:={out}",
         "-p", "discovery_period:=0.1", *extra],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    return proc, log


BE_SENT = 10  # messages from the best-effort cmd_vel publisher


def is_subsequence(got, sent):
    """``got`` is ``sent`` with some elements left out, order kept (what best effort guarantees)."""
    it = iter(sent)
    return all(any(g == s for s in it) for g in got)


def wait_for(cond, timeout, step=0.02, spin=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(step)
    return cond()


def stop(proc, sig, log):
    try:
        if proc.poll() is None:
            proc.send_signal(sig)
        return proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        log.close()


def truth_msg(k):
    m = SwarmState()
    m.ids, m.active = [0, 1], [True, k % 2 == 0]
    m.x, m.y, m.theta = [0.1 * k, -0.1 * k], [0.5, 0.25 * k], [0.0, 0.01 * k]
    return m


def test_recorder_sigint_records_every_type_with_matching_qos(tmp_path, ros_domain):
    domain = ros_domain
    out = tmp_path / "bag"
    rclpy.init(domain_id=domain)
    proc, log = start_recorder(out, domain, tmp_path)
    node = None
    try:
        node = rclpy.create_node("test_publisher")
        # latched goal published before the recorder can have subscribed: transient local gets it
        pub_goal = node.create_publisher(FormationGoal, "/swarm/goal", qos.LATCHED)
        goal = FormationGoal()
        goal.f_star, goal.gamma_diag, goal.lambda_diag, goal.goal_id = [0.1, 0.3, 0.13, 0.06, 0.12], [8.0] * 5, [], 1
        pub_goal.publish(goal)
        pub_truth = node.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)  # best effort
        pub_est = node.create_publisher(AgentEstimate, "/epuck_2/estimate", qos.COMMAND)
        pub_cmd = node.create_publisher(Twist, "/epuck_2/cmd_vel", qos.COMMAND)
        pub_n = node.create_publisher(UInt32, "/sim/contacts", qos.LATCHED)
        # lock-step bookkeeping: left out by default
        pub_tick = node.create_publisher(Header, "/epuck_2/tick", qos.COMMAND)
        pub_lock = node.create_publisher(Header, "/sim/lockstep", qos.COMMAND)
        pubs = [pub_goal, pub_truth, pub_est, pub_cmd, pub_n]
        assert wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs), 20.0), \
            "the recorder did not subscribe to every topic"
        time.sleep(0.3)  # the latched goal's history reaches the recorder before anything replaces it
        for k in range(5):
            pub_truth.publish(truth_msg(k))
            est = AgentEstimate()
            est.id, est.f_hat, est.neighbor_count = 2, [0.1 * k, 0.2, 0.3, 0.4, 0.5], k
            pub_est.publish(est)
            tw = Twist()
            tw.linear.x = 0.01 * k
            pub_cmd.publish(tw)
            n = UInt32()
            n.data = k
            pub_n.publish(n)
            report = Header()
            report.stamp.sec = k
            pub_tick.publish(report)
            pub_lock.publish(report)
            time.sleep(0.03)
        # a best-effort publisher joins a reliable topic: the recorder must subscribe again, best effort
        pub_cmd_be = node.create_publisher(Twist, "/epuck_2/cmd_vel", qos.SENSOR)
        assert wait_for(lambda: pub_cmd_be.get_subscription_count() > 0, 20.0), "no best-effort re-subscription"
        time.sleep(0.2)
        for k in range(BE_SENT):
            tw = Twist()
            tw.linear.x = 1.0 + k
            pub_cmd_be.publish(tw)
            time.sleep(0.03)
        goal2 = FormationGoal()
        goal2.f_star, goal2.gamma_diag, goal2.goal_id = [0.1, -0.2, 0.13, 0.02, 0.08], [8.0] * 5, 2
        pub_goal.publish(goal2)
        time.sleep(0.6)
        # discovery (every 0.1 s) has seen the lock-step topics many times by now
        assert pub_tick.get_subscription_count() == 0 and pub_lock.get_subscription_count() == 0
        rc = stop(proc, signal.SIGINT, log)
        assert rc == 0, (tmp_path / f"recorder-{domain}.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        log.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()

    text = (tmp_path / f"recorder-{domain}.log").read_text()
    closed = re.search(r"closed: (\d+) messages on 5 topics", text)
    assert closed, text
    assert "/epuck_2/cmd_vel: a new publisher needs a weaker QoS; subscribed again" in text
    got = {}
    for topic, t, m in bagio.read_bag(out):
        got.setdefault(topic, []).append((t, m))
    assert sorted(got) == ["/epuck_2/cmd_vel", "/epuck_2/estimate", "/sim/contacts", "/sim/ground_truth",
                           "/swarm/goal"]
    assert [m.goal_id for _, m in got["/swarm/goal"]] == [1, 2]
    assert list(got["/swarm/goal"][1][1].f_star) == [0.1, -0.2, 0.13, 0.02, 0.08]
    assert list(got["/swarm/goal"][0][1].lambda_diag) == []
    # reliable topics: every message, in order; best effort (ground truth, the second cmd_vel
    # publisher): what came through is in order and unchanged, but a copy may be lost (on loopback
    # rarely; a loaded machine can drop one), so at least one of each, not all of them
    truth = [m for _, m in got["/sim/ground_truth"]]
    sent_x = [[0.1 * k, -0.1 * k] for k in range(5)]
    assert len(truth) >= 1 and is_subsequence([list(m.x) for m in truth], sent_x), [list(m.x) for m in truth]
    for m in truth:
        k = sent_x.index(list(m.x))
        assert list(m.active) == [True, k % 2 == 0]
    assert [m.f_hat[0] for _, m in got["/epuck_2/estimate"]] == [0.1 * k for k in range(5)]
    assert [m.neighbor_count for _, m in got["/epuck_2/estimate"]] == list(range(5))
    cmd = [m.linear.x for _, m in got["/epuck_2/cmd_vel"]]
    assert cmd[:5] == [0.01 * k for k in range(5)]  # reliable, before the best-effort publisher came
    assert len(cmd[5:]) >= 1 and is_subsequence(cmd[5:], [1.0 + k for k in range(BE_SENT)]), cmd
    assert [m.data for _, m in got["/sim/contacts"]] == list(range(5))
    assert int(closed.group(1)) == sum(len(rows) for rows in got.values())
    # receive times on the wall clock (no use_sim_time), increasing within a topic
    for rows in got.values():
        ts = [t for t, _ in rows]
        assert ts == sorted(ts) and abs(ts[0] / 1e9 - time.time()) < 120
    info = bagio.topic_counts(out)
    assert info["/sim/ground_truth"] == ("swarm_msgs/msg/SwarmState", len(truth))
    meta = (out / "metadata.yaml").read_text()
    assert "version: 9" in meta and "best_effort" in meta and "transient_local" in meta
    assert "(zstd; lock-step topics left out)" in text
    assert bagio.bag_stats(out).compression == "zstd"  # the default
    # Foxglove's reader decodes what came through DDS from the schemas in the file
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with (out / "bag.mcap").open("rb") as f:
        decoded = [(c.topic, m.log_time, d) for _, c, m, d in
                   make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert sorted((t, n) for t, n, _ in decoded) == sorted((t, n) for t, rows in got.items() for n, _ in rows)
    assert [list(d.x) for t, _, d in decoded if t == "/sim/ground_truth"] == [list(m.x) for m in truth]
    assert [d.goal_id for t, _, d in decoded if t == "/swarm/goal"] == [1, 2]


def test_recorder_sigterm_on_sim_time(tmp_path, ros_domain):
    """The SingleThreadedExecutor variant (the SIGINT test runs the default EventsExecutor), lz4
    chunks, lock-step topics recorded."""
    domain = ros_domain
    out = tmp_path / "bag"
    rclpy.init(domain_id=domain)
    proc, log = start_recorder(out, domain, tmp_path, "-p", "use_sim_time:=true", "-p", "executor:=single",
                               "-p", r"exclude:=^/rosout$|/parameter_events$|^/ignored",
                               "-p", "record_lockstep:=true", "-p", "compression:=lz4")
    node = None
    try:
        node = rclpy.create_node("test_clock")
        pub_clock = node.create_publisher(Clock, "/clock", 10)
        pub_n = node.create_publisher(UInt32, "/sim/contacts", qos.COMMAND)
        pub_ignored = node.create_publisher(UInt32, "/ignored/topic", qos.COMMAND)
        pub_tick = node.create_publisher(Header, "/epuck_1/tick", qos.COMMAND)

        def tick(sec):
            c = Clock()
            c.clock.sec, c.clock.nanosec = int(sec), min(round((sec % 1) * 1e9), 999_999_999)
            pub_clock.publish(c)

        sim = [1000.0]

        def spin():
            sim[0] += 0.01
            tick(sim[0])
            time.sleep(0.01)

        assert wait_for(lambda: pub_n.get_subscription_count() > 0 and pub_clock.get_subscription_count() > 1
                        and pub_tick.get_subscription_count() > 0, 20.0, spin=spin)
        for _ in range(30):  # the recorder's clock follows /clock
            spin()
        for k in range(4):
            n = UInt32()
            n.data = 100 + k
            pub_n.publish(n)
            pub_ignored.publish(n)
            report = Header()
            report.stamp.sec, report.frame_id = 1000 + k, "epuck_1"
            pub_tick.publish(report)
            for _ in range(5):
                spin()
        for _ in range(30):
            spin()
        rc = stop(proc, signal.SIGTERM, log)
        assert rc == 0, (tmp_path / f"recorder-{domain}.log").read_text()
        end_sim = sim[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        log.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()

    rows = list(bagio.read_bag(out, ["/sim/contacts"]))
    assert [m.data for _, _, m in rows] == [100, 101, 102, 103]
    for _, t, _ in rows:  # stamped in sim seconds, not wall time
        assert 1000.0 <= t / 1e9 <= end_sim + 0.1
    counts = bagio.topic_counts(out)
    assert "/ignored/topic" not in counts and counts["/clock"][1] > 0
    assert "/rosout" not in counts and "/parameter_events" not in counts
    ticks = list(bagio.read_bag(out, ["/epuck_1/tick"]))
    assert [(m.stamp.sec, m.frame_id) for _, _, m in ticks] == [(1000 + k, "epuck_1") for k in range(4)]
    assert bagio.bag_stats(out).compression == "lz4"
    assert "(lz4; lock-step topics recorded)" in (tmp_path / f"recorder-{domain}.log").read_text()


def test_radio_state_published_before_the_recorder_started_is_recorded(tmp_path, ros_domain):
    """A real radio_node process starts first and states its model on /radio/state (latched); the recorder,
    started afterwards, still records it, and then the state after a /radio/config change."""
    domain = ros_domain
    out = tmp_path / "bag"
    env = dict(os.environ)
    radio_log = open(tmp_path / "radio.log", "w")  # noqa: SIM115 - closed below
    radio = subprocess.Popen([sys.executable, "-m", "swarm_sim_pkg.radio_node", "--ros-args", "-p", "range:=0.8",
                              "-p", "loss:=0.2", "-p", "latency:=0.01"], env=env, stdout=radio_log,
                             stderr=subprocess.STDOUT)
    rclpy.init(domain_id=domain)
    node = None
    proc = log = None
    try:
        node = rclpy.create_node("test_radio_state")
        seen: list[RadioConfig] = []
        node.create_subscription(RadioConfig, "/radio/state", seen.append, qos.LATCHED)
        pub_cfg = node.create_publisher(RadioConfig, "/radio/config", qos.LATCHED)  # as the runner does

        def spin():
            rclpy.spin_once(node, timeout_sec=0.02)

        assert wait_for(lambda: len(seen) == 1, 30.0, spin=spin), (tmp_path / "radio.log").read_text()
        start_ns = time.time_ns()
        # the start state is history by now; at debug level the recorder says when it has it
        proc, log = start_recorder(out, domain, tmp_path, "--log-level", "recorder:=debug")
        rec_log = tmp_path / f"recorder-{domain}.log"
        # the radio's writer matches the recorder's reader in another process, so only the recorder can
        # tell that the latched state arrived (a fixed 0.3 s wait failed once on a loaded machine)
        assert wait_for(lambda: "first message on /radio/state" in rec_log.read_text(), 30.0, spin=spin), \
            rec_log.read_text()
        assert wait_for(lambda: pub_cfg.get_subscription_count() > 0, 20.0, spin=spin)
        change_ns = time.time_ns()
        pub_cfg.publish(RadioConfig(range_m=0.5, loss_prob=-1.0, latency_s=float("nan"), jitter_s=0.02))
        assert wait_for(lambda: len(seen) == 2, 20.0, spin=spin)
        time.sleep(0.3)
        rc = stop(proc, signal.SIGINT, log)
        assert rc == 0, (tmp_path / f"recorder-{domain}.log").read_text()
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        if log is not None:
            log.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        radio.send_signal(signal.SIGINT)
        try:
            radio.wait(timeout=20)
        finally:
            if radio.poll() is None:
                radio.kill()
                radio.wait(timeout=5)
            radio_log.close()
    rows = list(bagio.read_bag(out, ["/radio/state"]))
    assert [(m.range_m, m.loss_prob, m.latency_s, m.jitter_s) for _, _, m in rows] == [(0.8, 0.2, 0.01, 0.0),
                                                                                      (0.5, 0.2, 0.01, 0.02)]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, _, m in rows]
    assert stamps[0] < start_ns <= change_ns <= stamps[1]  # the start state was stamped before the recorder ran
    assert rows[0][1] >= start_ns  # ... and received after it started: latched
    states = rundata.radio_states(out, t0_ns=start_ns)  # the time series of the model in effect
    np.testing.assert_array_equal(states.range_m, [0.8, 0.5])
    np.testing.assert_array_equal(states.jitter_s, [0.0, 0.02])
    assert states.t[0] < 0.0 < states.t[1]
    np.testing.assert_array_equal(states.range_at([0.0, states.t[1]]), [0.8, 0.5])
    meta = (out / "metadata.yaml").read_text()
    assert "/radio/state" in meta and "transient_local" in meta


@pytest.mark.parametrize("extra, exists, message", [
    ((), True, "exists"),
    (("-p", "compression:=gzip"), False, "parameter compression: expected one of zstd, lz4, none, got 'gzip'"),
], ids=["existing-output", "bad-compression"])
def test_recorder_refuses_a_bad_setup(tmp_path, extra, exists, message):
    if exists:
        (tmp_path / "bag").mkdir()
    env = dict(os.environ)
    res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.recorder_node", "--ros-args", "-p",
                          f"output:={tmp_path / 'bag'}", *extra], env=env, capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert (tmp_path / "bag").exists() is exists  # nothing created on a bad parameter
