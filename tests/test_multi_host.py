"""One run over two machines: two network namespaces joined by a veth pair stand in for them
(made and removed here; the tests skip, saying why, without the rights). The base runs in one,
``swarm join`` in the other, real processes over the real network stack (issue 22)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ground_truth import packets
from tun_link import TunLink

from swarm_sim_pkg import bagio, rundata

ROOT = Path(__file__).resolve().parents[1]
# e2e_epuck.yaml cut to 20 s with no events: up to its first event (50 s) the shared end-to-end
# run (tests/conftest.py) is this scenario's single-host run with the same seed
SCENARIO = ROOT / "tests" / "data" / "e2e_remote.yaml"
LOSSY = ROOT / "tests" / "data" / "e2e_remote_lossy.yaml"  # the same, 6 s


@dataclass(frozen=True)
class Hosts:
    base_ns: str
    remote_ns: str
    base_ip: str
    remote_ip: str
    base_if: str
    remote_if: str


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    """Two namespaces ("machines") on a veth pair, 10.<n>.0.1 and .2, multicast routed over it."""
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("needs root and iproute2 ('ip') to make network namespaces")
    tag = f"{os.getpid() % 10000}"
    h = Hosts(f"swb{tag}", f"swr{tag}", f"10.{200 + os.getpid() % 50}.0.1", f"10.{200 + os.getpid() % 50}.0.2",
              f"swb{tag}v", f"swr{tag}v")
    try:
        _ip("netns", "add", h.base_ns)
        _ip("netns", "add", h.remote_ns)
        _ip("link", "add", h.base_if, "type", "veth", "peer", "name", h.remote_if)
        for ns, itf, addr in ((h.base_ns, h.base_if, h.base_ip), (h.remote_ns, h.remote_if, h.remote_ip)):
            _ip("link", "set", itf, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", itf)
            _ip("-n", ns, "link", "set", itf, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", itf)
    except (subprocess.CalledProcessError, OSError) as exc:
        for ns in (h.base_ns, h.remote_ns):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        pytest.skip(f"cannot make network namespaces here: {getattr(exc, 'stderr', b'') or exc}")
    try:
        yield h
    finally:
        for ns in (h.base_ns, h.remote_ns):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def in_ns(ns: str, *cmd: str, log: Path, **env_extra: str) -> subprocess.Popen[bytes]:
    """``cmd`` in namespace ``ns``, discovering the LAN as a stock ROS 2 process does (the test session's
    own processes keep to localhost)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", **env_extra)
    return subprocess.Popen(["ip", "netns", "exec", ns, *cmd], stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            env=env)


def base(h: Hosts, out: Path, seed: int, *extra: str) -> subprocess.Popen[bytes]:
    return in_ns(h.base_ns, sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--seed", str(seed),
                 "--out", str(out), "--no-plots", "--no-scene", "--quiet", "--join-timeout", "120", *extra,
                 log=out.parent / f"{out.name}.log")


def join(h: Hosts, join_file: Path, *extra: str, log: Path) -> subprocess.Popen[bytes]:
    return in_ns(h.remote_ns, sys.executable, "-m", "swarm_sim_pkg.tools.join", str(join_file), *extra, log=log)


def wait_file(path: Path, proc: subprocess.Popen[bytes], timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, f"the base ended early: {proc.returncode}"
        assert time.monotonic() < end, f"no {path} after {timeout:g} s"
        time.sleep(0.1)


def finish(proc: subprocess.Popen[bytes], timeout: float = 300.0) -> int:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        raise


def truth(out: Path) -> dict[int, np.ndarray]:
    """The bag's ground truth by its stamp (ns): x, y, theta of every robot."""
    t = rundata.load_run(out / "bag").truth
    assert t is not None
    return {round(float(ts) * 1e9): np.stack([t.x[i], t.y[i], t.theta[i]]) for i, ts in enumerate(t.t)}


FORGER = """
import sys, time, rclpy
from rosgraph_msgs.msg import Clock
from swarm_common import qos
from swarm_msgs.msg import RadioPacket
rclpy.init()
node = rclpy.create_node("stranger")
pubs = [node.create_publisher(RadioPacket, f"/epuck_{k}/radio/rx", qos.RADIO) for k in range(4)]
clock = []
node.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec), qos.COMMAND)
end = time.monotonic() + float(sys.argv[1])
said = False
while time.monotonic() < end:
    for k, p in enumerate(pubs):
        m = RadioPacket(sender=(k + 1) % 4, seq=10**6, x=5.0, y=5.0, degree=3)
        m.header.stamp = node.get_clock().now().to_msg()
        m.layout_names, m.layout_sizes, m.data = ["agent"], [3], [9.0, 9.0, 1.0]
        p.publish(m)
    rclpy.spin_once(node, timeout_sec=0.05)
    if clock and clock[-1] >= float(sys.argv[2]) and not said:
        said = True
        print("sim time", clock[-1], flush=True)
"""


@pytest.mark.slow
def test_remote_agents_join_over_static_peers_and_match_the_single_host_run(
        hosts: Hosts, tmp_path: Path, e2e_run: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    """Agents 2-3 in the other namespace, multicast off on the link, 5 ms delay on it (tc netem, or
    where the kernel has none a link carried in user space, tun_link.py): ``--peers`` on both
    sides discovers; a join file of another run and ids that are not remote are refused; a stranger
    publishing keyless packets on every agent's radio/rx is dropped and counted by every agent; up
    to the moment agent 3 is killed (at 12 s of sim time) the run is the single-host run of the same
    seed (the default radio, latency included; the shared end-to-end run is it), sample for sample;
    the kill does not stop it. Then, with 1 % of the link's packets lost as well, a short run still
    completes in lock step."""
    with contextlib.ExitStack() as stack:
        _remote_run(hosts, tmp_path, e2e_run, stack)


def _remote_run(h: Hosts, tmp_path: Path, e2e_run: tuple[Path, subprocess.CompletedProcess[str]],
                stack: contextlib.ExitStack) -> None:
    for ns, itf in ((h.base_ns, h.base_if), (h.remote_ns, h.remote_if)):
        _ip("-n", ns, "route", "del", "224.0.0.0/4", "dev", itf)
        _ip("-n", ns, "link", "set", itf, "multicast", "off")
    netem = subprocess.run(["ip", "netns", "exec", h.base_ns, "tc", "qdisc", "add", "dev", h.base_if, "root",
                            "netem", "delay", "5ms"], capture_output=True, text=True)
    link = None
    if netem.returncode != 0:  # this kernel has no sch_netem (seen: "Specified qdisc kind is unknown"):
        # the same delay (and then loss) on a link carried in user space instead of the veth pair
        print(f"tc netem unavailable ({netem.stderr.strip()}): a user-space link instead", file=sys.stderr)
        _ip("-n", h.base_ns, "link", "del", h.base_if)
        link = stack.enter_context(TunLink(((h.base_ns, h.base_if, h.base_ip), (h.remote_ns, h.remote_if,
                                                                               h.remote_ip)), delay=0.005, loss=0.0))
    out = tmp_path / "multi"
    single, _ = e2e_run
    seed = json.loads((single / "run.json").read_text())["seed"]
    b = base(h, out, seed, "--remote-agents", "2-3", "--peers", h.remote_ip)
    try:
        wait_file(out / "join.json", b)
        doc = json.loads((out / "join.json").read_text())
        assert doc["remote_ids"] == [2, 3] and h.base_ip in doc["base"]["addresses"]
        peers = ("--peers", h.base_ip)
        wrong = tmp_path / "other_run.json"
        wrong.write_text(json.dumps({**doc, "token": "0" * 32}))
        res = join(h, wrong, *peers, log=tmp_path / "wrong.log").wait(120)
        assert res == 2 and "the join file is of another run" in (tmp_path / "wrong.log").read_text()
        res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.join", str(out / "join.json"), "--ids", "1"],
                             capture_output=True, text=True, timeout=120)  # refused before any network
        assert res.returncode == 2 and "robot(s) 1 are not remote in this run" in res.stderr
        # the stranger also says when sim time passes 12 s (it hears /clock: nothing keeps it out)
        forger = in_ns(h.remote_ns, sys.executable, "-c", FORGER, "60", "12", log=tmp_path / "forger.log",
                       ROS_STATIC_PEERS=h.base_ip)
        remote = join(h, out / "join.json", *peers, "--agents-per-process", "1", "--log-dir",
                      str(tmp_path / "remote"), log=tmp_path / "join.log")
        end = time.monotonic() + 120
        while "sim time" not in (tmp_path / "forger.log").read_text():
            assert time.monotonic() < end and forger.poll() is None, (tmp_path / "forger.log").read_text()
            time.sleep(0.05)
        agent3 = subprocess.run(["pgrep", "-P", str(remote.pid), "-f", "__ns:=/epuck_3"], capture_output=True,
                                text=True).stdout.split()  # this join's own agent 3, no other test's
        assert agent3, (tmp_path / "join.log").read_text()
        os.kill(int(agent3[0]), signal.SIGKILL)
        assert finish(b) == 0, (out.parent / "multi.log").read_text()[-3000:]
        assert finish(remote, 60) == 0, (tmp_path / "join.log").read_text()
        forger.kill()
    finally:
        if b.poll() is None:
            b.kill()
    assert "agent_3 ended with code -9; the run goes on without it" in (tmp_path / "join.log").read_text()
    info = json.loads((out / "run.json").read_text())
    assert info["sim_time_reached_s"] >= 20.0
    # the same run as on one host, up to the kill, sample for sample at the instants both bags hold
    # (the ground truth is best effort: a bag may miss one). The agents take odometry reliably and
    # acknowledge it, and the simulator holds each /clock until they have (docs/multi-host.md):
    # before that, a lost best-effort odometry message to a remote agent once parted a run at 10.4 s.
    a, s = truth(out), truth(single)
    both = sorted(t for t in set(a) & set(s) if t <= 11_500_000_000)
    assert len(both) >= 100, (len(a), len(s), len(both))
    differ = [t / 1e9 for t in both if not np.array_equal(a[t], s[t])]
    assert not differ, f"{len(differ)} of {len(both)} instants differ from the single-host run, from {differ[0]} s"
    for k in range(4):
        est = [m for _, _, m in bagio.read_bag(out / "bag", topics=[f"/epuck_{k}/estimate"])][-1]
        blocks = dict(zip(est.layout_names, np.cumsum([0, *est.layout_sizes])[:-1], strict=True))
        forged = est.data[blocks["rx_forged"]]
        assert forged > 0 and est.rejected_packets >= forged, (k, forged, est.rejected_packets)
    # 1 % of the link's packets lost as well: the run still completes in lock step, every agent
    # broadcasting at every one of its broadcast instants (5 Hz) to the end
    if link is None:
        _ip("netns", "exec", h.base_ns, "tc", "qdisc", "change", "dev", h.base_if, "root", "netem", "delay", "5ms",
            "loss", "1%")
    else:
        link.loss, lost_before = 0.01, link.dropped
    out = tmp_path / "lossy"
    b = in_ns(h.base_ns, sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(LOSSY), "--seed", str(seed),
              "--out", str(out), "--no-plots", "--no-scene", "--quiet", "--join-timeout", "120",
              "--remote-agents", "2-3",
              "--peers", h.remote_ip, log=tmp_path / "lossy.log")
    try:
        wait_file(out / "join.json", b)
        remote = join(h, out / "join.json", *peers, log=tmp_path / "lossy_join.log")
        assert finish(b) == 0, (tmp_path / "lossy.log").read_text()[-3000:]
        assert finish(remote, 60) == 0, (tmp_path / "lossy_join.log").read_text()
    finally:
        if b.poll() is None:
            b.kill()
    if link is not None:
        print(f"user-space link, lossy run: {link.dropped - lost_before} packets lost", file=sys.stderr)
        assert link.dropped > lost_before  # it did lose some
    tx, _ = packets(out / "bag")
    for k in range(4):
        stamps = np.array([t for t, _ in tx[k]])
        assert stamps[-1] >= 5.5 and np.allclose(np.diff(stamps), 0.2, atol=1e-6), (k, stamps)
