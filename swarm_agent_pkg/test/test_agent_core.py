"""The ROS-free agent (``core.agent.Agent``) on its own: inputs, cycle, packets, against
independent computations of what each cycle must give."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from swarm_agent_pkg.core import formation, motion
from swarm_agent_pkg.core.agent import PREDICT_CAP, Agent, AgentConfig, Goal, InPacket
from swarm_agent_pkg.core.estimators import ConsensusEstimator
from swarm_agent_pkg.core.packets import PacketError, pack_blocks, pack_ledger
from swarm_common.validate import CoreValueError

COV = np.diag([1e-4, 1e-4, 4e-4])


def packet(sender: int, est: ConsensusEstimator, states: np.ndarray, ref=(0.5, 0.0), peers=(), entries=None,
           ledger: bool = True, velocity=(0.0, 0.0), scale: float = 1.0) -> InPacket:
    blocks: list[tuple[str, object]] = [("agent", (*velocity, scale)), *
        zip([n for n, _ in est.layout], np.split(states, len(est.layout)), strict=True)]
    if ledger:
        blocks += pack_ledger(list(peers), np.zeros((len(peers), est.message_size)) if entries is None else entries)
    names, sizes, data = pack_blocks(blocks)
    return InPacket(sender=sender, ref=ref, degree=1, names=names, sizes=sizes, data=data, stamp=0.0)


def test_config_names_a_bad_setting() -> None:
    with pytest.raises(CoreValueError, match="controller: expected one of"):
        AgentConfig(controller="pid")
    with pytest.raises(CoreValueError, match="rate_hz"):
        AgentConfig(rate_hz=0.0)
    assert AgentConfig(rate_hz=10.0, broadcast_hz=2.5).broadcast_every == 4


def test_no_fix_no_cycle_output() -> None:
    a = Agent(AgentConfig(rate_hz=10.0))
    a.odometry([0.0, 0.0, 0.0], 0.0)
    assert a.step(0.1) is None
    a.fix([0.0, 0.0, 0.0], COV, 0.1)
    res = a.step(0.2)
    assert res is not None and np.all(res.command == 0.0)  # no goal yet: stand still
    assert res.packet is not None and res.packet.names == ["agent", "v", "w", "peers", "ledger"]


def test_first_cycle_command_is_the_formation_law_through_the_unicycle_transform() -> None:
    cfg = AgentConfig(rate_hz=10.0, gamma=0.6, a0=1.0, b0=0.5, controller="first_order")
    a = Agent(cfg)
    pose = np.array([0.2, -0.1, 0.4])
    a.fix(pose, COV, 0.0)
    goal = Goal(f_star=np.array([0.3, 0.0, 0.12, 0.0, 0.1]), gamma_diag=np.array([1.0, 1.0, 2.0, 2.0, 2.0]),
                lambda_diag=np.zeros(5))
    a.set_goal(goal)
    res = a.step(0.1)
    assert res is not None
    # alone, the estimate after one step: exact forgetting of the initial state towards phi(p)
    ref = motion.reference_point(pose, offset=cfg.ref_offset)
    est = ConsensusEstimator("PI", 0.6, 5)
    st = est.step(est.init(formation.moments(ref)), formation.moments(ref), np.zeros((0, 10)), np.ones(1), 0.1,
                  b=0.5 * np.ones(1), degree=0, neighbor_degrees=np.zeros(0))
    y = est.output(st, formation.moments(ref))
    np.testing.assert_allclose(res.f_hat, y)
    vel = formation.first_order_velocity(ref, y, goal.f_star, goal.gamma_diag, goal.lambda_diag)
    v, w = motion.saturate_unicycle(*motion.reference_velocity_to_unicycle(pose[2], vel, offset=cfg.ref_offset))
    np.testing.assert_allclose(res.command, [v, w])
    np.testing.assert_allclose(res.ref, ref)


def test_point_robot_commands_its_velocity() -> None:
    a = Agent(AgentConfig(rate_hz=10.0, robot_model="point"))
    a.fix([1.0, 0.0, 0.0], COV, 0.0)
    a.set_goal(Goal(f_star=np.array([0.0, 0.0, 0.5, 0.0, 0.5]), gamma_diag=np.array([1.0, 1.0, 0, 0, 0]),
                    lambda_diag=np.zeros(5)))
    res = a.step(0.1)
    assert res is not None and res.command[0] < 0 and res.command[1] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(res.ref, [1.0, 0.0])


def test_packets_are_checked_counted_and_expire() -> None:
    cfg = AgentConfig(robot_id=3, rate_hz=10.0, neighbor_timeout=0.5)
    a = Agent(cfg)
    est = a.formation.est
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    assert a.receive(packet(3, est, np.zeros(10)), 0.0) is False  # its own: ignored, not counted
    assert a.receive(packet(5, est, np.arange(10.0) * 0.01), 0.0)
    with pytest.raises(PacketError):
        a.receive(packet(6, est, np.array([math.nan] + [0.0] * 9)), 0.0)
    with pytest.raises(PacketError):
        a.receive(packet(7, est, np.zeros(10), ledger=False), 0.0)
    with pytest.raises(PacketError):
        a.receive(packet(8, est, np.zeros(10), ref=(math.inf, 0.0)), 0.0)
    assert a.rejected == 3 and len(a.neighbors) == 1
    res = a.step(0.1)
    assert res is not None and res.neighbors == 1 and res.rejected == 3
    assert res.packet is not None and res.packet.degree == 1
    assert res.packet.names[-2:] == ["peers", "ledger"] and res.packet.sizes[-2:] == [1, 10]
    assert a.step(0.7) is not None and len(a.neighbors) == 0  # silent for longer than the timeout


def test_broadcasts_are_staggered_by_robot_id() -> None:
    sent = {}
    for rid in (0, 1, 2, 3):
        a = Agent(AgentConfig(robot_id=rid, rate_hz=10.0, broadcast_hz=2.5))
        a.fix([0.0, 0.0, 0.0], COV, 0.0)
        sent[rid] = [k for k in range(12) if (res := a.step(0.1 * (k + 1))) is not None and res.packet is not None]
    assert sent == {0: [0, 4, 8], 1: [1, 5, 9], 2: [2, 6, 10], 3: [3, 7, 11]}


def test_a_network_of_agents_agrees_on_the_true_statistics() -> None:
    """Five static agents exchanging every cycle, all-to-all: every estimate converges to the
    true f of the reference points (closed form: the average of phi), within the PI
    estimator's steady-state bias (zero for static inputs)."""
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-1, 1, (5, 2)), rng.uniform(-math.pi, math.pi, 5)])
    agents = [Agent(AgentConfig(robot_id=i, rate_hz=10.0, gamma=0.1, a0=1.0, b0=0.5, neighbor_timeout=1.0))
              for i in range(5)]
    for a, p in zip(agents, poses, strict=True):
        a.fix(p, COV, 0.0)
    for k in range(600):
        t = 0.1 * (k + 1)
        out = [a.step(t) for a in agents]
        for i, res in enumerate(out):
            assert res is not None and res.packet is not None
            pk = res.packet
            msg = InPacket(sender=i, ref=(float(pk.ref[0]), float(pk.ref[1])), degree=pk.degree, names=pk.names,
                           sizes=pk.sizes, data=pk.data, stamp=t)
            for j, b in enumerate(agents):
                if j != i:
                    b.receive(msg, t)
    truth = formation.statistics(motion.reference_point(np.array([a.pose.pose() for a in agents]), offset=0.035))
    for a in agents:
        np.testing.assert_allclose(a.formation.f_hat, truth, atol=1e-6)


def test_rounds_use_the_packets_sent_before_the_cycle_whatever_came_first() -> None:
    """With ``rounds`` a cycle at t takes each neighbour's latest packet stamped before t: a
    network stepped in any interleaving of cycles and receipts gives, bit for bit, the
    synchronous iteration x(k + 1) = F(x(k)) that delivers every packet after all cycles
    (the reference run here); without ``rounds`` an early packet changes the result. The
    ledger entries of a packet reach the estimator once, in the cycle that uses it."""
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-1, 1, (4, 2)), rng.uniform(-math.pi, math.pi, 4)])

    def run(rounds: bool, early: bool) -> np.ndarray:
        agents = [Agent(AgentConfig(robot_id=i, rate_hz=10.0, gamma=0.1, a0=1.0, b0=0.5, neighbor_timeout=1.0,
                                    rounds=rounds)) for i in range(4)]
        for a, p in zip(agents, poses, strict=True):
            a.fix(p, COV, 0.0)
        for k in range(40):
            t = 0.1 * (k + 1)
            late = []
            for i, a in enumerate(agents):  # agent i's packet of t reaches the later agents before their cycle
                pk = a.step(t).packet
                msg = InPacket(sender=i, ref=(float(pk.ref[0]), float(pk.ref[1])), degree=pk.degree,
                               names=pk.names, sizes=pk.sizes, data=pk.data, stamp=t)
                for j, b in enumerate(agents):
                    if j > i and early:
                        b.receive(msg, t)
                    elif j != i:
                        late.append((b, msg))
            for b, msg in late:
                b.receive(msg, t)
        return np.array([a.formation.f_hat for a in agents])

    reference = run(rounds=False, early=False)
    assert np.array_equal(run(rounds=True, early=True), reference)
    assert np.array_equal(run(rounds=True, early=False), reference)
    assert not np.allclose(run(rounds=False, early=True), reference, atol=1e-9)


@pytest.mark.parametrize("radius", [0.07, 0.105])
def test_avoidance_turns_to_the_tangent_of_the_neighbours_disc(radius: float) -> None:
    """A neighbour's reference point 0.12 m straight ahead (the collision distance: full turn): the
    command keeps the formation law's speed and turns to the right-hand tangent of the disc of
    ``tuning.avoid_radius`` around it, ``beta - asin(radius / 0.12)`` (5.43, Fig. 5.11)."""
    cfg = AgentConfig(rate_hz=10.0, robot_model="point", gamma=0.6, a0=1.0, b0=0.5)
    goal = Goal(f_star=np.array([0.0, 0.0, 0.5, 0.0, 0.5]), gamma_diag=np.array([1.0, 1.0, 0, 0, 0]),
                lambda_diag=np.zeros(5))
    free = Agent(cfg)
    a = Agent(cfg)
    a.tuning.avoid_radius = radius
    a.tuning.avoid_hold = 0.0  # the thesis's rule alone (the hold: test_avoidance.py)
    est = ConsensusEstimator("PI", 0.6, 5)
    for agent in (free, a):
        agent.fix([1.0, 0.0, 0.0], COV, 0.0)
        agent.set_goal(goal)
    a.receive(packet(1, est, np.zeros(10), ref=(0.88, 0.0)), 0.05)
    free.receive(packet(1, est, np.zeros(10), ref=(5.0, 5.0)), 0.05)  # far away: no avoidance
    res, ref_res = a.step(0.1), free.step(0.1)
    assert res is not None and ref_res is not None
    v_free = ref_res.command
    assert v_free[0] < 0 and abs(v_free[1]) < 1e-9 * abs(v_free[0])  # towards the goal's centroid, along -x
    th0 = math.pi - math.asin(radius / 0.12)
    np.testing.assert_allclose(res.command, np.linalg.norm(v_free) * np.array([math.cos(th0), math.sin(th0)]),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("delay_aware", [True, False])
def test_the_agent_measures_packet_age_and_loss_and_scales_its_consensus_for_them(delay_aware: bool) -> None:
    """Packets 0.3 s old when the cycle after their receipt uses them, every other one missing:
    the estimate says so, and the formation consensus's edge gains are scaled by
    estimators.delay_scale for the delay worked out here."""
    cfg = AgentConfig(robot_id=0, rate_hz=10.0, broadcast_hz=2.5, a0=1.0, b0=0.5, neighbor_timeout=5.0,
                      delay_aware=delay_aware)
    a = Agent(cfg)
    est = a.formation.est
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    rng = np.random.default_rng(1)
    ages = []
    res = None
    for k in range(40):  # two neighbours (degree 1 each), seq 0, 2, 4, ...: half lost
        t = 0.4 * k
        for s in (1, 2):
            age = 0.3 + 0.05 * rng.random()  # at the cycle that uses it, 0.05 s after its receipt
            ages.append(age)
            base = packet(s, est, np.full(10, 0.01 * s))
            a.receive(InPacket(sender=s, ref=base.ref, degree=1, names=base.names, sizes=base.sizes, data=base.data,
                               stamp=t + 0.05 - age, seq=2 * k), t)
        for j in range(4):  # the cycles of this broadcast period: the first uses the packets
            res = a.step(t + 0.05 + 0.1 * j)
    res = a.step(16.05)  # the 161st cycle: a measurement (once a second) with every packet in
    assert res is not None
    blocks = dict(res.blocks)
    p50, p95 = np.percentile(ages, [50, 95])
    assert blocks["rx_age_p50_p95"] == pytest.approx([p50, p95])
    loss = 39 * 2 / (39 * 2 + 80)  # every packet after a sender's first follows one lost
    assert blocks["rx_loss"] == pytest.approx([loss])
    # the age beyond the one control period the sampled consensus has anyway, and the hold a
    # lost packet adds (one broadcast period each)
    delay = (p95 - 0.1) + 0.4 * loss / (1 - loss)
    lam_hi = 2 + 1  # own degree 2 + a neighbour's 1
    want = min(1.0, (math.pi / 4) / (1.0 * lam_hi * delay))  # 45 degrees of phase margin
    want = 1.25 ** math.floor(math.log(want) / math.log(1.25)) if want < 1 else 1.0
    assert blocks["gain_scale"] == pytest.approx([want if delay_aware else 1.0])
    assert (want < 1.0) and (blocks["gain_scale"][0] < 1.0) == delay_aware


def test_the_delay_scale_counts_the_neighbours_shared_on_a_complete_graph() -> None:
    """Four agents all-to-all, each neighbour's ledger listing the other three: the local bound on
    lambda_max is Das's d_i + d_j - |N_i & N_j| = 3 + 3 - 2 = 4 (the true 4), not 2 (n - 1) = 6."""
    a = Agent(AgentConfig(robot_id=0, rate_hz=10.0, broadcast_hz=2.5, a0=1.0, b0=0.5, neighbor_timeout=5.0))
    est = a.formation.est
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    res = None
    for k in range(10):
        for s in (1, 2, 3):
            base = packet(s, est, np.zeros(10), peers=[p for p in (0, 1, 2, 3) if p != s])
            a.receive(InPacket(sender=s, ref=base.ref, degree=3, names=base.names, sizes=base.sizes, data=base.data,
                               stamp=0.4 * k - 0.5, seq=k), 0.4 * k)
        for j in range(4):  # used by the cycle at their receipt: 0.5 s old
            res = a.step(0.4 * k + 0.1 * j)
    res = a.step(4.0)  # a measurement (once a second)
    assert res is not None
    k4 = np.ones((4, 4)) - np.eye(4)
    lam_max = float(np.linalg.eigvalsh(np.diag(k4.sum(1)) - k4)[-1])  # numpy: 4
    # every packet 0.5 s old, none lost: the delay beyond one control period is 0.4 s; 45 degrees
    # of margin, rounded down to a power of 1 / 1.25
    want = 1.25 ** math.floor(math.log((math.pi / 4) / (1.0 * lam_max * 0.4)) / math.log(1.25))
    assert dict(res.blocks)["rx_age_p50_p95"] == pytest.approx([0.5, 0.5])
    assert dict(res.blocks)["gain_scale"] == pytest.approx([want])
    pair = 1.25 ** math.floor(math.log((math.pi / 4) / (1.0 * 6.0 * 0.4)) / math.log(1.25))
    assert want > pair  # what the pair bound d_i + d_j = 6 would have given


def test_the_gain_scale_drops_at_once_and_rises_a_step_at_a_time_after_a_dwell() -> None:
    """One neighbour's packets, first 1.3 s old at use, then 0.2 s: the scale falls to what the old
    packets allow at the first measurement after them, and with young packets rises one step
    (x 1.25) per SCALE_DWELL consecutive measurements (once a second) that allow more, up to what
    they allow; it never passes it."""
    from swarm_agent_pkg.core.agent import SCALE_DWELL, SCALE_QUANTUM
    from swarm_agent_pkg.core.estimators import delay_scale

    a = Agent(AgentConfig(robot_id=0, rate_hz=10.0, broadcast_hz=10.0, a0=1.0, b0=0.5, neighbor_timeout=5.0))
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    scales = []
    for k in range(1400):
        t = 0.1 * k
        age = 1.3 if k < 100 else 0.2
        base = packet(1, a.formation.est, np.zeros(10))
        a.receive(InPacket(sender=1, ref=base.ref, degree=1, names=base.names, sizes=base.sizes, data=base.data,
                           stamp=t - age, seq=k), t)
        res = a.step(t)
        assert res is not None
        scales.append(dict(res.blocks)["gain_scale"][0])
    lam_hi = 1 + 1  # Das's bound for one neighbour of degree 1: d_i + d_j
    old, young = delay_scale(1.0, lam_hi, 1.3 - 0.1), delay_scale(1.0, lam_hi, 0.2 - 0.1)
    assert young == 1.0 and young / old > SCALE_QUANTUM ** 5  # room for several steps
    assert scales[50:100] == [old] * 50  # held while the packets are old
    rises = [i for i in range(101, len(scales)) if scales[i] > scales[i - 1]]
    np.testing.assert_allclose([scales[i] / scales[i - 1] for i in rises], SCALE_QUANTUM)  # a step each
    assert scales[-1] == young and max(scales) == young  # up to what the young packets allow, no further
    # the p95 of the last 500 ages stays at 1.3 s until 475 young ones are in (t = 57.5 s)...
    # ...and rises SCALE_DWELL = 10 measurements (10 s) after the first that allows more (t = 58 s)
    assert SCALE_DWELL == 10 and rises and rises[0] >= 580 + 90
    assert all(b - a_ >= 100 for a_, b in itertools.pairwise(rises))  # then a step per 10 s at most


def test_each_edge_takes_the_smaller_scale_of_its_ends_and_a_bad_scale_is_refused() -> None:
    """Two agents whose radios measured differently (scales 1 and 0.512) use the same gain on their
    edge: an agent steps exactly as it does when its own measurement gives the neighbour's scale.
    A packet whose scale is not in (0, 1] is dropped and counted."""
    def f_hat_after(own: float, theirs: float) -> np.ndarray:
        a = Agent(AgentConfig(robot_id=0, rate_hz=10.0, a0=1.0, b0=0.5))
        a.fix([0.0, 0.0, 0.0], COV, 0.0)
        a.set_goal(Goal(f_star=np.array([0.0, 0.0, 0.1, 0.0, 0.1]), gamma_diag=np.ones(5), lambda_diag=np.zeros(5)))
        a.receive(packet(1, a.formation.est, np.full(10, 0.3), scale=theirs), 0.05)
        a.radio_stats = [0.0, 0.0, 0.0, own]  # what its own radio measurement gave
        a.cycle = 1  # not a cycle that remeasures (once a second)
        a.step(0.1)
        return a.formation.f_hat

    np.testing.assert_array_equal(f_hat_after(1.0, 0.512), f_hat_after(0.512, 1.0))
    assert not np.allclose(f_hat_after(1.0, 0.512), f_hat_after(1.0, 1.0))
    from swarm_agent_pkg.core.agent import edge_scales
    a = Agent(AgentConfig(robot_id=0))
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(PacketError, match=r"agent: expected a gain scale in \(0, 1\]"):
            a.receive(packet(1, a.formation.est, np.zeros(10), scale=bad), 0.0)
    assert a.rejected == 3 and len(a.neighbors) == 0
    assert edge_scales(0.8, []).shape == (0,)


def _agent_with(predict: bool, packets: list[tuple[float, tuple[float, float], tuple[float, float]]],
                now: float) -> tuple[Agent, np.ndarray]:
    """A point agent at the origin driving +x, after neighbour 1's packets ``(stamp, ref, velocity)``
    (each received at its stamp), stepped every 0.1 s up to ``now``: the agent and its last command."""
    cfg = AgentConfig(rate_hz=10.0, robot_model="point", gamma=0.6, a0=1.0, b0=0.5, neighbor_timeout=1.0)
    a = Agent(cfg)
    a.tuning.avoid_predict, a.tuning.avoid_hold = predict, 0.0
    a.fix([0.0, 0.0, 0.0], COV, 0.0)
    a.set_goal(Goal(f_star=np.array([1.0, 0.0, 1.0, 0.0, 0.0]), gamma_diag=np.array([1.0, 1.0, 0, 0, 0]),
                    lambda_diag=np.zeros(5)))
    est = ConsensusEstimator("PI", 0.6, 5)
    for stamp, ref, vel in packets:
        base = packet(1, est, np.zeros(10), ref=ref, velocity=vel)
        a.receive(InPacket(sender=1, ref=ref, degree=1, names=base.names, sizes=base.sizes, data=base.data,
                           stamp=stamp), stamp)
    res = None
    for t in np.arange(0.1, now + 1e-9, 0.1):
        res = a.step(float(t))
    assert res is not None
    return a, res.command


def test_avoidance_steers_around_where_a_neighbour_is_now_and_where_a_silent_one_stopped() -> None:
    """A neighbour whose 0.6 s old packet puts it 0.5 m ahead, coming at 0.6 m/s: it is now 0.14 m
    ahead, and the agent turns as it would for the same packet sent from there at rest; without the
    prediction the packet's point is beyond safe_dist and nothing turns. A neighbour that falls
    silent stays an obstacle where it stopped (its point moved on by PREDICT_CAP of its velocity)."""
    stale = [(0.0, (0.5, 0.0), (-0.6, 0.0))]
    moved = _agent_with(True, stale, 0.6)[1]
    np.testing.assert_allclose(moved, _agent_with(True, [(0.0, (0.5 - 0.6 * 0.6, 0.0), (0.0, 0.0))], 0.6)[1],
                               atol=1e-12)
    assert moved[0] > 0.0 and moved[1] < -0.1 * moved[0]  # turned right
    assert _agent_with(False, stale, 0.6)[1][1] == 0.0
    np.testing.assert_allclose(_agent_with(True, [(0.0, (0.5, 0.0), (-0.1, 0.0))], 3.0)[0].neighbour_points([], 3.0),
                               [[0.5 - 0.1 * PREDICT_CAP, 0.0]])  # the prediction stops at the cap
    # silent: its last packet at t = 0 says 0.2 m ahead, coming at 0.05 m/s; timed out after 1 s
    a, cmd = _agent_with(True, [(0.0, (0.2, 0.0), (-0.05, 0.0))], 2.0)
    assert len(a.neighbors) == 0
    np.testing.assert_allclose(a.neighbour_points([], 2.0), [[0.2 - 0.05 * PREDICT_CAP, 0.0]])
    assert cmd[1] < 0.0  # still steered around
    b, cmd = _agent_with(False, [(0.0, (0.2, 0.0), (-0.05, 0.0))], 2.0)
    assert b.neighbour_points([], 2.0).shape == (0, 2) and cmd[1] == 0.0  # the thesis's agent forgot it
