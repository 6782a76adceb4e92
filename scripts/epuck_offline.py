"""Offline what-if study of the e-puck formation loop (not a test, not the demo).

``./scripts/swarm exec python scripts/epuck_offline.py [options]`` runs the closed loop of a
scenario (default ``epuck_experiment``) synchronously in one process: one
``swarm_agent_pkg.core.agent.Agent`` per robot, the very object the agent nodes run (its
estimator with the edge ledger, neighbour timeout, formation law named by
``agent.controller``, avoidance (5.42-5.43), off-axis transform and wheel saturation, broadcast
slots), with the packets delivered between the agents in this script, kinematic unicycles and
the arena's contact resolution; the start poses are the simulator's
(``scenario.initial_poses`` with the seed), the phase metrics the analyzer's
(``metrics.formation_errors``). About 25 s of CPU per seed for the demo's 240 s, so gains and
phase lengths can be compared over seeds in minutes (docs/formation-gains.md is such a study).
The study's variants below are hooks on the agents' formation task (``estimate_hook``,
``velocity_hook``). Since issue 11 the loop is the agents' own: a packet is composed when it is
sent (before this cycle's deliveries), where the former inline loop composed a sender's packet
after the deliveries of the lower-numbered senders of the same cycle, so the numbers measured
with it differ slightly (seed 1 of the demo: settle times 23.7 / 16.0 / 18.7 s then, 24.9 /
15.5 / 18.5 s now; final errors 0.00 % both, perfect sensing).

What it leaves out: kinematic unicycles (no step quantization, no odometry drift), one
synchronous clock (every agent steps at the same instants; broadcasts in the agents' slots,
``--stagger``), delivery within one control cycle, and, by default, perfect poses
(``--sensing camera``: each agent's pose is the agents' ``PoseFilter`` fed with exact
odometry increments and the scenario's noisy camera fixes). ``--trace FILE`` writes every
step's errors, estimate spread and pose error as CSV; ``--poses FILE`` every robot's true pose
(x, y, theta) and whether it is on after each step, so what the summary says can be recomputed
from the poses alone.

``--estimate`` chooses what each agent's controller is fed:

* ``PI``: the agent's own PI estimate (``--exchange ledger``, the agents' default, or
  ``plain``, the thesis's exchange of states only);
* ``central``: the true f of the active robots (no lag, no disagreement);
* ``lagged``: one estimate shared by all, the true mean low-passed with 1/gamma - the PI
  estimator's network mean without the agents' disagreement.

``--diff-noise S`` adds to every agent's estimate its own Ornstein-Uhlenbeck error (standard
deviation S m^2 on the second moments, S/30 m on the centroid, correlation time 10 s).
Controller variants: ``--output neighbourhood`` feeds a PI agent the mean of its own and its
neighbours' last estimates; ``--deadband D`` stops a robot while its own estimate's relative
goal error is below D and restarts it above 2 D; ``--warmup T`` holds every robot still for
the first T s while the estimators run.
``--controller``, ``--gamma``/``--a0``/``--b0``, ``--lam``/``--gam`` (the goal's
``lambda_diag``/``gamma_diag`` in the scenario's units, mm for the e-puck scenarios: Gamma
for ``first_order``, W for ``first_order_central``) and ``--area`` replace the scenario's;
``--phases A B C`` sets the phase lengths (s; the scenario's events move to the boundaries).
``--placement own --exchange plain`` is the closest to this script's earlier version, with
which the older numbers of docs/formation-thesis-gains.md were measured (its own start placement, so the robots start
elsewhere than in the demo with the same seed); it is not bit-identical (the loss draws and the
neighbour timeout differ): the thesis scenario's seed 1 ends at 1.61 / 1.85 / 0.35 % against
the 1.40 / 1.89 / 0.44 %.

Output: one JSON line per seed (``--seeds 1 2 3 4 5``), then with several seeds a line with
the worst value of each phase metric over the seeds; ``--markdown`` prints the per-seed table
instead. Per phase: the final goal error ``e`` in the scenario's unit (%), ``e`` in SI (%),
the centroid's distance from the goal's (mm) and the covariance's relative Frobenius error
(%) at the phase's last step (ground truth, active robots), the settle time of ``e`` at 2 %,
and ``accept_s`` / ``margin_s``: the time from the phase's start after which centroid,
covariance and ``e`` stay within ``--accept`` (default 30 mm, 5 %, 3 %) / ``--margin``
(default 15 mm, 2.5 %, 1.5 %) to the phase's end (``null``: not at the end).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm_agent_pkg.core import control, formation, motion
from swarm_agent_pkg.core.agent import Agent, AgentConfig, Cycle, Goal, InPacket, Tuning
from swarm_common import cli
from swarm_sim_pkg.core import metrics
from swarm_sim_pkg.core.arena import Arena
from swarm_sim_pkg.core.camera import CameraModel
from swarm_sim_pkg.core.scenario import Scenario, initial_poses, load_scenario, scale_gains

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "swarm_sim_pkg" / "scenarios" / "epuck_experiment.yaml"
OFFSET = motion.DEFAULT_OFFSET


@dataclass
class Phase:
    start: float
    end: float
    f_star: np.ndarray  # SI
    gains: tuple[np.ndarray, np.ndarray]  # SI gamma_diag (or W), lambda_diag
    off: list[int]  # robots switched off at the phase's start


def _placement(rng: np.random.Generator, n: int, area: list[float], min_sep: float) -> np.ndarray:
    pts: list[np.ndarray] = []
    while len(pts) < n:
        c = np.array([rng.uniform(area[0], area[1]), rng.uniform(area[2], area[3])])
        if all(np.hypot(*(c - q)) >= min_sep for q in pts):
            pts.append(c)
    return np.array(pts)


def timeline(sc: Scenario, args: argparse.Namespace) -> list[Phase]:
    """The phases: one per distinct event time, each with its goal, gains and switch-offs."""
    scale = float(sc.section("units")["length_scale"])
    gam = sc.gamma_diag if args.gam is None else scale_gains(np.array(args.gam, dtype=float), scale)
    lam = sc.lambda_diag if args.lam is None else scale_gains(np.array(args.lam, dtype=float), scale)
    times = sorted({ev.t for ev in sc.events if ev.t > 0.0})
    if args.phases is not None:
        if len(args.phases) != len(times) + 1:
            raise SystemExit(f"--phases: the scenario has {len(times) + 1} phases, got {len(args.phases)} lengths")
        bounds = list(np.cumsum(args.phases))
        moved = dict(zip(times, bounds[:-1], strict=True))
        end = float(bounds[-1])
    else:
        moved, end = {t: t for t in times}, sc.duration
    starts = [0.0] + [moved[t] for t in times]
    phases = []
    f_star, cur = sc.f_star, (gam, lam)
    for k, t0 in enumerate(starts):
        off: list[int] = []
        for ev in sc.events:
            if (ev.t <= 0.0 and k == 0) or (k > 0 and ev.t == times[k - 1]):
                if ev.kind == "goal":
                    f_star = np.asarray(ev.value["f_star"], dtype=float)
                    if args.gam is None and "gamma_diag" in ev.value:
                        cur = (np.asarray(ev.value["gamma_diag"]), cur[1])
                    if args.lam is None and "lambda_diag" in ev.value:
                        cur = (cur[0], np.asarray(ev.value["lambda_diag"]))
                elif ev.kind == "robots_off":
                    off += list(ev.value)
                else:
                    raise SystemExit(f"event kind {ev.kind!r} is not modelled offline")
        t1 = starts[k + 1] if k + 1 < len(starts) else end
        phases.append(Phase(float(t0), float(t1), f_star.copy(), cur, off))
    return phases


def run(args: argparse.Namespace, seed: int) -> dict[str, object]:
    sc = load_scenario(args.scenario)
    ag = sc.section("agent")
    gamma = args.gamma if args.gamma is not None else float(ag["gamma"])
    a0 = args.a0 if args.a0 is not None else float(ag["a0"])
    b0 = args.b0 if args.b0 is not None else float(ag["b0"])
    controller = args.controller or str(ag["controller"])
    scale = float(sc.section("units")["length_scale"])
    phases = timeline(sc, args)
    n = sc.n_robots
    robots = sc.section("robots")
    if args.placement == "own":
        rng = np.random.default_rng(seed)
        xy = _placement(rng, n, args.area or robots["area"], float(robots["min_separation"]))
        th = rng.uniform(-math.pi, math.pi, n)
        radio_rng = rng
    else:
        if args.area:
            robots["area"] = list(args.area)
        poses = initial_poses(sc, np.random.default_rng(seed))
        xy, th = poses[:, :2].copy(), poses[:, 2].copy()
        radio_rng = np.random.default_rng(seed + 1)
    arena = Arena(width=float(sc.section("arena")["width"]), height=float(sc.section("arena")["height"]))
    contacts = arena.init_contacts(n)
    dt = 1.0 / float(ag["rate_hz"])
    broadcast_hz = args.broadcast_hz or float(ag["broadcast_hz"]) or float(ag["rate_hz"])
    every = max(1, round(float(ag["rate_hz"]) / broadcast_hz))
    stagger = args.stagger
    if stagger == "scenario":
        stagger = "id" if bool(ag["broadcast_stagger"]) else "off"
    if stagger == "random":
        offset_cycle = radio_rng.integers(0, every, n)
    else:  # the agents' broadcast_stagger: robot k on the cycles k mod every
        offset_cycle = np.arange(n) % every if stagger == "id" else np.zeros(n, dtype=int)
    loss = float(sc.section("radio")["loss"]) if args.loss is None else args.loss
    timeout = float(ag["neighbor_timeout"]) if args.timeout is None else args.timeout
    active = np.ones(n, dtype=bool)

    cam = sc.section("camera")
    camera = CameraModel(position_std=float(cam["noise"]), heading_std=float(cam["heading_noise"]),
                         dropout_prob=float(cam["dropout"]))
    cam_cov = camera.covariance_matrix()[np.ix_([0, 1, 5], [0, 1, 5])]
    cam_every = max(1, round(1.0 / (float(cam["rate"]) * dt)))
    cam_rng = np.random.default_rng(seed + 2)

    # the agents: the very objects the agent nodes run (core.agent), one per robot
    acfg = dict(rate_hz=float(ag["rate_hz"]), broadcast_hz=float(broadcast_hz), gamma=gamma, a0=a0, b0=b0,
                exchange=args.exchange, weight_scheme="equal", neighbor_timeout=timeout, edge_hold=0.0,
                controller=controller, estimator="central" if args.estimate == "central" else "PI",
                robot_model="epuck", ref_offset=OFFSET)
    tuning = Tuning(avoidance=True, safe_dist=float(ag["safe_dist"]), alpha_wt=float(ag["alpha_wt"]),
                    avoid_radius=float(ag["avoid_radius"]), avoid_predict=bool(ag["avoid_predict"]),
                    avoid_hold=float(ag["avoid_hold"]))
    agents = [Agent(AgentConfig(robot_id=i, **acfg), tuning) for i in range(n)]  # type: ignore[arg-type]
    for i, a in enumerate(agents):
        a.broadcast_phase = int(offset_cycle[i])

    def true_poses() -> np.ndarray:
        return np.column_stack([xy, th])

    def localize(k: int, t: float) -> None:
        tp = true_poses()
        if args.sensing != "camera":
            for i, a in enumerate(agents):
                a.locate(tp[i])
            return
        for i, a in enumerate(agents):
            a.odometry(tp[i], t)  # exact odometry increments
        if k % cam_every == 0:
            fix = camera.observe(tp, cam_rng)
            # the first frame places every robot; later ones only the robots seen and switched on
            for i in range(n) if k == 0 else np.nonzero(fix.seen & active)[0]:
                agents[i].fix(fix.poses[i], cam_cov, t)

    # the study's variants, as hooks on the agents' formation task
    shared = {"lagged": formation.statistics(motion.reference_point(true_poses(), offset=OFFSET)),
              "ou": np.zeros((n, 5)), "holding": np.zeros(n, dtype=bool), "t": 0.0}
    ou_scale = np.array([1 / 30, 1 / 30, 1.0, 1.0, 1.0]) * args.diff_noise

    def estimate_hook(i: int):  # a closure per agent
        def hook(y: np.ndarray, ctx: Cycle) -> np.ndarray:
            if args.estimate == "lagged":
                y = shared["lagged"].copy()
            elif args.estimate == "PI" and args.output == "neighbourhood":
                y = (y + sum((p.messages["formation"][:5] for p in ctx.held), np.zeros(5))) / (len(ctx.held) + 1)
            if args.diff_noise:
                y = y + shared["ou"][i]
            return y
        return hook

    def velocity_hook(i: int):
        def hook(vel: np.ndarray, y: np.ndarray, ctx: Cycle) -> np.ndarray:
            if ctx.now < args.warmup:
                return np.zeros(2)
            if args.deadband:
                goal = ctx.goal
                assert goal is not None
                e_own = formation.relative_error(metrics.in_units(y, scale), metrics.in_units(goal.f_star, scale))
                held = shared["holding"]
                held[i] = e_own < (2.0 if held[i] else 1.0) * args.deadband
                if held[i]:
                    return np.zeros(2)
            return vel
        return hook

    for i, a in enumerate(agents):
        if args.estimate == "lagged" or args.output == "neighbourhood" or args.diff_noise:
            a.formation.estimate_hook = estimate_hook(i)
        if args.warmup or args.deadband:
            a.formation.velocity_hook = velocity_hook(i)

    steps = round(phases[-1].end / dt)
    bounds = np.array([p.end for p in phases])
    rec_phase = np.zeros(steps, dtype=int)
    rec_e = np.zeros(steps)
    rec_e_si = np.zeros(steps)
    rec_c = np.zeros(steps)
    rec_cov = np.zeros(steps)
    rec_spread = np.zeros(steps)
    rec_contacts = np.zeros(steps, dtype=int)
    rec_pose = np.zeros(steps)
    rec_poses = np.zeros((steps, n, 4)) if args.poses else None  # x, y, theta, on after each step
    min_sep = math.inf
    decay = math.exp(-gamma * dt)
    cur = -1
    for k in range(steps):
        t = k * dt
        phase = min(int(np.searchsorted(bounds, t + 1e-9, side="right")), len(phases) - 1)
        if phase != cur:
            cur = phase
            active[phases[phase].off] = False
            ph = phases[phase]
            for a in agents:
                a.set_goal(Goal(f_star=ph.f_star, gamma_diag=ph.gains[0], lambda_diag=ph.gains[1]))
        f_star = phases[phase].f_star
        localize(k, t)
        tp = true_poses()
        true_r = motion.reference_point(tp, offset=OFFSET)
        f_true = formation.statistics(true_r[active])
        shared["lagged"] = shared["lagged"] + (1.0 - decay) * (f_true - shared["lagged"])
        if args.diff_noise:
            c = math.exp(-dt / 10.0)
            shared["ou"] = c * shared["ou"] + math.sqrt(1.0 - c * c) * radio_rng.normal(size=(n, 5)) * ou_scale
        fwd, turn = np.zeros(n), np.zeros(n)
        results: dict[int, Any] = {}
        for i in np.nonzero(active)[0]:
            if args.estimate == "central":
                agents[i].set_true_statistics(tp[active])
            res = agents[i].step(t)
            assert res is not None  # every agent is localized from the start
            results[int(i)] = res
            fwd[i], turn[i] = res.command
        # broadcasts at the end of the cycle, delivered before the next one
        for j, res in results.items():
            if res.packet is None:
                continue
            pk = res.packet
            msg = InPacket(sender=j, ref=(float(pk.ref[0]), float(pk.ref[1])), degree=pk.degree, names=pk.names,
                           sizes=pk.sizes, data=pk.data, stamp=t)
            for i in np.nonzero(active)[0]:
                if i == j or radio_rng.random() < loss:
                    continue
                agents[i].receive(msg, t)
        y = np.array([results[i].f_hat if i in results else agents[i].formation.f_hat for i in range(n)])
        r = np.array([results[i].ref if i in results else true_r[i] for i in range(n)])
        prev = xy.copy()
        straight = np.abs(turn) < 1e-9
        safe_turn = np.where(straight, 1.0, turn)
        th_new = th + turn * dt
        dx = np.where(straight, fwd * dt * np.cos(th), fwd / safe_turn * (np.sin(th_new) - np.sin(th)))
        dy = np.where(straight, fwd * dt * np.sin(th), -fwd / safe_turn * (np.cos(th_new) - np.cos(th)))
        moved = arena.resolve(xy + np.column_stack([dx, dy]), contacts, previous=prev, active=active)
        xy, th, contacts = moved.positions, th_new, moved.contacts
        f_new = formation.statistics(motion.reference_point(true_poses(), offset=OFFSET)[active])
        if rec_poses is not None:
            rec_poses[k] = np.column_stack([true_poses(), active])
        cen, cov = metrics.formation_errors(f_new, f_star)
        rec_phase[k] = phase
        rec_e[k] = formation.relative_error(metrics.in_units(f_new, scale), metrics.in_units(f_star, scale))
        rec_e_si[k] = formation.relative_error(f_new, f_star)
        rec_c[k], rec_cov[k] = cen, cov
        rec_contacts[k] = contacts.total_pair_contacts
        rec_pose[k] = float(np.sqrt(np.mean(np.sum((r - true_r)[active] ** 2, axis=1))))
        ya = y[active]
        rec_spread[k] = float(np.max(np.linalg.norm(ya[:, None] - ya[None], axis=2)))
        pa = xy[active]
        d = np.hypot(pa[:, None, 0] - pa[None, :, 0], pa[:, None, 1] - pa[None, :, 1])
        min_sep = min(min_sep, float((d + 9.0 * np.eye(len(pa))).min()))
        if args.progress and k % round(50.0 / dt) == 0:
            print(f"seed {seed} t = {t:6.0f} s  phase {phase}  e = {100 * rec_e[k]:6.2f} %  "
                  f"centroid {1000 * cen:5.0f} mm  covariance {100 * cov:5.1f} %", file=sys.stderr)
    unit_gain = scale_gains(np.ones(5), scale)  # a gain of 1 in the scenario's units, in SI
    out: dict[str, object] = {"seed": seed, "controller": controller, "estimate": args.estimate,
                              "exchange": args.exchange, "sensing": args.sensing, "stagger": stagger,
                              "gamma": gamma, "a0": a0, "b0": b0,
                              "gain_diag": [float(v) for v in phases[0].gains[0] / unit_gain],
                              "lambda_diag": [float(v) for v in phases[0].gains[1] / unit_gain],
                              "phases_s": [p.end - p.start for p in phases],
                              "f_star": [[float(v) for v in p.f_star] for p in phases],  # SI, per phase
                              "length_scale": scale, "ref_offset": OFFSET}
    acc = np.array(args.accept) * np.array([1e-3, 1e-2, 1e-2])
    mar = np.array(args.margin) * np.array([1e-3, 1e-2, 1e-2])
    for p, ph in enumerate(phases):
        m = rec_phase == p
        e, c, cv, ts = rec_e[m], rec_c[m], rec_cov[m], np.arange(steps)[m] * dt + dt
        first, last = int(np.nonzero(m)[0][0]), int(np.nonzero(m)[0][-1])
        out[f"phase{p}"] = {
            "final_error_pct": round(100 * float(rec_e[last]), 2),
            "final_error_si_pct": round(100 * float(rec_e_si[last]), 2),
            "centroid_mm": round(1000 * float(rec_c[last]), 1),
            "covariance_pct": round(100 * float(rec_cov[last]), 2),
            "settle_s": _settle(ts, e <= 0.02, ph.start),
            "accept_s": _settle(ts, (c <= acc[0]) & (cv <= acc[1]) & (e <= acc[2]), ph.start),
            "margin_s": _settle(ts, (c <= mar[0]) & (cv <= mar[1]) & (e <= mar[2]), ph.start),
            "estimate_spread_final": float(f"{rec_spread[last]:.3g}"),
            "pair_contacts": int(rec_contacts[last] - (rec_contacts[first - 1] if first > 0 else 0)),
        }
    out["pair_contacts"] = int(contacts.total_pair_contacts)
    if args.trace:
        path = Path(str(args.trace).format(seed=seed))
        cols = np.column_stack([np.arange(steps) * dt + dt, rec_phase, rec_e, rec_c, rec_cov, rec_spread, rec_pose])
        np.savetxt(path, cols, fmt="%.6g", delimiter=",",
                   header="t_s,phase,e,centroid_error_m,covariance_error,estimate_spread,pose_error_rms_m")
    if rec_poses is not None:
        path = Path(str(args.poses).format(seed=seed))
        cols = np.column_stack([np.arange(steps) * dt + dt, rec_phase, rec_poses.reshape(steps, 4 * n)])
        names = ",".join(f"x_{i},y_{i},theta_{i},on_{i}" for i in range(n))
        np.savetxt(path, cols, fmt="%.17g", delimiter=",", header=f"t_s,phase,{names}")
    out["min_separation_m"] = round(min_sep, 3)
    return out


def _settle(ts: np.ndarray, ok: np.ndarray, start: float) -> float | None:
    """Time from ``start`` after which ``ok`` holds to the end (``None`` if not at the end)."""
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return round(float(ts[bad[-1]]) - start, 1) if bad.size else 0.0


def worst(results: list[dict[str, object]]) -> dict[str, object]:
    """Per phase the worst value of each metric over the seeds (``None`` settle times win)."""
    out: dict[str, object] = {"seeds": [r["seed"] for r in results]}
    for key in [k for k in results[0] if k.startswith("phase") and k != "phases_s"]:
        phs = [r[key] for r in results]
        agg: dict[str, object] = {}
        for name in phs[0]:  # type: ignore[union-attr]
            vals = [ph[name] for ph in phs]  # type: ignore[index]
            agg[name] = None if any(v is None for v in vals) else max(vals)
        out[key] = agg
    out["pair_contacts"] = max(int(r["pair_contacts"]) for r in results)  # type: ignore[call-overload]
    out["min_separation_m"] = min(float(r["min_separation_m"]) for r in results)  # type: ignore[arg-type]
    return out


def markdown(results: list[dict[str, object]]) -> str:
    """Per seed and phase (numbered from 1): the final errors, the two settle times, contacts."""
    rows = ["| seed | phase | centroid (mm) | covariance (%) | e (%) | within --accept after (s) "
            "| within --margin after (s) | pair contacts | closest centres in the run (m) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for key in [k for k in r if k.startswith("phase") and k != "phases_s"]:
            ph = r[key]
            rows.append(f"| {r['seed']} | {int(key[5:]) + 1} | {ph['centroid_mm']:.1f} | "  # type: ignore[index]
                        f"{ph['covariance_pct']:.2f} | {ph['final_error_pct']:.2f} | "  # type: ignore[index]
                        f"{ph['accept_s']} | {ph['margin_s']} | {ph['pair_contacts']} | "  # type: ignore[index]
                        f"{r['min_separation_m']} |")
    return "\n".join(rows)


def _main(argv: Any = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(SCENARIO), help="scenario YAML (default: epuck_experiment)")
    ap.add_argument("--controller", choices=sorted(control.FIRST_ORDER_LAWS), help="default: the scenario's")
    ap.add_argument("--estimate", choices=["PI", "central", "lagged"], default="PI")
    ap.add_argument("--exchange", choices=["ledger", "plain"], default="ledger",
                    help="PI exchange: the agents' edge ledger (default) or the thesis's plain states")
    ap.add_argument("--sensing", choices=["truth", "camera"], default="truth",
                    help="each agent's pose: the true one, or its PoseFilter fed by the noisy camera")
    ap.add_argument("--gamma", type=float, help="PI forgetting (1/s), default: the scenario's")
    ap.add_argument("--a0", type=float, help="default: the scenario's")
    ap.add_argument("--b0", type=float, help="default: the scenario's")
    ap.add_argument("--lam", type=float, nargs=5, help="Lambda diagonal in the scenario's units (mm)")
    ap.add_argument("--gam", type=float, nargs=5,
                    help="the goal's gamma_diag in the scenario's units (mm): Gamma, or W for first_order_central")
    ap.add_argument("--area", type=float, nargs=4, help="start area x0 x1 y0 y1 (m), default: the scenario's")
    ap.add_argument("--placement", choices=["scenario", "own"], default="scenario",
                    help="start poses: the simulator's for the seed (default) or this script's earlier ones")
    ap.add_argument("--diff-noise", type=float, default=0.0, help="per-agent estimate error (m^2)")
    ap.add_argument("--output", choices=["own", "neighbourhood"], default="own",
                    help="PI: the own estimate, or its mean with the neighbours' last ones")
    ap.add_argument("--warmup", type=float, default=0.0, help="robots hold still for the first T s")
    ap.add_argument("--deadband", type=float, default=0.0,
                    help="stop while the own estimate's relative goal error is below this, resume above twice it")
    ap.add_argument("--broadcast-hz", type=float, help="default: the scenario's")
    ap.add_argument("--stagger", choices=["scenario", "id", "random", "off"], default="scenario",
                    help="broadcast slots: the scenario's agent.broadcast_stagger (default; true = id: robot k "
                         "on the cycles k mod k_b, as the agents do), a random slot per robot, or all in one cycle")
    ap.add_argument("--loss", type=float, help="packet loss, default: the scenario's")
    ap.add_argument("--timeout", type=float, help="neighbour timeout (s), default: the scenario's")
    ap.add_argument("--phases", type=float, nargs="+", help="phase lengths (s), default: the scenario's time-line")
    ap.add_argument("--seeds", type=int, nargs="+", help="seeds (default: the scenario's)")
    ap.add_argument("--seed", type=int, help="one seed (same as --seeds SEED)")
    ap.add_argument("--accept", type=float, nargs=3, default=[30.0, 5.0, 3.0],
                    help="centroid (mm), covariance (%%), e (%%) for accept_s")
    ap.add_argument("--margin", type=float, nargs=3, default=[15.0, 2.5, 1.5],
                    help="centroid (mm), covariance (%%), e (%%) for margin_s")
    ap.add_argument("--markdown", action="store_true", help="print the per-seed table instead of JSON")
    ap.add_argument("--trace", help="write every step's errors to this CSV ({seed} is replaced by the seed)")
    ap.add_argument("--poses", help="write every robot's true pose after each step to this CSV ({seed} as --trace)")
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args(argv)
    seeds = args.seeds or ([args.seed] if args.seed is not None else [load_scenario(args.scenario).seed])
    results = []
    for seed in seeds:
        res = run(args, seed)
        results.append(res)
        if not args.markdown:
            print(json.dumps(res), flush=True)
    if args.markdown:
        print(markdown(results))
    elif len(results) > 1:
        print(json.dumps({"worst": worst(results)}))
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("epuck_offline", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
