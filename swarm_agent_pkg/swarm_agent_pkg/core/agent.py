"""One robot's agent, ROS-free: its per-cycle logic, driven by whoever has the inputs.

``Agent`` holds what an agent knows (its pose filter, the neighbours it heard, the goal) and
the tasks it runs. The agent node converts messages into its calls; offline studies, tests and
benchmarks drive the same object.

- ``odometry(pose, t)`` and ``fix(pose, cov, t)`` feed the pose filter (``pose_filter``).
- ``measure(kind, targets, ranges, bearings, t)`` files the sensor's target readings (localization).
- ``receive(packet, now)`` checks a neighbour's packet against the tasks' blocks and files it
  in the neighbour table; a bad one raises ``PacketError`` and is counted.
- ``step(now)`` is one control cycle: expire silent neighbours; without an absolute fix yet,
  nothing (the robot stays still, says nothing: None). Else it takes each neighbour's latest
  packet (with ``rounds``: the latest sent before ``now``, by the sender's stamp), gives the
  tasks those packets' ledger entries that they have not had yet, and every task steps its estimators
  over the neighbours heard within ``edge_hold``, the tasks' control terms add up to the
  velocity of the controlled point (formation's law, none without a goal; connectivity's
  (4.23) with its weight; a leader follows its velocity field instead), avoidance (5.42-5.43)
  bends it away from the neighbours, and it becomes the robot's command: ``(v, omega)`` of an e-puck through the
  off-axis transform and the wheel limits, or ``(vx, vy)`` of a point robot. Every
  ``broadcast_every``-th cycle (staggered by robot id) the result carries the packet to send.

Every packet begins with the agent's own block ``agent``: ``[vx, vy, gain_scale]``, the velocity
its controlled point was commanded this cycle (world frame, m/s, after avoidance and the wheel
limits) and the factor its radio measurements put on the formation consensus's edge gains
(``AgentConfig.delay_aware``); each edge takes the smaller of its two ends' factors, so both
ends of an edge use the same gain whatever each measured (the edge fluxes stay symmetric). Avoidance
(``Tuning.avoid_predict``) steers around where a neighbour is now: its packet's point moved on by
that velocity over the packet's age (sender stamp to now; at most ``PREDICT_CAP``). Under a slow,
lossy radio the packets used are up to a second or two old, and a robot crossing at 0.1 m/s is
then 0.1-0.2 m from where it said it was, as far as the avoidance reaches.

A **task** (``FormationTask``, ``ConnectivityTask``, ``LocalizationTask``, in ``core.tasks``) names its packet blocks
(``spec``: fixed blocks and, with the edge ledger, a ledger segment; every name carries the task's
prefix, empty for formation, ``conn.`` for connectivity, ``loc.`` for localization, so one packet
holds every task's blocks in task order), takes its part of a received packet (``receive``), steps
its estimators and
gives its control term (``step``; the agent adds the terms), writes its blocks into the
outgoing packet (``blocks``) and its estimate blocks into the result (``estimate``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import avoidance, connectivity, connectivity_auto, estimators, formation, localization, motion
from swarm_agent_pkg.core.control import CONTROLLERS
from swarm_agent_pkg.core.graph import local_lambda_max_bound
from swarm_agent_pkg.core.packets import (
    NeighborTable,
    PacketError,
    Received,
    ledger_entry,
    pack_blocks,
    unpack_layout,
)
from swarm_agent_pkg.core.pose_filter import PoseFilter, check_fix
from swarm_agent_pkg.core.signing import sign, verify
from swarm_agent_pkg.core.tasks import DISTANCE_SCHEMES, ConnectivityTask, Cycle, FormationTask, LocalizationTask, Task
from swarm_agent_pkg.core.weights import EDGE_SCHEMES
from swarm_common.validate import CoreValueError

__all__ = [
    "AGENT_BLOCK",
    "DISTANCE_SCHEMES",
    "ESTIMATORS",
    "EXCHANGES",
    "ROBOT_MODELS",
    "TASKS",
    "Agent",
    "AgentConfig",
    "ConnectivityTask",
    "Cycle",
    "CycleResult",
    "FormationTask",
    "Goal",
    "InPacket",
    "LocalizationTask",
    "OutPacket",
    "edge_scales",
]

FloatArray = npt.NDArray[np.float64]

ESTIMATORS = ("PI", "P", "central")
#: the agent's own packet block (module docstring): its controlled point's velocity, its gain scale
AGENT_BLOCK = ("agent", 3)
#: the longest age (s) a neighbour's point is moved on over: beyond it the velocity is a guess
PREDICT_CAP = 1.0
#: the formation consensus's gain scale (``Agent._radio_stats``): steps of this factor, and a rise
#: only after this many consecutive once-a-second measurements allowed it
SCALE_QUANTUM = 1.25
SCALE_DWELL = 10
EXCHANGES = ("ledger", "plain")
ROBOT_MODELS = ("epuck", "point")
TASKS = ("formation", "connectivity", "localization")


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
    tasks: tuple[str, ...] = ("formation",)
    # the connectivity task (core/connectivity.py): "auto" (the agent designs its own gains,
    # core/connectivity_auto.py, for swarms of at most conn_n_max, fast where lambda_max / lambda_2
    # <= conn_ratio), a gain set name or six gains (gamma, kp, ki, k1, k2, k3); the Gaussian
    # weights' radius (m) and the weight at it; the weight of the law (4.23) in the command
    # (m^2/s; 0: estimate only); the seed of x_i(0)
    conn_gains: str | tuple[float, ...] = "auto"
    conn_n_max: int = 0
    conn_ratio: float = 15.0
    conn_cap: bool = True  # with six gains: the consensus's edge-gain cap (a named set has its own)
    conn_radius: float = 0.0
    conn_epsilon: float = 0.01
    conn_control_gain: float = 0.0
    conn_lambda_target: float = 0.0  # > 0: (4.23)'s weight is conn_control_gain x max(0, 1 - lambda2^i / target)
    conn_seed: int = 0
    # a leader moves by x' = vx, y' = ay cos(kx x) (m/s, m/s, 1/m) instead of by the tasks' laws
    leader_velocity: tuple[float, ...] = ()
    # the localization task (core/localization.py), SI: fusion scheme and cost; the gain Gamma of
    # (6.10) (0: estimate only); the PI consensus (gamma, kp, ki); the number of sensors n; the
    # target ids; this robot's sensor (kind, [a0, a1, a2, alpha, range_max]); per target the
    # process noise [qxx, qxy, qyy] (m^2/s) and the known velocity [vx, vy] (m/s) of the Kalman
    # model; the range-only linearisation point ([] : the own estimate); the sensor's sample
    # period (s; 0: the control period); the blend weights (6.49) ([] : equal)
    loc_scheme: str = "onetime"
    loc_cost: str = "det"
    loc_gain: float = 0.0
    loc_consensus: tuple[float, ...] = (10.0, 10.0, 10.0)
    loc_n: int = 0
    loc_targets: tuple[int, ...] = ()
    loc_model_kind: str = "range_bearing"
    loc_model: tuple[float, ...] = ()
    loc_q: tuple[float, ...] = ()
    loc_target_velocity: tuple[float, ...] = ()
    loc_linearize: tuple[float, ...] = ()
    loc_sample_dt: float = 0.0
    loc_blend: tuple[float, ...] = ()
    loc_hold: float = 1.0  # a target's latest reading is used for this long (s), then none
    loc_max_speed: float = math.inf  # the task's velocity term is limited to this speed (m/s)
    # synchronous rounds: a cycle at t uses each neighbour's latest packet sent before t (its
    # stamp), and the camera fixes and target readings stamped before t, so what is stamped t
    # waits for the next cycle whether it came before this one or after; the same run then
    # gives the same result. Needs every stamp on one clock (sim time: the agent node turns it
    # on there)
    rounds: bool = False
    # the formation consensus's edge gains scaled down for the radio's measured delay
    # (estimators.delay_scale: the p95 packet age plus the hold that losses add, Das's bound
    # max_j (d_i + d_j - shared neighbours) on lambda_max, 45 degrees of phase margin); false: a0,
    # b0 as given whatever the radio does
    delay_aware: bool = True

    def __post_init__(self) -> None:
        for name, allowed in (("estimator", ESTIMATORS), ("exchange", EXCHANGES), ("weight_scheme", EDGE_SCHEMES),
                              ("controller", CONTROLLERS), ("robot_model", ROBOT_MODELS)):
            if getattr(self, name) not in allowed:
                raise CoreValueError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if not self.rate_hz > 0:
            raise CoreValueError(f"rate_hz: expected > 0, got {self.rate_hz!r}")
        if not self.tasks or len(set(self.tasks)) != len(self.tasks) or any(t not in TASKS for t in self.tasks):
            raise CoreValueError(f"tasks: expected distinct tasks of {', '.join(TASKS)}, got {list(self.tasks)!r}")
        if "connectivity" in self.tasks:
            if not (math.isfinite(self.conn_radius) and self.conn_radius > 0):
                raise CoreValueError(f"conn_radius: expected a radius > 0 (m) for the connectivity task, "
                                     f"got {self.conn_radius!r}")
            if not 0.0 < self.conn_epsilon < 1.0:
                raise CoreValueError(f"conn_epsilon: expected 0 < epsilon < 1, got {self.conn_epsilon!r}")
            if not self.conn_control_gain >= 0:
                raise CoreValueError(f"conn_control_gain: expected >= 0, got {self.conn_control_gain!r}")
            self.connectivity_iteration(0.0)  # raises on a bad set name, gains or design
        if "localization" in self.tasks:
            self.localization_fusion()  # raises on bad settings, naming the parameter
        if self.leader_velocity and len(self.leader_velocity) != 3:
            raise CoreValueError(f"leader_velocity: expected [] or [vx, ay, kx], got {list(self.leader_velocity)!r}")

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> AgentConfig:
        """The configuration from the agent node's parameter values (``agent_node``'s names; an
        unset array parameter as ``[]``, a missing one takes the field's default).

        The node and the scenario check (``swarm_sim_pkg.core.launch``) both build the config
        here, so a run is refused at load by the same checks that would stop its agents.

        Raises:
            CoreValueError: naming the parameter.
        """
        fields_ = {f.name: f for f in dataclasses.fields(cls)}
        kw: dict[str, Any] = {}
        floats = ("loc_consensus", "loc_model", "loc_q", "loc_target_velocity", "loc_linearize", "loc_blend")
        for name, value in params.items():
            if name not in fields_:
                continue
            f = fields_[name]
            if name == "tasks":
                kw[name] = tuple(str(v) for v in value)
            elif name == "loc_targets":
                kw[name] = tuple(int(v) for v in value)
            elif name in floats:
                kw[name] = tuple(float(v) for v in value)
            elif f.type in ("float", float):
                kw[name] = float(value)
            elif f.type in ("int", int):
                kw[name] = int(value)
            elif f.type in ("bool", bool):
                kw[name] = bool(value)
            elif f.type in ("str", str):
                kw[name] = str(value)
        gains = list(params.get("conn_gain_values") or [])
        kw["conn_gains"] = tuple(float(v) for v in gains) if gains else str(params.get("conn_gains", "auto"))
        leaders = [int(v) for v in params.get("leaders") or []]
        kw["leader_velocity"] = tuple(float(v) for v in params.get("leader_velocity") or []) \
            if int(params.get("robot_id", 0)) in leaders else ()
        kw["rounds"] = bool(params.get("use_sim_time", False))  # one clock for every agent: synchronous rounds
        return cls(**kw)

    def connectivity_iteration(
        self, x0: float
    ) -> connectivity.FixedPowerIteration | connectivity_auto.AutoPowerIteration:
        """The connectivity task's power iteration from ``x0``: with ``conn_gains`` "auto" one that
        designs its own gains at the exchange rate (``broadcast_hz`` when it is lower than
        ``rate_hz``), else one with the fixed gains of :meth:`connectivity_gains`."""
        if self.conn_gains == "auto":
            if isinstance(self.conn_n_max, bool) or not self.conn_n_max >= 2:
                raise CoreValueError(f"conn_n_max: expected the largest swarm size the agents assume (>= 2) for "
                                     f"conn_gains 'auto', got {self.conn_n_max!r}")
            if not connectivity_auto.RATIO_RANGE[0] <= self.conn_ratio <= connectivity_auto.RATIO_RANGE[1]:
                lo, hi = connectivity_auto.RATIO_RANGE
                raise CoreValueError(f"conn_ratio: expected lambda_max / lambda_2 in [{lo:g}, {hi:g}], "
                                     f"got {self.conn_ratio!r}")
            rate = self.rate_hz if self.broadcast_hz <= 0 else min(self.rate_hz, self.broadcast_hz)
            return connectivity_auto.AutoDesign(rate, int(self.conn_n_max), float(self.conn_ratio)).agent(x0)
        return connectivity.FixedPowerIteration(self.connectivity_gains(), x0)

    def connectivity_gains(self) -> connectivity.ConnectivityGains:
        """The connectivity task's fixed gains: a set of ``connectivity.GAIN_SETS`` or six values."""
        g = self.conn_gains
        if isinstance(g, str):
            if g not in connectivity.GAIN_SETS:
                raise CoreValueError(f"conn_gains: expected auto, one of {', '.join(connectivity.GAIN_SETS)} or six "
                                     f"gains (gamma, kp, ki, k1, k2, k3), got {g!r}")
            return connectivity.GAIN_SETS[g]
        if len(g) != 6:
            raise CoreValueError(f"conn_gains: expected six gains (gamma, kp, ki, k1, k2, k3), got {list(g)!r}")
        gamma, kp, ki, k1, k2, k3 = (float(v) for v in g)
        return connectivity.ConnectivityGains(gamma=gamma, kp=kp, ki=ki, k1=k1, k2=k2, k3=k3, cap=self.conn_cap)

    def localization_fusion(self) -> localization.Fusion:
        """The localization task's :class:`~swarm_agent_pkg.core.localization.Fusion` from the ``loc_*`` settings."""
        if not self.loc_targets or len(set(self.loc_targets)) != len(self.loc_targets):
            raise CoreValueError(f"loc_targets: expected distinct target ids, got {list(self.loc_targets)!r}")
        m = len(self.loc_targets)
        if isinstance(self.loc_n, bool) or not self.loc_n >= 1:
            raise CoreValueError(f"loc_n: expected the number of sensors (>= 1), got {self.loc_n!r}")
        for name, allowed in (("loc_scheme", localization.SCHEMES), ("loc_cost", localization.COSTS),
                              ("loc_model_kind", localization.MODEL_KINDS)):
            if getattr(self, name) not in allowed:
                raise CoreValueError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if len(self.loc_model) != 5:
            raise CoreValueError(f"loc_model: expected [a0, a1, a2, alpha, range_max] (m^2, m, 1, 1, m), "
                                 f"got {list(self.loc_model)!r}")
        a0, a1, a2, alpha, rmax = (float(v) for v in self.loc_model)
        model = localization.SensorModel(self.loc_model_kind, a0, a1, a2, alpha, rmax)  # type: ignore[arg-type]
        if len(self.loc_consensus) != 3:
            raise CoreValueError(f"loc_consensus: expected [gamma, kp, ki], got {list(self.loc_consensus)!r}")
        for name, arr, per in (("loc_q", self.loc_q, 3), ("loc_target_velocity", self.loc_target_velocity, 2)):
            if arr and len(arr) != per * m:
                raise CoreValueError(f"{name}: expected {per} values per target ({per * m}) or none, got {len(arr)}")
        if self.loc_linearize and len(self.loc_linearize) != 2:
            raise CoreValueError(f"loc_linearize: expected [] or [x, y], got {list(self.loc_linearize)!r}")
        if self.loc_blend and len(self.loc_blend) != m:
            raise CoreValueError(f"loc_blend: expected [] or one weight per target ({m}), got {list(self.loc_blend)!r}")
        if not (math.isfinite(self.loc_gain) and self.loc_gain >= 0):
            raise CoreValueError(f"loc_gain: expected a finite gain >= 0, got {self.loc_gain!r}")
        if not self.loc_sample_dt >= 0:
            raise CoreValueError(f"loc_sample_dt: expected >= 0 (s), got {self.loc_sample_dt!r}")
        if not self.loc_max_speed > 0:
            raise CoreValueError(f"loc_max_speed: expected a speed > 0 (m/s; inf: none), got {self.loc_max_speed!r}")
        if not (math.isfinite(self.loc_hold) and self.loc_hold > 0):
            raise CoreValueError(f"loc_hold: expected a time > 0 (s), got {self.loc_hold!r}")
        q = np.zeros(3 * m) if not self.loc_q else np.asarray(self.loc_q, dtype=float)
        u = np.zeros(2 * m) if not self.loc_target_velocity else np.asarray(self.loc_target_velocity, dtype=float)
        sample_dt = self.loc_sample_dt if self.loc_sample_dt > 0 else self.dt
        x_lin = (float(self.loc_linearize[0]), float(self.loc_linearize[1])) if self.loc_linearize else None
        trackers = []
        for j in range(m):
            qj = np.array([[q[3 * j], q[3 * j + 1]], [q[3 * j + 1], q[3 * j + 2]]])
            kb = (localization.KalmanBucy(int(self.loc_n), Q=qj, u_t=u[2 * j: 2 * j + 2], sample_dt=sample_dt)
                  if self.loc_scheme == "kalman" else None)
            trackers.append(localization.Tracker(model, int(self.loc_n), self.loc_scheme, kb, x_lin))  # type: ignore[arg-type]
        gamma, kp, ki = (float(v) for v in self.loc_consensus)
        if self.loc_blend:
            localization.blend(np.zeros((m, 2)), [float(v) for v in self.loc_blend])  # checks the weights
        return localization.Fusion(tuple(trackers), gamma, kp, ki)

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
    avoid_radius: float = 0.07  # the disc a neighbour's body may be in around its reference point (Fig. 5.11)
    # avoid where a neighbour is now: its packet's point moved on by the velocity it sent, over the
    # packet's age (at most PREDICT_CAP), and one that timed out as an obstacle where it stopped;
    # off, the points as sent, forgotten with the packets (the thesis's)
    avoid_predict: bool = True
    # no approach at all nearer than this (m, reference points; 0: off, the thesis's rule): a body lies
    # within ref_offset + its 35 mm radius of its point, so two points 2 (0.035 + 0.035) = 0.14 m
    # apart may touch; 0.15 keeps 10 mm
    avoid_hold: float = 0.15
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
    seq: int | None = None  # the sender's sequence number (losses show as gaps)
    signature: bytes = b""  # HMAC-SHA256 under the run's key (core/signing.py); empty: unsigned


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


def edge_scales(own: float, coupled: Sequence[Received]) -> FloatArray:
    """Per coupled neighbour, the factor on its edge's consensus gains: the smaller of this
    agent's ``own`` and the one the neighbour's packet carries (module docstring)."""
    out: FloatArray = np.minimum(own, np.array([p.blocks[AGENT_BLOCK[0]][2] for p in coupled], dtype=float))
    return out


class Agent:
    """One robot's agent: the module docstring. ``tasks`` default to ``[FormationTask]``."""

    def __init__(self, cfg: AgentConfig, tuning: Tuning | None = None, key: bytes | None = None) -> None:
        self.cfg = cfg
        #: the run's radio key: sign every broadcast, drop every packet that does not verify
        self.key = key
        self.forged = 0  # packets dropped for their signature
        self.tuning = tuning or Tuning()
        self.formation = FormationTask(cfg) if "formation" in cfg.tasks else None
        self.connectivity = ConnectivityTask(cfg) if "connectivity" in cfg.tasks else None
        self.localization = LocalizationTask(cfg) if "localization" in cfg.tasks else None
        by_name: dict[str, Task | None] = {"formation": self.formation, "connectivity": self.connectivity,
                                           "localization": self.localization}
        self.tasks: list[Task] = [t for n in cfg.tasks if (t := by_name[n]) is not None]
        self.spec = [AGENT_BLOCK, *(item for task in self.tasks for item in task.spec)]
        self.leader = np.array(cfg.leader_velocity, dtype=float) if cfg.leader_velocity else None
        self.pose = PoseFilter()
        self.have_fix = False
        self.neighbors = NeighborTable(cfg.neighbor_timeout)
        self.reconciled: dict[int, Received] = {}  # per neighbour, the packet whose ledger entries the tasks took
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
        self.velocity = np.zeros(2)  # the controlled point's last commanded velocity (AGENT_BLOCK)
        self.silent: dict[int, FloatArray] = {}  # per neighbour timed out, that point: an obstacle still
        self.latency: list[float] = []  # recent radio latencies (s): sender stamp to receipt
        self.latency_pct: list[float] | None = None
        self.last_seq: dict[int, int] = {}  # sender -> the last sequence number heard
        self.missed: list[int] = []  # per recent packet: how many of the sender's went missing before it
        self.ages: list[float] = []  # recent packets' ages when a cycle first used them (s): stamp to that cycle
        self.radio_stats: list[float] | None = None  # [p50 age, p95 age, loss rate, gain scale], once a second
        self.scale_up = 0  # consecutive measurements that allowed a larger gain scale than the one in use
        self.exact_pose: FloatArray | None = None  # set by locate(): perfect localization
        self.unplaced: list[tuple[int, float, float, float]] = []  # (target, range, bearing, t), see measure
        self.unfused: list[tuple[FloatArray, FloatArray, float]] = []  # rounds: fixes (pose, cov, t) to come

    def locate(self, pose: object) -> None:
        """Perfect localization (offline studies): this pose, exactly, instead of the filter's."""
        self.exact_pose = np.array(pose, dtype=float).reshape(3)
        self.have_fix = True

    # -- inputs ---------------------------------------------------------------------------
    def odometry(self, pose: object, t: float | None = None) -> None:
        """A dead-reckoning pose ``(x, y, theta)`` in the odometry frame, stamped ``t``."""
        self.pose.predict_odom(pose, t)

    def fix(self, pose: object, cov: object, t: float | None = None) -> None:
        """An absolute pose fix with its 3 x 3 covariance (raises ``CoreValueError`` if unusable).
        With ``rounds`` (and a stamp) it is fused at the first cycle after ``t``."""
        if self.cfg.rounds and t is not None:
            z, R = check_fix(pose, cov)
            self.unfused.append((z, R, float(t)))
            return
        self.pose.update_fix(pose, cov, t)
        self.have_fix = True

    def set_goal(self, goal: Goal) -> None:
        self.goal = goal

    def measure(self, kind: str, targets: Sequence[int], ranges: Sequence[float], bearings: Sequence[float],
                t: float) -> int:
        """The sensor's readings at time ``t``: per target its range (m) and its bearing in the
        robot's body frame (rad; NaN for range-only). They are filed as they are and placed at
        the next ``step`` (with ``rounds``: the first after ``t``): a range-bearing reading
        becomes a world position with the pose estimate at ``t`` (``PoseFilter.pose_at``: the
        estimate of the cycle, with every fix that came before it, moved back by the odometry
        since ``t``), so a reading and a camera fix of the same instant give the same result in
        either order of arrival. Readings due when a cycle finds no fix yet are dropped.
        Returns the readings kept (those of tracked targets); raises ``CoreValueError`` for
        readings that do not fit this agent's sensor."""
        task = self.localization
        if task is None:
            return 0
        if kind != self.cfg.loc_model_kind:
            raise CoreValueError(f"kind: this agent's sensor is {self.cfg.loc_model_kind}, got a {kind!r} reading")
        if not (len(targets) == len(ranges) == len(bearings)):
            raise CoreValueError(f"target_ids/ranges/bearings: expected equal lengths, got "
                                 f"{len(targets)}, {len(ranges)}, {len(bearings)}")
        for tid, r, b in zip(targets, ranges, bearings, strict=True):
            if not (math.isfinite(r) and r >= 0):
                raise CoreValueError(f"ranges: expected finite ranges >= 0, got {r!r} for target {tid}")
            if kind != "range_only" and not math.isfinite(b):
                raise CoreValueError(f"bearings: expected a finite bearing for target {tid}, got {b!r}")
        kept = 0
        for tid, r, b in zip(targets, ranges, bearings, strict=True):
            if int(tid) in task.ids:
                self.unplaced.append((int(tid), float(r), float(b), float(t)))
                kept += 1
        del self.unplaced[:-64]  # a bound: the task keeps only the newest per target
        return kept

    def _due(self, stamp: float, now: float) -> bool:
        """May a cycle at ``now`` take an input stamped ``stamp``? In rounds only one from before."""
        return not self.cfg.rounds or stamp < now - 1e-9

    def _place_readings(self, now: float) -> None:
        """The filed readings due at ``now``, as world points (range-bearing) or ranges, to the
        localization task (in arrival order: the task keeps the newest per target)."""
        task = self.localization
        assert task is not None
        range_only = self.cfg.loc_model_kind == "range_only"
        for tid, r, b, t in self.unplaced:
            if not self._due(t, now):
                continue
            if range_only:
                z = np.array([r])
            else:
                pose = self.exact_pose.copy() if self.exact_pose is not None else self.pose.pose_at(t)
                z = localization.reading_position(self.controlled_point(pose), float(pose[2]), r, b)
            task.reading(tid, z, t)
        self.unplaced = [u for u in self.unplaced if not self._due(u[3], now)]

    def set_true_statistics(self, poses: object) -> None:
        """Estimator ``central``: the true f from every active robot's pose ``(N, 3)``."""
        if self.formation is None:
            return
        self.formation.true_f = formation.statistics(self.controlled_point(np.asarray(poses, dtype=float)))

    def controlled_point(self, pose: FloatArray) -> FloatArray:
        """The e-puck's reference point h ahead of the axle; a point robot's position."""
        return np.asarray(pose)[..., :2].copy() if self.point else motion.reference_point(pose, offset=self.h)

    def signature(self, packet: OutPacket, stamp: float) -> bytes:
        """The signature of this agent's ``packet`` sent at ``stamp`` (empty without a key)."""
        if self.key is None:
            return b""
        return sign(self.key, self.cfg.robot_id, stamp, packet.seq, packet.ref, packet.degree, packet.names,
                    packet.sizes, packet.data)

    def receive(self, pkt: InPacket, now: float) -> bool:
        """File a neighbour's packet; False for this agent's own. Raises ``PacketError``."""
        if pkt.sender == self.cfg.robot_id:
            return False
        if self.key is not None and not (
                pkt.stamp is not None and pkt.seq is not None and len(pkt.signature) == 32
                and verify(self.key, pkt.signature, pkt.sender, pkt.stamp, pkt.seq, pkt.ref, pkt.degree, pkt.names,
                           pkt.sizes, pkt.data)):
            self.rejected += 1
            self.forged += 1
            raise PacketError("signature: not this run's (no key, another run's key, or altered)")
        try:
            blocks = unpack_layout(pkt.names, pkt.sizes, pkt.data, self.spec)
            ref = np.array(pkt.ref, dtype=float)
            if not np.all(np.isfinite(ref)):
                raise PacketError("x/y: expected finite reference-point coordinates")
            if not 0.0 < blocks[AGENT_BLOCK[0]][2] <= 1.0:
                raise PacketError(f"agent: expected a gain scale in (0, 1] as its third value, got "
                                  f"{blocks[AGENT_BLOCK[0]][2]!r}")
        except PacketError:
            self.rejected += 1
            raise
        sender = int(pkt.sender)
        messages = {t.name: np.concatenate([blocks[t.prefix + n] for n, _ in t.layout]) for t in self.tasks}
        # in rounds a packet's age counts from its stamp: on the shared clock that is when it was
        # sent, while the receive time depends on which of the packet and the clock came first
        heard = pkt.stamp if self.cfg.rounds and pkt.stamp is not None else now
        self.silent.pop(sender, None)
        self.neighbors.update(Received(sender=sender, t=heard, ref=ref, degree=int(pkt.degree), blocks=blocks,
                                       messages=messages, stamp=pkt.stamp))
        if pkt.stamp is not None:
            self.latency.append(now - pkt.stamp)
            del self.latency[:-500]
        if pkt.seq is not None:
            last = self.last_seq.get(sender)
            if last is None or pkt.seq > last:  # a late duplicate or a reordered copy counts as nothing
                self.missed.append(0 if last is None else pkt.seq - last - 1)
                del self.missed[:-500]
                self.last_seq[sender] = int(pkt.seq)
        return True

    def neighbour_points(self, held: Sequence[Received], now: float) -> FloatArray:
        """``(k, 2)`` where the neighbours of ``held`` are at ``now`` as far as avoidance knows:
        each packet's point, moved on by its velocity (``agent`` block) over its age (``Tuning.avoid_predict``)."""
        pts = np.array([p.ref for p in held], dtype=float).reshape(len(held), 2)
        if self.tuning.avoid_predict:
            for i, p in enumerate(held):
                sent = p.stamp if p.stamp is not None else p.t
                pts[i] += p.blocks[AGENT_BLOCK[0]][:2] * min(max(now - sent, 0.0), PREDICT_CAP)
        if self.silent and self.tuning.avoid_predict:
            pts = np.vstack([pts, *self.silent.values()])
        return pts

    def _radio_stats(self, coupled: list[Received]) -> list[float]:
        """``[p50 age, p95 age, loss rate, gain scale]`` of the recent packets (module docstring of
        ``estimators.delay_scale`` for the scale). A packet's age is taken when a cycle first uses
        it (its stamp to that cycle: the delay the consensus loop has, not the radio's alone). The
        delay beyond what the sampled consensus already has (it steps on the neighbours' packets of
        the cycle before: age one control period with no radio delay) is the p95 age less one
        control period, plus the mean extra hold of a lost packet, ``period p / (1 - p)``.

        The scale in use drops at once to what a measurement allows, and rises one step (a factor
        ``SCALE_QUANTUM``) only after ``SCALE_DWELL`` consecutive measurements allowed more: ages
        quantised by the cycle (in lock step) put the p95 right at a step for some jitters, and a
        scale that follows every flip keeps disturbing the consensus it is meant to calm."""
        p50, p95 = (float(v) for v in np.percentile(self.ages, [50, 95])) if self.ages else (0.0, 0.0)
        lost = float(sum(self.missed))
        loss = lost / (lost + len(self.missed)) if self.missed else 0.0
        period = 1.0 / (self.cfg.broadcast_hz if self.cfg.broadcast_hz > 0 else self.cfg.rate_hz)
        delay = max(0.0, p95 - 1.0 / self.cfg.rate_hz) + period * loss / max(1.0 - loss, 1e-3)
        k = len(coupled)
        ids = {p.sender for p in coupled}
        peers = [p.blocks.get("peers") for p in coupled]  # the formation ledger's: who the sender holds
        lam_hi = local_lambda_max_bound(
            k, [max(p.degree, 1, 0 if q is None else q.size) for p, q in zip(coupled, peers, strict=True)],
            [0 if q is None else len(ids.intersection(int(v) for v in q)) for q in peers])
        allowed = estimators.delay_scale(self.cfg.a0, lam_hi, delay, quantum=SCALE_QUANTUM) \
            if self.cfg.delay_aware else 1.0
        scale = allowed if self.radio_stats is None else self.radio_stats[3]
        if allowed < scale:
            scale, self.scale_up = allowed, 0
        elif allowed > scale:
            self.scale_up += 1
            if self.scale_up >= SCALE_DWELL:
                scale, self.scale_up = min(allowed, scale * SCALE_QUANTUM), 0
        else:
            self.scale_up = 0
        return [p50, p95, loss, scale]

    # -- the cycle ------------------------------------------------------------------------
    def step(self, now: float) -> CycleResult | None:
        """One control cycle at time ``now`` (s); None while there is no absolute fix yet."""
        # the time that really passed: a starved process (or a clock that jumps) skips cycles,
        # and the estimator and the second-order controller must integrate the true interval
        dt = self.cfg.dt if self.last_tick is None else min(max(now - self.last_tick, 1e-6), 5.0 * self.cfg.dt)
        self.last_tick = now
        for last in self.neighbors.expire_packets(now):
            self.reconciled.pop(last.sender, None)
            if self.tuning.avoid_predict:  # most likely stopped about one cap of travel after it last spoke
                self.silent[last.sender] = last.ref + last.blocks[AGENT_BLOCK[0]][:2] * PREDICT_CAP
        if self.unfused:  # rounds: the fixes stamped before this cycle, in their order
            due = sorted((f for f in self.unfused if self._due(f[2], now)), key=lambda f: f[2])
            self.unfused = [f for f in self.unfused if not self._due(f[2], now)]
            for z, R, t_fix in due:
                self.pose.update_fix(z, R, t_fix)
                self.have_fix = True
        if not self.have_fix:  # readings due before the first fix cannot be placed
            self.unplaced = [u for u in self.unplaced if not self._due(u[3], now)]
            return None
        if self.unplaced:
            self._place_readings(now)
        pose = self.exact_pose.copy() if self.exact_pose is not None else self.pose.pose()
        ref = self.controlled_point(pose)
        held = self.neighbors.current(before=now if self.cfg.rounds else None)
        for p in held:  # the tasks take a packet's ledger entries once, in the cycle that first uses it
            if self.reconciled.get(p.sender) is not p:
                self.reconciled[p.sender] = p
                if p.stamp is not None:
                    self.ages.append(now - p.stamp)
                    del self.ages[:-500]
                for t in self.tasks:
                    entry = ledger_entry(p.blocks, self.cfg.robot_id, t.ledger_size,
                                         names=(t.prefix + "peers", t.prefix + "ledger")) if t.ledger_size else None
                    t.receive(p.sender, p.blocks, entry)
        # couple only over edges heard from recently: integrating a flux against a packet held
        # until the timeout, after the link broke, is flux the other end never computes
        coupled = [p for p in held if now - p.t <= self.edge_hold]
        if self.radio_stats is None or self.cycle % max(1, round(self.cfg.rate_hz)) == 0:  # once a second
            self.radio_stats = self._radio_stats(coupled)
        ctx = Cycle(now=now, dt=dt, pose=pose, ref=ref, held=held, coupled=coupled, goal=self.goal,
                    tuning=self.tuning, gain_scale=edge_scales(self.radio_stats[3], coupled))
        vel: FloatArray | None = None
        for task in self.tasks:  # every task steps its estimators; their control terms add up
            term = task.step(ctx)
            if term is not None:
                vel = term if vel is None else vel + term
        if self.leader is not None:  # a leader follows its velocity field, not the tasks' laws
            vx, ay, kx = self.leader
            vel = np.array([vx, ay * math.cos(kx * float(ref[0]))])
        command = np.zeros(2)
        if vel is not None:
            if self.tuning.avoidance and (held or self.silent):
                cfg = avoidance.AvoidanceConfig(safe_dist=self.tuning.safe_dist, alpha_wt=self.tuning.alpha_wt,
                                                neighbour_radius=self.tuning.avoid_radius,
                                                hold_dist=self.tuning.avoid_hold)
                vel, _ = avoidance.avoid(ref, vel, self.neighbour_points(held, now), config=cfg)
            if self.point:
                command = np.array([float(vel[0]), float(vel[1])])
            else:
                v, w = motion.reference_velocity_to_unicycle(float(pose[2]), vel, offset=self.h)
                v, w = motion.saturate_unicycle(v, w, drive=self.drive)
                command = np.array([float(v), float(w)])
                vel = motion.unicycle_to_reference_velocity(float(pose[2]), v, w, offset=self.h)
        self.velocity = np.zeros(2) if vel is None else np.asarray(vel, dtype=float)
        self.cycle += 1
        packet = None
        if (self.cycle - 1 - self.broadcast_phase) % self.broadcast_every == 0:
            own = (AGENT_BLOCK[0], [*self.velocity, self.radio_stats[3]])
            blocks = [own, *(b for task in self.tasks for b in task.blocks(ctx))]
            names, sizes, data = pack_blocks(blocks)
            packet = OutPacket(seq=self.seq, ref=ref, degree=len(ctx.coupled), names=names, sizes=sizes, data=data)
            self.seq += 1
        extra: list[tuple[str, list[float]]] = [b for task in self.tasks for b in task.estimate()]
        if self.latency:
            if self.latency_pct is None or self.cycle % 10 == 0:  # a 500-sample percentile: once a second
                self.latency_pct = [float(v) for v in np.percentile(self.latency, [50, 99])]
            extra.append(("rx_latency_p50_p99", self.latency_pct))
        extra += [("rx_age_p50_p95", self.radio_stats[:2]), ("rx_loss", self.radio_stats[2:3]),
                  ("gain_scale", self.radio_stats[3:4])]
        if self.key is not None:
            extra.append(("rx_forged", [float(self.forged)]))
        f_hat = self.formation.f_hat if self.formation is not None else np.zeros(0)
        return CycleResult(command=command, packet=packet, f_hat=f_hat, pose=pose, ref=ref,
                           neighbors=len(held), rejected=self.rejected, blocks=extra)
