"""Radio benchmarks (not tests): what one round of broadcasts costs the channel and the radio node.

A *round* is one broadcast by each of ``n`` agents (at 10 Hz, one round every 0.1 s); with an
infinite range it makes ``n (n - 1)`` copies. Run with
``./scripts/swarm exec nice python scripts/bench_radio.py [--sizes 8 32 64] [--parts channel node e2e]
[--out FILE]``; prints a JSON report (and writes it to ``FILE``). The radio model is the end-to-end
test scenario's: loss 0.2, latency 5 ms, half-normal jitter of std 2 ms, range inf.

* ``channel``: the ROS-free ``RadioChannel``: ``send`` for every sender, ``pop_due`` after each
  send and once at the end of the round (as the node calls them); us per round and per copy.
  The in-process parts count CPU time of this process (``wall_us_per_round`` beside it), which
  other load on the machine inflates less than wall time.
* ``node``: the radio node's tx callback in-process (validation, channel, publishing every copy to
  subscribers in another process), with latency and jitter 0 so that every copy is published inside
  the callback; plus ``take_us_per_packet``, what rclpy pays to deserialize one packet before the
  callback, and ``publish_floor_us_per_round``, the same number of bare ``publish(bytes)`` calls
  (the DDS writes, which no change to the radio can avoid). us per round and per copy.
* ``e2e``: the radio node in its own process on sim time; this process plays the simulator
  (``/clock`` every ``--clock-step`` = 50 ms of sim time paced to wall time, ground truth) and the
  agents (a burst of ``n`` packets at every 0.1 s of sim time, just after the ``/clock`` message,
  as agents on sim-time timers send) and receives the copies on raw (undeserialized)
  subscriptions on the EventsExecutor (all receivers up to 8 agents, the first 4 above: the
  others' topics have subscribers in this process that are never read, so the radio pays for
  every copy). ``--latency 0 --jitter 0`` leaves the overhead alone. Reports the radio
  process's CPU time per round and per copy, and the latency from publishing a packet to
  receiving a copy in wall time and in sim time (receipt clock minus stamp, what an agent
  measures), p50 / p99; ``received_fraction`` (copies received in the
  window over the expected ``(n - 1)(1 - loss)`` per probed receiver and round) falls below 1 when
  the radio falls behind. ``--profile DIR`` records the radio process with py-spy (raw stacks).

The code under test is whatever ``swarm_sim_pkg`` is first on ``PYTHONPATH``; the benchmark
only uses ``RadioChannel.send`` / ``pop_due`` / ``counters`` and ``RadioNode._on_truth`` /
``_on_tx`` / ``pub_rx``, so that it measures earlier versions too. The radio process spins on
the executor ``SWARM_EXECUTOR`` names (node_util; default the EventsExecutor).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm_common import cli

STEP = 0.05  # sim s per /clock message by default (the end-to-end scenario's sim.step)
ROUND = 0.1  # sim s between broadcasts (10 Hz)


@dataclass(frozen=True)
class Radio:
    """The radio model under test (half-normal jitter, range inf)."""

    loss: float = 0.2
    latency: float = 0.005
    jitter: float = 0.002

    def delay_ms_p50_p99(self) -> list[float]:
        """p50 / p99 of the model's delay alone (ms): latency plus half-normal jitter."""
        from scipy import stats

        return [1e3 * (self.latency + self.jitter * float(stats.halfnorm.ppf(q))) for q in (0.5, 0.99)]
def percentiles(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    p50, p99 = np.percentile(np.asarray(values), [50, 99])
    return float(p50), float(p99)


# -- channel ------------------------------------------------------------------------------------
def bench_channel(n: int, seconds: float, radio: Radio) -> dict[str, Any]:
    from swarm_sim_pkg.core.radio import RadioChannel, RadioModel

    model = RadioModel(math.inf, radio.loss, radio.latency, radio.jitter, jitter="normal")
    ch = RadioChannel(model, np.random.default_rng(1))
    pos = np.random.default_rng(2).uniform(-1.2, 1.2, (n, 2))
    send, pop = ch.send, ch.pop_due

    def one_round(r: int) -> None:
        t0 = r * ROUND
        for k in range(n):
            t = t0 + k * 1e-5
            send(t, k, r * n + k, pos)
            pop(t)
        pop(t0 + ROUND - 1e-6)

    for r in range(3):
        one_round(r)
    c0 = ch.counters
    rounds, r = 0, 3
    start, cpu = time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds or rounds < 5:
        one_round(r)
        r += 1
        rounds += 1
    el, cpu = time.perf_counter() - start, time.process_time() - cpu
    c1 = ch.counters
    copies = (c1.copies - c0.copies) / rounds
    us = cpu / rounds * 1e6
    return {"n": n, "rounds": rounds, "copies_per_round": copies,
            "delivered_per_round": (c1.delivered - c0.delivered) / rounds,
            "us_per_round": us, "us_per_copy": us / copies, "wall_us_per_round": el / rounds * 1e6}


# -- ROS helpers --------------------------------------------------------------------------------
def ros_env(domain: int) -> dict[str, str]:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def packet(sender: int, seq: int, stamp_s: float = 0.0) -> Any:
    from swarm_msgs.msg import RadioPacket

    p = RadioPacket()
    sec = math.floor(stamp_s)
    p.header.stamp.sec, p.header.stamp.nanosec = sec, round((stamp_s - sec) * 1e9)
    p.sender, p.seq, p.x, p.y, p.degree = sender, seq, 0.1 * sender, -0.1, 3
    p.layout_names, p.layout_sizes = ["z", "w"], [5, 5]
    p.data = [0.01 * i + sender for i in range(10)]
    return p


def truth(n: int) -> Any:
    from swarm_msgs.msg import SwarmState

    pos = np.random.default_rng(2).uniform(-1.2, 1.2, (n, 2))
    gt = SwarmState()
    gt.ids = list(range(n))
    gt.active = [True] * n
    gt.x, gt.y, gt.theta = [float(v) for v in pos[:, 0]], [float(v) for v in pos[:, 1]], [0.0] * n
    return gt


def sink_main(n: int, skip: int) -> int:
    """Child process: subscribe /epuck_<k>/radio/rx for k >= skip and never read them (until stdin closes)."""
    import rclpy

    from swarm_common import qos
    from swarm_msgs.msg import RadioPacket

    rclpy.init()
    node = rclpy.create_node("radio_bench_sink")
    subs = [node.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx", lambda m: None, qos.RADIO)
            for k in range(skip, n)]
    sys.stdin.read()
    del subs
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def wait_for(cond: Any, timeout: float, what: str, spin: Any = None) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise RuntimeError(f"timed out waiting for {what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# -- node, in-process -------------------------------------------------------------------------------
def bench_node(sizes: list[int], seconds: float, domain: int, radio: Radio) -> list[dict[str, Any]]:
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message

    from swarm_msgs.msg import RadioPacket
    from swarm_sim_pkg.radio_node import RadioNode

    os.environ.update(ros_env(domain))
    out = []
    rclpy.init()
    try:
        for n in sizes:
            sink = subprocess.Popen([sys.executable, __file__, "--sink", str(n), "0"], stdin=subprocess.PIPE,
                                    env=ros_env(domain))
            node = RadioNode(parameter_overrides=[
                Parameter("loss", value=radio.loss), Parameter("latency", value=0.0), Parameter("jitter", value=0.0),
                Parameter("seed", value=1)])
            try:
                node._on_truth(truth(n))
                wait_for(lambda n=n, node=node: all(
                    node.count_subscribers(f"/epuck_{k}/radio/rx") > 0 for k in range(n)), 30.0, "the sink")
                time.sleep(0.5)
                pkts = [packet(k, 0) for k in range(n)]
                on_tx = node._on_tx
                for k in range(n):
                    on_tx(k, pkts[k])
                c0, d0 = node.channel.counters, node.delivered
                rounds, start, cpu = 0, time.perf_counter(), time.process_time()
                while time.perf_counter() - start < seconds or rounds < 5:
                    for k in range(n):
                        on_tx(k, pkts[k])
                    rounds += 1
                el, cpu = time.perf_counter() - start, time.process_time() - cpu
                c1 = node.channel.counters
                copies = (c1.copies - c0.copies) / rounds
                published = (node.delivered - d0) / rounds
                raw = serialize_message(pkts[0])
                m, t0 = 2000, time.process_time()
                for _ in range(m):
                    deserialize_message(raw, RadioPacket)
                take = (time.process_time() - t0) / m * 1e6
                # the floor: the DDS writes alone, the same number per round, serialized once
                pubs = [node.pub_rx[k] for k in range(n)]
                m = max(int(published) * 5, 200)
                t0 = time.process_time()
                for j in range(m):
                    pubs[j % n].publish(raw)
                floor = (time.process_time() - t0) / m * 1e6
                us = cpu / rounds * 1e6
                out.append({"n": n, "rounds": rounds, "copies_per_round": copies, "published_per_round": published,
                            "us_per_round": us, "us_per_copy": us / copies, "wall_us_per_round": el / rounds * 1e6,
                            "publish_floor_us_per_round": floor * published, "publish_us_per_copy": floor,
                            "take_us_per_packet": take, "bytes_per_packet": len(raw)})
                print(f"[bench_radio] node {json.dumps(out[-1])}", file=sys.stderr, flush=True)
            finally:
                node.destroy_node()
                assert sink.stdin is not None
                sink.stdin.close()
                sink.wait(timeout=30)
    finally:
        rclpy.try_shutdown()
    return out


# -- end to end, two processes ----------------------------------------------------------------------
def unpack_ids(raw: bytes) -> tuple[int, int, int, int]:
    """(stamp sec, stamp nanosec, sender, seq) of a serialized RadioPacket whose frame_id is empty.

    CDR little endian after the 4-byte encapsulation header: stamp (int32, uint32), frame_id
    (uint32 length 1, NUL, 3 bytes of padding), sender, seq (uint32). Checked in ``bench_e2e``.
    """
    sec, nsec = struct.unpack_from("<iI", raw, 4)
    sender, seq = struct.unpack_from("<II", raw, 20)
    return sec, nsec, sender, seq


def bench_e2e(n: int, seconds: float, domain: int, radio: Radio, *, profile: Path | None = None,
              radio_params: tuple[str, ...] = (), radio_env: dict[str, str] | None = None,
              step: float = STEP) -> dict[str, Any]:
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from swarm_common import qos
    from swarm_msgs.msg import RadioPacket, RadioStats, SwarmState

    os.environ.update(ros_env(domain))
    probed = list(range(n)) if n <= 8 else list(range(4))
    log = open(os.environ.get("BENCH_RADIO_LOG", os.devnull), "w")  # noqa: SIM115
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarm_sim_pkg.radio_node", "--ros-args", "-p", "use_sim_time:=true",
         "-p", f"loss:={radio.loss}", "-p", f"latency:={radio.latency}", "-p", f"jitter:={radio.jitter}",
         "-p", "seed:=1", *(a for kv in radio_params for a in ("-p", kv))],
        env={**ros_env(domain), **(radio_env or {})}, stdout=log, stderr=log)
    spy = None
    rclpy.init()
    try:
        world = rclpy.create_node("radio_bench_world")
        sink = rclpy.create_node("radio_bench_sink")  # never spun
        pub_clock = world.create_publisher(Clock, "/clock", qos.COMMAND)
        pub_gt = world.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
        tx = [world.create_publisher(RadioPacket, f"/epuck_{k}/radio/tx", qos.RADIO) for k in range(n)]
        stats: list[RadioStats] = []
        world.create_subscription(RadioStats, "/radio/stats", stats.append, qos.COMMAND)
        sent_wall: dict[tuple[int, int], float] = {}
        lat_wall: list[float] = []
        lat_sim: list[float] = []
        state = {"sim": 0.0, "record": False, "received": 0}

        def on_rx(raw: bytes) -> None:  # raw CDR: no deserialization on the measuring side
            w = time.monotonic()
            sec, nsec, sender, seq = unpack_ids(raw)
            t0 = sent_wall.get((sender, seq))
            if t0 is None or not state["record"]:
                return
            state["received"] += 1
            lat_wall.append(w - t0)
            lat_sim.append(state["sim"] - (sec + nsec * 1e-9))

        subs = [world.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx", on_rx, qos.RADIO, raw=True)
                for k in probed]
        subs += [sink.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx", lambda m: None, qos.RADIO, raw=True)
                 for k in range(n) if k not in probed]
        try:
            from rclpy.experimental import EventsExecutor

            ex: Any = EventsExecutor()
        except ImportError:
            ex = SingleThreadedExecutor()
        ex.add_node(world)
        gt = truth(n)
        pkts = [packet(k, 0) for k in range(n)]
        if unpack_ids(serialize_message(packet(5, 7, 3.25))) != (3, 250_000_000, 5, 7):
            raise RuntimeError("unpack_ids does not read this RadioPacket layout")
        tick = [0]

        def publish_tick(traffic: bool) -> None:
            k = tick[0]
            tick[0] += 1
            t = k * step
            state["sim"] = t
            sec = math.floor(t)
            pub_clock.publish(Clock(clock=Time(sec=sec, nanosec=round((t - sec) * 1e9))))
            pub_gt.publish(gt)
            if traffic and k % round(ROUND / step) == 0:
                seq = k // round(ROUND / step)
                raws = []
                for p in pkts:
                    p.seq = seq
                    p.header.stamp.sec, p.header.stamp.nanosec = sec, round((t - sec) * 1e9)
                    raws.append(serialize_message(p))
                for j, raw in enumerate(raws):
                    sent_wall[(j, seq)] = time.monotonic()
                    tx[j].publish(raw)

        def run(duration: float, traffic: bool) -> int:
            rounds = 0
            nxt = time.monotonic()
            end = nxt + duration
            while True:
                now = time.monotonic()
                if now >= end:
                    return rounds
                if now >= nxt:
                    before = tick[0]
                    publish_tick(traffic)
                    rounds += int(traffic and before % round(ROUND / step) == 0)
                    nxt += step
                    continue
                ex.spin_once(timeout_sec=min(nxt, end) - now)

        def linked() -> bool:
            return (all(p.get_subscription_count() > 0 for p in tx)
                    and all(world.count_publishers(f"/epuck_{k}/radio/rx") > 0 for k in range(n)))

        end = time.monotonic() + 60.0
        while not linked():
            if time.monotonic() > end or proc.poll() is not None:
                raise RuntimeError(f"the radio node did not link up (exit code {proc.poll()}, "
                                   f"{sum(p.get_subscription_count() > 0 for p in tx)} of {n} tx topics read)")
            run(0.2, traffic=False)
        run(1.0, traffic=True)  # warm-up
        if profile is not None:
            profile.mkdir(parents=True, exist_ok=True)
            spy = subprocess.Popen(["py-spy", "record", "--pid", str(proc.pid), "--duration", str(int(seconds)),
                                    "--rate", "200", "--format", "raw", "--nonblocking",
                                    "-o", str(profile / f"radio_e2e_n{n}.txt")],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        state["record"] = True
        c0 = cpu_seconds(proc.pid)
        rounds = run(seconds, traffic=True)
        c1 = cpu_seconds(proc.pid)
        sent_by_end = len(sent_wall)
        state["record"] = False
        run(1.5, traffic=False)  # drain and let /radio/stats catch up
        got = [s for s in stats if s.sent > 0]
        if spy is not None:
            spy.wait(timeout=seconds + 30)
        copies_per_round = n * (n - 1)
        cpu = c1 - c0
        p50, p99 = percentiles(lat_wall)
        s50, s99 = percentiles(lat_sim)
        want = rounds * len(probed) * (n - 1) * (1.0 - radio.loss)
        return {"n": n, "rounds": rounds, "copies_per_round": copies_per_round,
                "radio_cpu_ms_per_round": cpu / rounds * 1e3, "radio_cpu_us_per_copy": cpu / rounds / copies_per_round
                * 1e6, "radio_core_share": cpu / seconds,
                "latency_wall_ms_p50": p50 * 1e3, "latency_wall_ms_p99": p99 * 1e3,
                "latency_wall_ms_max": max(lat_wall, default=math.nan) * 1e3,
                "late_fraction_over_20ms": float(np.mean(np.asarray(lat_wall) > 0.02)) if lat_wall else math.nan,
                "latency_sim_ms_p50": s50 * 1e3, "latency_sim_ms_p99": s99 * 1e3,
                "probed_receivers": len(probed), "received_fraction": state["received"] / want if want else math.nan,
                "radio_sent": got[-1].sent if got else 0, "packets_published": sent_by_end,
                "model_delay_ms_p50_p99": radio.delay_ms_p50_p99()}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
        rclpy.try_shutdown()


def _main(argv: Any = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 32, 64])
    ap.add_argument("--parts", nargs="+", choices=["channel", "node", "e2e"], default=["channel", "node", "e2e"])
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window per size (e2e: wall s)")
    ap.add_argument("--domain", type=int, default=227, help="ROS_DOMAIN_ID of the node parts (<= 232)")
    ap.add_argument("--profile", type=Path, default=None, help="py-spy the e2e radio process into DIR")
    ap.add_argument("--clock-step", type=float, default=STEP, help="e2e: sim s per /clock message, a divisor of 0.1")
    ap.add_argument("--loss", type=float, default=Radio.loss)
    ap.add_argument("--latency", type=float, default=Radio.latency, help="s")
    ap.add_argument("--jitter", type=float, default=Radio.jitter, help="s, std of the half-normal jitter")
    ap.add_argument("--radio-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra ROS parameter of the e2e radio node (repeatable)")
    ap.add_argument("--radio-env", action="append", default=[], metavar="NAME=VALUE",
                    help="extra environment variable of the e2e radio process (repeatable)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--sink", type=int, nargs=2, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.sink is not None:
        return sink_main(*args.sink)
    radio = Radio(args.loss, args.latency, args.jitter)
    radio_env = dict(kv.split("=", 1) for kv in args.radio_env)
    report: dict[str, Any] = {"model": {**asdict(radio), "jitter_model": "normal", "range": "inf"},
                              "radio_params": args.radio_param, "radio_env": radio_env,
                              "executor": os.environ.get("SWARM_EXECUTOR", "events"), "clock_step_s": args.clock_step}
    if "channel" in args.parts:
        report["channel"] = []
        for n in args.sizes:
            report["channel"].append(bench_channel(n, min(args.seconds, 3.0), radio))
            print(f"[bench_radio] channel {json.dumps(report['channel'][-1])}", file=sys.stderr, flush=True)
    if "node" in args.parts:
        report["node"] = bench_node(args.sizes, min(args.seconds, 3.0), args.domain, radio)
    if "e2e" in args.parts:
        report["e2e"] = []
        for n in args.sizes:
            report["e2e"].append(bench_e2e(n, args.seconds, args.domain, radio, profile=args.profile,
                                           radio_params=tuple(args.radio_param), radio_env=radio_env,
                                           step=args.clock_step))
            print(f"[bench_radio] e2e {json.dumps(report['e2e'][-1])}", file=sys.stderr, flush=True)
    text = json.dumps(report, indent=2)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("bench_radio", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
