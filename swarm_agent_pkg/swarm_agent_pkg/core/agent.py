"""One robot's agent, ROS-free: its per-cycle logic, driven by whoever has the inputs.

``Agent`` holds what an agent knows (its pose filter, the neighbours it heard, the goal) and
the tasks it runs. The agent node converts messages into its calls; offline studies, tests and
benchmarks drive the same object.

- ``odometry(pose, t)`` and ``fix(pose, cov, t)`` feed the pose filter (``pose_filter``).
- ``receive(packet, now)`` checks a neighbour's packet against the tasks' blocks and files it
  in the neighbour table; a bad one raises ``PacketError`` and is counted.
- ``step(now)`` is one control cycle: expire silent neighbours; without an absolute fix yet,
  nothing (the robot stays still, says nothing: None). Else every task steps its estimators
  over the neighbours heard within ``edge_hold``, the formation task's law gives the velocity
  of the controlled point (none without a goal), avoidance (5.42-5.43) bends it away from the
  neighbours, and it becomes the robot's command: ``(v, omega)`` of an e-puck through the
  off-axis transform and the wheel limits, or ``(vx, vy)`` of a point robot. Every
  ``broadcast_every``-th cycle (staggered by robot id) the result carries the packet to send.

A **task** (``FormationTask`` today) names its packet blocks, takes the blocks of received
packets (``receive``), steps its estimators and gives its estimate and its control term
(``step``), and writes its blocks into the outgoing packet (``blocks``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import avoidance, formation, motion
from swarm_agent_pkg.core.control import CONTROLLERS, commanded_velocity
from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState
from swarm_agent_pkg.core.packets import (
    NeighborTable,
    PacketError,
    Received,
    ledger_entry,
    pack_blocks,
    pack_ledger,
    unpack_blocks,
)
from swarm_agent_pkg.core.pose_filter import PoseFilter
from swarm_agent_pkg.core.weights import EDGE_SCHEMES, edge_weights
from swarm_common.validate import CoreValueError

__all__ = [
    "DISTANCE_SCHEMES",
    "ESTIMATORS",
    "EXCHANGES",
    "ROBOT_MODELS",
    "Agent",
    "AgentConfig",
    "Cycle",
    "CycleResult",
    "FormationTask",
    "Goal",
    "InPacket",
    "OutPacket",
]

FloatArray = npt.NDArray[np.float64]

ESTIMATORS = ("PI", "P", "central")
DISTANCE_SCHEMES = ("distance", "inverse_distance")
EXCHANGES = ("ledger", "plain")
ROBOT_MODELS = ("epuck", "point")


@dataclass(frozen=True)
class AgentConfig:
    """An agent's settings (the agent node's parameters of the same names; SI units).

    ``broadcast_hz`` 0 means every cycle; ``edge_hold`` 0 means until the neighbour timeout.
    """

    robot_id: int = 0
    rate_hz: float = 2.5
    broadcast_hz: float = 0.0
    broadcast_stagger: bool = True
    estimator: str = "PI"
    gamma: float = 0.02
    a0: float = 0.23
    b0: float = 0.03
    exchange: str = "ledger"
    weight_scheme: str = "equal"
    neighbor_timeout: float = 2.0
    edge_hold: float = 0.0
    controller: str = "first_order"
    robot_model: str = "epuck"
    damping: float = 0.0
    zeta_gain: float = 0.0
    ref_offset: float = 0.035
    max_wheel_steps: float = 1000.0

    def __post_init__(self) -> None:
        for name, allowed in (("estimator", ESTIMATORS), ("exchange", EXCHANGES), ("weight_scheme", EDGE_SCHEMES),
                              ("controller", CONTROLLERS), ("robot_model", ROBOT_MODELS)):
            if getattr(self, name) not in allowed:
                raise CoreValueError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if not self.rate_hz > 0:
            raise CoreValueError(f"rate_hz: expected > 0, got {self.rate_hz!r}")

    @property
    def dt(self) -> float:
        """The control period (s)."""
        return 1.0 / self.rate_hz

    @property
    def broadcast_every(self) -> int:
        """Control cycles per broadcast."""
        return max(1, round(self.rate_hz / self.broadcast_hz)) if self.broadcast_hz > 0 else 1


@dataclass
class Tuning:
    """Settings that may change during a run (the node's dynamic parameters)."""

    avoidance: bool = True
    safe_dist: float = 0.2
    alpha_wt: float = 0.5
    lambda_diag: FloatArray = field(default_factory=lambda: np.full(5, 1e-3))


@dataclass(frozen=True)
class Goal:
    """The formation goal f* and its gains (SI); an empty ``lambda_diag`` means the tuning's."""

    f_star: FloatArray
    gamma_diag: FloatArray
    lambda_diag: FloatArray
    goal_id: int = 0


@dataclass(frozen=True)
class InPacket:
    """A neighbour's packet as the radio delivered it (``swarm_msgs/RadioPacket``'s fields)."""

    sender: int
    ref: tuple[float, float]
    degree: int
    names: Sequence[str]
    sizes: Sequence[int]
    data: Sequence[float]
    stamp: float | None = None  # when the sender sent it (s, its clock)


@dataclass(frozen=True)
class OutPacket:
    """This agent's broadcast: its controlled point, degree and the tasks' blocks."""

    seq: int
    ref: FloatArray
    degree: int
    names: list[str]
    sizes: list[int]
    data: list[float]


@dataclass(frozen=True)
class CycleResult:
    """One cycle's outputs.

    Attributes:
        command: ``(v, omega)`` (m/s, rad/s) of an e-puck, ``(vx, vy)`` (m/s) of a point robot.
        packet: the broadcast of this cycle, or None.
        f_hat: the formation estimate.
        pose: the pose estimate ``(x, y, theta)``; ``ref``: the controlled point.
        neighbors: neighbours currently held; ``rejected``: packets dropped so far.
        blocks: further estimate blocks ``(name, values)`` (radio latency percentiles, ...).
    """

    command: FloatArray
    packet: OutPacket | None
    f_hat: FloatArray
    pose: FloatArray
    ref: FloatArray
    neighbors: int
    rejected: int
    blocks: list[tuple[str, list[float]]]


class FormationTask:
    """Formation control by moment statistics (thesis Ch. 5): the PI / P consensus estimate of
    f = Ave(phi(p)) and the formation law named by ``controller``."""

    name = "formation"

    def __init__(self, cfg: AgentConfig) -> None:
        self.cfg = cfg
        self.est = ConsensusEstimator("P" if cfg.estimator == "P" else "PI", cfg.gamma, 5)
        self.state: EstimatorState | None = None
        self.ledger = cfg.exchange == "ledger"
        self.true_f: FloatArray | None = None  # estimator "central": perfect global knowledge
        self.vel = np.zeros(2)
        self.f_hat = np.zeros(5)
        # what-if studies (scripts/epuck_offline.py): replace the estimate the law is fed, or
        # the velocity it gives; None in the running stack
        self.estimate_hook: Callable[[FloatArray, Cycle], FloatArray] | None = None
        self.velocity_hook: Callable[[FloatArray, FloatArray, Cycle], FloatArray] | None = None

    @property
    def layout(self) -> list[tuple[str, int]]:
        return self.est.layout

    @property
    def ledger_size(self) -> int:
        return self.est.message_size if self.ledger else 0

    def receive(self, sender: int, blocks: dict[str, FloatArray], entry: FloatArray | None) -> None:
        if entry is not None and self.state is not None:
            self.state = self.est.reconcile(self.state, sender, entry)

    def step(self, ctx: Cycle) -> FloatArray | None:
        """Step the estimator; the velocity of the controlled point (None without a goal)."""
        r = formation.moments(ctx.ref)
        ctx.r = r
        nbrs = ctx.coupled
        if self.state is None:
            self.state = self.est.init(r)
        k = len(nbrs)
        msgs = np.array([p.message for p in nbrs]).reshape(k, self.est.message_size)
        nd = np.array([max(p.degree, 1) for p in nbrs], dtype=float)
        dist = np.hypot(*(np.array([p.ref for p in nbrs]).reshape(k, 2) - ctx.ref).T) \
            if self.cfg.weight_scheme in DISTANCE_SCHEMES else None
        base = edge_weights(self.cfg.weight_scheme, max(k, 1), nd, dist)
        self.state = self.est.step(self.state, r, msgs, self.cfg.a0 * base, ctx.dt,
                                   b=self.cfg.b0 * base if self.est.kind == "PI" else None,
                                   degree=k, neighbor_degrees=nd,
                                   neighbor_ids=[p.sender for p in nbrs] if self.ledger else None)
        y = self.est.output(self.state, r)
        if self.cfg.estimator == "central" and self.true_f is not None:
            y = self.true_f
        if self.estimate_hook is not None:
            y = self.estimate_hook(y, ctx)
        self.f_hat = y
        goal = ctx.goal
        if goal is None:
            return None
        lam = goal.lambda_diag if len(goal.lambda_diag) else ctx.tuning.lambda_diag
        vel = commanded_velocity(self.cfg.controller, ctx.ref, self.vel, y, np.asarray(goal.f_star),
                                 gamma_diag=np.asarray(goal.gamma_diag), lambda_diag=np.asarray(lam),
                                 dt=ctx.dt, damping=self.cfg.damping, zeta_gain=self.cfg.zeta_gain)
        self.vel = vel
        if self.velocity_hook is not None:
            vel = self.velocity_hook(vel, y, ctx)
        return vel

    def blocks(self, ctx: Cycle) -> list[tuple[str, object]]:
        assert self.state is not None and ctx.r is not None
        states = self.est.message(self.state, ctx.r)
        out: list[tuple[str, object]] = list(
            zip([n for n, _ in self.layout], np.split(states, len(self.layout)), strict=True))
        if self.ledger:
            peers = [p.sender for p in ctx.held]
            out += pack_ledger(peers, self.est.ledger_entries(self.state, peers))
        return out


@dataclass
class Cycle:
    """What a task (and a study's hook) sees of one cycle."""

    now: float
    dt: float
    pose: FloatArray
    ref: FloatArray
    held: list[Received]  # every neighbour still in the table
    coupled: list[Received]  # those heard within edge_hold (estimators couple over these)
    goal: Goal | None
    tuning: Tuning
    r: FloatArray | None = None


class Agent:
    """One robot's agent: the module docstring. ``tasks`` default to ``[FormationTask]``."""

    def __init__(self, cfg: AgentConfig, tuning: Tuning | None = None) -> None:
        self.cfg = cfg
        self.tuning = tuning or Tuning()
        self.formation = FormationTask(cfg)
        self.tasks = [self.formation]
        self.pose = PoseFilter()
        self.have_fix = False
        self.neighbors = NeighborTable(cfg.neighbor_timeout)
        self.goal: Goal | None = None
        self.point = cfg.robot_model == "point"
        self.h = 0.0 if self.point else cfg.ref_offset
        self.drive = motion.DiffDrive(max_steps_per_s=cfg.max_wheel_steps)
        self.edge_hold = cfg.edge_hold if cfg.edge_hold > 0 else math.inf
        self.broadcast_every = cfg.broadcast_every
        self.broadcast_phase = cfg.robot_id % self.broadcast_every if cfg.broadcast_stagger else 0
        self.cycle = 0
        self.seq = 0
        self.rejected = 0
        self.last_tick: float | None = None
        self.latency: list[float] = []  # recent radio latencies (s): sender stamp to receipt
        self.latency_pct: list[float] | None = None
        self.exact_pose: FloatArray | None = None  # set by locate(): perfect localization

    def locate(self, pose: object) -> None:
        """Perfect localization (offline studies): this pose, exactly, instead of the filter's."""
        self.exact_pose = np.array(pose, dtype=float).reshape(3)
        self.have_fix = True

    # -- inputs ---------------------------------------------------------------------------
    def odometry(self, pose: object, t: float | None = None) -> None:
        """A dead-reckoning pose ``(x, y, theta)`` in the odometry frame, stamped ``t``."""
        self.pose.predict_odom(pose, t)

    def fix(self, pose: object, cov: object, t: float | None = None) -> None:
        """An absolute pose fix with its 3 x 3 covariance (raises ``CoreValueError`` if unusable)."""
        self.pose.update_fix(pose, cov, t)
        self.have_fix = True

    def set_goal(self, goal: Goal) -> None:
        self.goal = goal

    def set_true_statistics(self, poses: object) -> None:
        """Estimator ``central``: the true f from every active robot's pose ``(N, 3)``."""
        self.formation.true_f = formation.statistics(self.controlled_point(np.asarray(poses, dtype=float)))

    def controlled_point(self, pose: FloatArray) -> FloatArray:
        """The e-puck's reference point h ahead of the axle; a point robot's position."""
        return np.asarray(pose)[..., :2].copy() if self.point else motion.reference_point(pose, offset=self.h)

    def receive(self, pkt: InPacket, now: float) -> bool:
        """File a neighbour's packet; False for this agent's own. Raises ``PacketError``."""
        if pkt.sender == self.cfg.robot_id:
            return False
        task = self.formation
        try:
            size = task.ledger_size
            blocks = unpack_blocks(pkt.names, pkt.sizes, pkt.data, task.layout, ledger_size=size)
            entry = ledger_entry(blocks, self.cfg.robot_id, size) if task.ledger else None
            ref = np.array(pkt.ref, dtype=float)
            if not np.all(np.isfinite(ref)):
                raise PacketError("x/y: expected finite reference-point coordinates")
        except PacketError:
            self.rejected += 1
            raise
        self.neighbors.update(Received(sender=int(pkt.sender), t=now, ref=ref, degree=int(pkt.degree),
                                       blocks=blocks, entry=entry,
                                       message=np.concatenate([blocks[n] for n, _ in task.layout])))
        task.receive(int(pkt.sender), blocks, entry)
        if pkt.stamp is not None:
            self.latency.append(now - pkt.stamp)
            del self.latency[:-500]
        return True

    # -- the cycle ------------------------------------------------------------------------
    def step(self, now: float) -> CycleResult | None:
        """One control cycle at time ``now`` (s); None while there is no absolute fix yet."""
        # the time that really passed: a starved process (or a clock that jumps) skips cycles,
        # and the estimator and the second-order controller must integrate the true interval
        dt = self.cfg.dt if self.last_tick is None else min(max(now - self.last_tick, 1e-6), 5.0 * self.cfg.dt)
        self.last_tick = now
        self.neighbors.expire(now)
        if not self.have_fix:
            return None
        pose = self.exact_pose.copy() if self.exact_pose is not None else self.pose.pose()
        ref = self.controlled_point(pose)
        held = self.neighbors.current()
        # couple only over edges heard from recently: integrating a flux against a packet held
        # until the timeout, after the link broke, is flux the other end never computes
        ctx = Cycle(now=now, dt=dt, pose=pose, ref=ref, held=held,
                     coupled=[p for p in held if now - p.t <= self.edge_hold], goal=self.goal, tuning=self.tuning)
        vel = self.formation.step(ctx)
        command = np.zeros(2)
        if vel is not None:
            if self.tuning.avoidance and held:
                cfg = avoidance.AvoidanceConfig(safe_dist=self.tuning.safe_dist, alpha_wt=self.tuning.alpha_wt)
                vel, _ = avoidance.avoid(ref, vel, np.array([p.ref for p in held]), config=cfg)
            if self.point:
                command = np.array([float(vel[0]), float(vel[1])])
            else:
                v, w = motion.reference_velocity_to_unicycle(float(pose[2]), vel, offset=self.h)
                v, w = motion.saturate_unicycle(v, w, drive=self.drive)
                command = np.array([float(v), float(w)])
        self.cycle += 1
        packet = None
        if (self.cycle - 1 - self.broadcast_phase) % self.broadcast_every == 0:
            blocks = [b for task in self.tasks for b in task.blocks(ctx)]
            names, sizes, data = pack_blocks(blocks)
            packet = OutPacket(seq=self.seq, ref=ref, degree=len(ctx.coupled), names=names, sizes=sizes, data=data)
            self.seq += 1
        extra: list[tuple[str, list[float]]] = []
        if self.latency:
            if self.latency_pct is None or self.cycle % 10 == 0:  # a 500-sample percentile: once a second
                self.latency_pct = [float(v) for v in np.percentile(self.latency, [50, 99])]
            extra.append(("rx_latency_p50_p99", self.latency_pct))
        return CycleResult(command=command, packet=packet, f_hat=self.formation.f_hat, pose=pose, ref=ref,
                           neighbors=len(held), rejected=self.rejected, blocks=extra)
