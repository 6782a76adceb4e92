"""The agent's tasks, ROS-free: what each contributes to a cycle (``core.agent`` drives them).

A **task** (``FormationTask``, ``ConnectivityTask``, ``LocalizationTask``) names its packet blocks
(``spec``: fixed blocks and, with the edge ledger, a ledger segment; every name carries the task's
prefix, empty for formation, ``conn.`` for connectivity, ``loc.`` for localization), takes its part
of a received packet (``receive``), steps its estimators and gives its control term (``step``, from
the :class:`Cycle` the agent hands it), writes its blocks into the outgoing packet (``blocks``) and
its estimate blocks into the result (``estimate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import connectivity, formation, localization
from swarm_agent_pkg.core.control import commanded_velocity
from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState
from swarm_agent_pkg.core.graph import gaussian_sigma, gaussian_weight
from swarm_agent_pkg.core.packets import (
    LedgerSpec,
    Received,
    pack_ledger,
)
from swarm_agent_pkg.core.weights import edge_weights

if TYPE_CHECKING:
    from swarm_agent_pkg.core.agent import AgentConfig, Goal, Tuning

__all__ = ["DISTANCE_SCHEMES", "ConnectivityTask", "Cycle", "FormationTask", "LocalizationTask", "Task"]

FloatArray = npt.NDArray[np.float64]

DISTANCE_SCHEMES = ("distance", "inverse_distance")


class FormationTask:
    """Formation control by moment statistics (thesis Ch. 5): the PI / P consensus estimate of
    f = Ave(phi(p)) and the formation law named by ``controller``."""

    name = "formation"
    prefix = ""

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

    @property
    def spec(self) -> list[tuple[str, int] | LedgerSpec]:
        return _task_spec(self)

    def receive(self, sender: int, blocks: dict[str, FloatArray], entry: FloatArray | None) -> None:
        if entry is not None and self.state is not None:
            self.state = self.est.reconcile(self.state, sender, entry)

    def estimate(self) -> list[tuple[str, list[float]]]:
        return []  # f_hat has its own field in the result

    def step(self, ctx: Cycle) -> FloatArray | None:
        """Step the estimator; the velocity of the controlled point (None without a goal)."""
        r = formation.moments(ctx.ref)
        ctx.r = r
        nbrs = ctx.coupled
        if self.state is None:
            self.state = self.est.init(r)
        k = len(nbrs)
        msgs = np.array([p.messages[self.name] for p in nbrs]).reshape(k, self.est.message_size)
        nd = np.array([max(p.degree, 1) for p in nbrs], dtype=float)
        dist = np.hypot(*(np.array([p.ref for p in nbrs]).reshape(k, 2) - ctx.ref).T) \
            if self.cfg.weight_scheme in DISTANCE_SCHEMES else None
        base = edge_weights(self.cfg.weight_scheme, max(k, 1), nd, dist)
        base = base * ctx.gain_scale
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


def _task_spec(task: Task) -> list[tuple[str, int] | LedgerSpec]:
    """A task's packet blocks with its prefix: its layout, then its ledger segment if it keeps one."""
    spec: list[tuple[str, int] | LedgerSpec] = [(task.prefix + n, s) for n, s in task.layout]
    if task.ledger_size:
        spec.append(LedgerSpec(task.prefix + "peers", task.prefix + "ledger", task.ledger_size))
    return spec


class ConnectivityTask:
    """Connectivity estimation and maintenance (thesis Ch. 4, ``core/connectivity.py``).

    Every cycle the agent's power-iteration component ``x_i`` and its PI consensus on
    ``[x_i, x_i^2]`` step over the neighbours heard (Gaussian weights of their reference
    points within ``conn_radius``, the consensus unweighted as in (4.9)); its estimate blocks are
    ``lambda2`` ((4.12)), ``lambda2_ratio`` ((4.11), NaN at ``x_i = 0``), ``conn_x`` and
    ``conn_gain_switches`` (how often an ``auto`` design remade its gains), ``conn_resets``
    (restarts of an estimator that blew up, gains unstable on the graph of the
    moment: the state starts afresh and the robot is not moved by it that cycle); with
    ``conn_control_gain > 0`` its control term is that gain times (4.23), and with
    ``conn_lambda_target > 0`` times ``max(0, 1 - lambda2^i / target)`` besides: a guard that lets
    another task (formation) move the robot freely while the agent's own estimate of lambda_2 is
    above the target and pushes with the full gain as it falls to 0.
    """

    name = "connectivity"
    prefix = "conn."

    def __init__(self, cfg: AgentConfig) -> None:
        self.cfg = cfg
        self.ledger = cfg.exchange == "ledger"
        self.sigma = gaussian_sigma(cfg.conn_radius, cfg.conn_epsilon)
        self.rng = np.random.default_rng([cfg.conn_seed, cfg.robot_id])
        self.it = cfg.connectivity_iteration(float(self.rng.uniform(-1.0, 1.0)))
        self.ratio = math.nan
        self.resets = 0  # estimator restarts after it blew up (gains unstable on the graph of the moment)

    @property
    def layout(self) -> list[tuple[str, int]]:
        return self.it.layout

    @property
    def ledger_size(self) -> int:
        return self.it.consensus.message_size if self.ledger else 0

    @property
    def spec(self) -> list[tuple[str, int] | LedgerSpec]:
        return _task_spec(self)

    def receive(self, sender: int, blocks: dict[str, FloatArray], entry: FloatArray | None) -> None:
        if entry is not None:
            self.it.reconcile(sender, entry)

    def step(self, ctx: Cycle) -> FloatArray | None:
        nbrs = ctx.coupled
        k = len(nbrs)
        msgs = np.array([p.messages[self.name] for p in nbrs]).reshape(k, self.it.message_size)
        refs = np.array([p.ref for p in nbrs]).reshape(k, 2)
        a = gaussian_weight(np.hypot(*(refs - ctx.ref).T), self.cfg.conn_radius, self.cfg.conn_epsilon)
        x = self.it.state.x
        self.ratio = connectivity.readout_ratio(x, msgs[:, 0], a)
        nd = np.array([max(p.degree, 1) for p in nbrs], dtype=float)
        self.it.step(msgs, a, ctx.dt, degree=k, neighbor_degrees=nd,
                     neighbor_ids=[p.sender for p in nbrs] if self.ledger else None)
        new = self.it.state
        if not (abs(new.x) < 1e3 and np.all(np.abs(new.est.v) < 1e6) and np.all(np.abs(new.est.w) < 1e6)):
            # diverging (|x|^2 / n should be below 1): start afresh, move by nothing this cycle
            self.resets += 1
            self.it = self.cfg.connectivity_iteration(float(self.rng.uniform(-1.0, 1.0)))
            return None
        if self.cfg.conn_control_gain <= 0 or k == 0:
            return None
        weight = self.cfg.conn_control_gain
        if self.cfg.conn_lambda_target > 0:  # a guard: push only while the own estimate is below the target
            lam = self.it.lambda2()
            # a Laplacian's lambda_2 is >= 0: a negative read-out is an estimator in transient, not a cue
            # (nor is none yet: NaN before the auto design's flood has settled)
            weight *= 0.0 if not lam >= 0 else min(1.0, max(0.0, 1.0 - lam / self.cfg.conn_lambda_target))
        return weight * connectivity.control(ctx.ref, x, refs, msgs[:, 0], a, self.sigma)

    def blocks(self, ctx: Cycle) -> list[tuple[str, object]]:
        sizes = [size for _, size in self.layout]
        parts = np.split(self.it.message(), np.cumsum(sizes)[:-1])
        out: list[tuple[str, object]] = [(self.prefix + name, v)
                                         for (name, _), v in zip(self.layout, parts, strict=True)]
        if self.ledger:
            peers = [p.sender for p in ctx.held]
            led = pack_ledger(peers, self.it.consensus.ledger_entries(self.it.state.est, peers))
            out += [(self.prefix + n, v) for n, v in led]
        return out

    def estimate(self) -> list[tuple[str, list[float]]]:
        return [("lambda2", [self.it.lambda2()]), ("lambda2_ratio", [self.ratio]),
                ("conn_x", [self.it.state.x]), ("conn_resets", [float(self.resets)]),
                ("conn_gain_switches", [float(self.it.switches)])]


class LocalizationTask:
    """Cooperative target localization (thesis Ch. 6, ``core/localization.py``).

    The agent's sensor sits at its controlled point. Readings arrive through
    :meth:`Agent.measure` (range and body-frame bearing per target); a range-bearing reading
    becomes a world position with the agent's own pose estimate. Every cycle the
    :class:`~swarm_agent_pkg.core.localization.Fusion` steps its PI consensus on every target's
    ``[Y, y]`` (one block pair ``loc.v``, ``loc.w`` of ``5 M`` values each, and the ledger) over the
    neighbours heard, with each target's latest reading while it is at most ``loc_hold`` old
    (default 1 s: a reading that arrives late, as on a loaded machine running faster than real
    time, is still the newest information; an older one none, and the agent contributes no
    information that cycle; a held reading enters every cycle, so its noise is counted more than
    once). Estimate blocks per target id
    ``t``: ``target_<t>`` ``[x, y]`` (NaN until the agent has an estimate) and ``target_<t>_P``
    ``[Pxx, Pxy, Pyy]``; ``loc_readings`` counts the readings used. With ``loc_gain > 0`` the
    control term is (6.10) for the cost, blended over the targets (6.49), its speed limited to
    ``loc_max_speed``. A state that stops
    being finite restarts (``loc_resets``) instead of stopping the node.
    """

    name = "localization"
    prefix = "loc."

    def __init__(self, cfg: AgentConfig) -> None:
        self.cfg = cfg
        self.fusion = cfg.localization_fusion()
        self.ids = [int(t) for t in cfg.loc_targets]
        self.ledger = cfg.exchange == "ledger"
        self.weights = [float(v) for v in cfg.loc_blend] or None
        self.state: localization.FusionState | None = None
        self.readings: dict[int, tuple[float, FloatArray]] = {}  # target id -> (time, z)
        self.used = 0
        self.resets = 0

    @property
    def layout(self) -> list[tuple[str, int]]:
        half = self.fusion.message_size // 2
        return [("v", half), ("w", half)]

    @property
    def ledger_size(self) -> int:
        return self.fusion.message_size if self.ledger else 0

    @property
    def spec(self) -> list[tuple[str, int] | LedgerSpec]:
        return _task_spec(self)

    def reading(self, target: int, z: FloatArray, t: float) -> bool:
        """File a reading of a tracked target (False: not one of ``loc_targets``)."""
        if target not in self.ids:
            return False
        self.readings[target] = (t, z)
        return True

    def receive(self, sender: int, blocks: dict[str, FloatArray], entry: FloatArray | None) -> None:
        if entry is not None and self.state is not None:
            self.state = localization.FusionState(self.fusion.consensus.reconcile(self.state.est, sender, entry),
                                                  self.state.targets)

    def step(self, ctx: Cycle) -> FloatArray | None:
        zs: list[FloatArray | None] = []
        for t in self.ids:
            got = self.readings.get(t)
            zs.append(got[1] if got is not None and ctx.now - got[0] <= self.cfg.loc_hold else None)
        self.used += sum(z is not None for z in zs)
        if self.state is None:
            self.state = self.fusion.init(ctx.ref, zs)
        nbrs = ctx.coupled
        k = len(nbrs)
        msgs = np.array([p.messages[self.name] for p in nbrs]).reshape(k, self.fusion.message_size)
        nd = np.array([max(p.degree, 1) for p in nbrs], dtype=float)
        new = self.fusion.step(self.state, ctx.ref, zs, msgs, ctx.dt, degree=k, neighbor_degrees=nd,
                               neighbor_ids=[p.sender for p in nbrs] if self.ledger else None)
        finite = np.all(np.isfinite(new.est.v)) and np.all(np.isfinite(new.est.w)) and all(
            ts.P is None or (np.all(np.isfinite(ts.P)) and ts.x is not None and np.all(np.isfinite(ts.x)))
            for ts in new.targets)
        if not finite:
            self.resets += 1
            self.state = self.fusion.init(ctx.ref, zs)
            return None
        self.state = new
        if self.cfg.loc_gain <= 0:
            return None
        u = self.fusion.control(self.state, ctx.ref, self.cfg.loc_gain, self.cfg.loc_cost,  # type: ignore[arg-type]
                                self.weights)
        speed = float(np.hypot(u[0], u[1]))
        if speed > self.cfg.loc_max_speed:  # a gain sized for the converged P_i throws the robot while P_i is large
            u = u * (self.cfg.loc_max_speed / speed)
        return u

    def blocks(self, ctx: Cycle) -> list[tuple[str, object]]:
        assert self.state is not None
        msg = self.fusion.message(self.state)
        half = msg.size // 2
        out: list[tuple[str, object]] = [(self.prefix + "v", msg[:half]), (self.prefix + "w", msg[half:])]
        if self.ledger:
            peers = [p.sender for p in ctx.held]
            led = pack_ledger(peers, self.fusion.consensus.ledger_entries(self.state.est, peers))
            out += [(self.prefix + n, v) for n, v in led]
        return out

    def estimate(self) -> list[tuple[str, list[float]]]:
        out: list[tuple[str, list[float]]] = []
        for j, t in enumerate(self.ids):
            ts = self.state.targets[j] if self.state is not None else None
            if ts is None or ts.P is None or ts.x is None:
                out += [(f"target_{t}", [math.nan, math.nan]), (f"target_{t}_P", [math.nan] * 3)]
            else:
                out += [(f"target_{t}", [float(ts.x[0]), float(ts.x[1])]),
                        (f"target_{t}_P", [float(ts.P[0, 0]), float(ts.P[0, 1]), float(ts.P[1, 1])])]
        return [*out, ("loc_readings", [float(self.used)]), ("loc_resets", [float(self.resets)])]


Task = FormationTask | ConnectivityTask | LocalizationTask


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
    # on the formation consensus's edge gains, per coupled neighbour (edge_scales; delay_aware)
    gain_scale: float | FloatArray = 1.0
