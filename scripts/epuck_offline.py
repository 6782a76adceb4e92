"""Offline what-if study of the e-puck formation loop (not a test, not the demo).

``./scripts/swarm exec python scripts/epuck_offline.py [options]`` runs the closed loop of
``epuck_experiment`` synchronously in one process - the same core functions the agents call
(law 5.32, avoidance 5.42-5.43, the exact off-axis transform, wheel saturation, the arena's
contact resolution) - about 60x faster than the multi-process run, so that gains and
estimate models can be compared in seconds. Simplifications: kinematic unicycles (no step
quantization, drift or camera: every agent knows its pose), one synchronous clock, and the
thesis's plain exchange for the PI estimator (2.5 Hz broadcasts, each packet lost with
``--loss``; neighbours' last packets held).

Known duplication (kept so that the README's numbers stay reproducible): the start placement
is this script's own (not ``scenario.initial_poses``, so the robots start elsewhere than in the
demo with the same seed), and the PI step is written out inline (the same exact-factor update
as ``ConsensusEstimator.step`` without its stability cap, which the e-puck gains never reach).

``--estimate`` chooses what each agent's controller is fed:

* ``PI``: the agent's own PI estimate (the thesis's estimator, forward-exact steps);
* ``central``: the true f of the active robots (no lag, no disagreement);
* ``lagged``: one estimate shared by all, the true mean low-passed with 1/gamma - the PI
  estimator's network mean without the agents' disagreement.

``--diff-noise S`` adds to every agent's estimate its own Ornstein-Uhlenbeck error (standard
deviation S m^2 on the second moments, S/30 m on the centroid, correlation time 10 s).
Controller variants: ``--output neighbourhood`` feeds a PI agent the mean of its own and its
neighbours' last estimates; ``--deadband D`` stops a robot while its own estimate's relative
goal error is below D and restarts it above 2 D; ``--warmup T`` holds every robot still for
the first T s while the estimators run.
``--lam`` / ``--gam`` replace the Lambda / Gamma diagonals (mm units), ``--area`` the start area.
Goal error is relative, in the scenario's mm units, from the simulated ground truth; every
phase also reports the centroid's distance from the goal's (m) and the error in SI units.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from swarm_agent_pkg.core import avoidance, formation, motion
from swarm_sim_pkg.core.arena import Arena

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "swarm_sim_pkg" / "scenarios" / "epuck_experiment.yaml"
OFFSET = motion.DEFAULT_OFFSET


def _placement(rng: np.random.Generator, n: int, area: list[float], min_sep: float) -> np.ndarray:
    pts: list[np.ndarray] = []
    while len(pts) < n:
        c = np.array([rng.uniform(area[0], area[1]), rng.uniform(area[2], area[3])])
        if all(np.hypot(*(c - q)) >= min_sep for q in pts):
            pts.append(c)
    return np.array(pts)


def run(args: argparse.Namespace) -> dict[str, object]:
    sc = yaml.safe_load(Path(args.scenario).read_text())
    ag = sc["agent"]
    gamma = args.gamma if args.gamma is not None else float(ag["gamma"])
    a0 = args.a0 if args.a0 is not None else float(ag["a0"])
    b0 = args.b0 if args.b0 is not None else float(ag["b0"])
    lam_mm = args.lam if args.lam is not None else sc["goal"]["lambda_diag"]
    gam_mm = args.gam if args.gam is not None else sc["goal"]["gamma_diag"]
    g_si = formation.gains_mm_to_m(gam_mm)
    l_si = formation.gains_mm_to_m(lam_mm)
    goals = [formation.moments_mm_to_m(sc["goal"]["f_star"])]
    goals += [formation.moments_mm_to_m(ev["goal"]["f_star"]) for ev in sc["events"] if "goal" in ev]
    off = [k for ev in sc["events"] for k in ev.get("robots_off", [])]
    rng = np.random.default_rng(args.seed)
    n = int(sc["robots"]["count"])
    xy = _placement(rng, n, args.area or sc["robots"]["area"], float(sc["robots"]["min_separation"]))
    th = rng.uniform(-math.pi, math.pi, n)
    arena = Arena(width=float(sc["arena"]["width"]), height=float(sc["arena"]["height"]))
    contacts = arena.init_contacts(n)
    cfg = avoidance.AvoidanceConfig(safe_dist=float(ag["safe_dist"]), alpha_wt=float(ag["alpha_wt"]))
    dt = 1.0 / float(ag["rate_hz"])
    every = round(float(ag["rate_hz"]) / (args.broadcast_hz or float(ag["broadcast_hz"])))
    active = np.ones(n, dtype=bool)

    def refs() -> np.ndarray:
        out: np.ndarray = xy + OFFSET * np.column_stack([np.cos(th), np.sin(th)])
        return out

    phi = formation.moments(refs())
    v, w = phi.copy(), np.zeros_like(phi)
    held_v, held_w = np.repeat(v[None], n, 0), np.repeat(w[None], n, 0)
    held_r = np.repeat(refs()[None], n, 0)
    lagged = phi.mean(0)
    ou = np.zeros((n, 5))
    holding = np.zeros(n, dtype=bool)
    scale = np.array([1 / 30, 1 / 30, 1.0, 1.0, 1.0]) * args.diff_noise
    bounds = np.cumsum(args.phases)
    samples: list[tuple[int, float]] = []
    min_sep = math.inf
    decay = math.exp(-gamma * dt)
    h = (1.0 - decay) / gamma
    for k in range(round(float(bounds[-1]) / dt)):
        t = k * dt
        phase = int(np.searchsorted(bounds, t, side="right"))
        if phase >= 2 and active[off].any():
            active[off] = False
        f_star = goals[min(phase, len(goals) - 1)]
        r = refs()
        phi = formation.moments(r)
        if k % every == 0:
            ii, jj = np.nonzero((rng.random((n, n)) >= args.loss) & active[None, :])
            held_v[ii, jj], held_w[ii, jj], held_r[ii, jj] = v[jj], w[jj], r[jj]
        nv, nw = v.copy(), w.copy()
        for i in np.nonzero(active)[0]:
            nb = [j for j in range(n) if j != i and active[j]]
            dv, dw = (v[i] - held_v[i, nb]).sum(0), (w[i] - held_w[i, nb]).sum(0)
            nv[i] = decay * v[i] + (1.0 - decay) * phi[i] - h * (a0 * dv - b0 * dw)
            nw[i] = w[i] - dt * b0 * dv
        v, w = nv, nw
        lagged = lagged + (1.0 - decay) * (phi[active].mean(0) - lagged)
        if args.estimate == "PI" and args.output == "neighbourhood":
            y = v.copy()
            for i in np.nonzero(active)[0]:
                nb = [j for j in range(n) if j != i and active[j]]
                y[i] = (v[i] + held_v[i, nb].sum(0)) / (len(nb) + 1)
        elif args.estimate == "PI":
            y = v.copy()
        elif args.estimate == "lagged":
            y = np.repeat(lagged[None], n, 0)
        else:
            y = np.repeat(phi[active].mean(0)[None], n, 0)
        if args.diff_noise:
            c = math.exp(-dt / 10.0)
            ou = c * ou + math.sqrt(1.0 - c * c) * rng.normal(size=(n, 5)) * scale
            y = y + ou
        vel = formation.first_order_velocity(r, y, f_star, g_si, l_si)
        if t < args.warmup:
            vel[:] = 0.0
        if args.deadband:
            est = np.array([formation.relative_error(formation.moments_m_to_mm(y[i]), formation.moments_m_to_mm(f_star))
                            for i in range(n)])
            holding = np.where(holding, est < 2.0 * args.deadband, est < args.deadband)
            vel[holding] = 0.0
        fwd, turn = np.zeros(n), np.zeros(n)
        for i in np.nonzero(active)[0]:
            nb = [j for j in range(n) if j != i and active[j]]
            vi = avoidance.avoid(r[i], vel[i], held_r[i, nb], config=cfg).velocity
            fwd[i], turn[i] = motion.saturate_unicycle(*motion.reference_velocity_to_unicycle(th[i], vi))
        prev = xy.copy()
        straight = np.abs(turn) < 1e-9
        safe_turn = np.where(straight, 1.0, turn)
        th_new = th + turn * dt
        dx = np.where(straight, fwd * dt * np.cos(th), fwd / safe_turn * (np.sin(th_new) - np.sin(th)))
        dy = np.where(straight, fwd * dt * np.sin(th), -fwd / safe_turn * (np.cos(th_new) - np.cos(th)))
        res = arena.resolve(xy + np.column_stack([dx, dy]), contacts, previous=prev, active=active)
        xy, th, contacts = res.positions, th_new, res.contacts
        f_true = formation.moments(refs()[active]).mean(0)
        samples.append((phase, formation.relative_error(formation.moments_m_to_mm(f_true),
                                                        formation.moments_m_to_mm(f_star)),
                        float(np.hypot(*(f_true[:2] - f_star[:2]))), formation.relative_error(f_true, f_star)))
        pa = xy[active]
        d = np.hypot(pa[:, None, 0] - pa[None, :, 0], pa[:, None, 1] - pa[None, :, 1])
        min_sep = min(min_sep, float((d + 9.0 * np.eye(len(pa))).min()))
        if args.progress and k % round(50.0 / dt) == 0:
            print(f"t = {t:6.0f} s  phase {phase}  e = {100 * samples[-1][1]:6.2f} %", file=sys.stderr)
    out: dict[str, object] = {"estimate": args.estimate, "gamma": gamma, "a0": a0, "b0": b0,
                              "lambda_mm": list(lam_mm), "gamma_mm": list(gam_mm), "seed": args.seed}
    for p in range(len(args.phases)):
        e = np.array([s[1] for s in samples if s[0] == p])
        above = np.nonzero(e > 0.02)[0]
        settle = None if e[-1] > 0.02 else (float(above[-1] + 1) * dt if above.size else 0.0)
        last = [s for s in samples if s[0] == p][-1]
        out[f"phase{p}"] = {"final_error_pct": round(100 * float(e[-1]), 2), "settle_s": settle,
                            "centroid_error_m": round(last[2], 3), "final_error_si_pct": round(100 * last[3], 1)}
    out["pair_contacts"] = int(contacts.total_pair_contacts)
    out["min_separation_m"] = round(min_sep, 3)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(SCENARIO), help="scenario YAML (default: epuck_experiment)")
    ap.add_argument("--estimate", choices=["PI", "central", "lagged"], default="PI")
    ap.add_argument("--gamma", type=float, help="PI forgetting (1/s), default: the scenario's")
    ap.add_argument("--a0", type=float, help="default: the scenario's")
    ap.add_argument("--b0", type=float, help="default: the scenario's")
    ap.add_argument("--lam", type=float, nargs=5, help="Lambda diagonal in mm units, default: the scenario's")
    ap.add_argument("--gam", type=float, nargs=5, help="Gamma diagonal in mm units, default: the scenario's")
    ap.add_argument("--area", type=float, nargs=4, help="start area x0 x1 y0 y1 (m), default: the scenario's")
    ap.add_argument("--diff-noise", type=float, default=0.0, help="per-agent estimate error (m^2)")
    ap.add_argument("--output", choices=["own", "neighbourhood"], default="own",
                    help="PI: the own estimate, or its mean with the neighbours' last ones")
    ap.add_argument("--warmup", type=float, default=0.0, help="robots hold still for the first T s")
    ap.add_argument("--deadband", type=float, default=0.0,
                    help="stop while the own estimate's relative goal error is below this, resume above twice it")
    ap.add_argument("--broadcast-hz", type=float, help="default: the scenario's")
    ap.add_argument("--loss", type=float, default=0.2)
    ap.add_argument("--phases", type=float, nargs=3, default=[500.0, 500.0, 500.0], help="phase lengths (s)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args()
    print(json.dumps(run(args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
