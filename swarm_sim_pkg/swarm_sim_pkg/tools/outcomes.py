"""A run's outcome: the checks before it starts (``preflight``, ``check_out``, ``check_seed``,
``check_robots``), which process ends fail it (``death``), which thresholds it missed
(``failures``), and its summary lines (``summarize``, ``seeds_summary``). Exit codes:
``swarm_common.cli``.
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

import numpy as np

from swarm_sim_pkg.core.scenario import SEED_MAX, Scenario, ScenarioError
from swarm_sim_pkg.tools.launch import Child, Run, robot_ids


def param_origin(name: str, estimator: str | None) -> str:
    """The scenario key (or flag) an agent parameter comes from, for messages."""
    if name == "estimator" and estimator:
        return "--estimator"
    for prefix, section in (("conn_", "connectivity"), ("loc_", "localization")):
        if name.startswith(prefix):
            return f"{section}.{name[len(prefix):]}"
    named = {"robot_model": "robot_model", "lambda_diag": "goal.lambda_diag", "tasks": "tasks",
             "leaders": "connectivity.leaders", "leader_velocity": "connectivity.leader_velocity"}
    return named.get(name, f"agent.{name}")


def preflight(run: Run, seed: int) -> None:
    """Build, ROS-free, what the processes would build from this run's values, with the consumers'
    own checks: every agent (``Agent(AgentConfig.from_params(...))`` on the parameters its node
    will be given, as the node does) and the simulator's initial placement (the same seed).
    Raises ``ScenarioError`` naming the scenario key, before any process starts."""
    from swarm_agent_pkg.core.agent import Agent, AgentConfig
    from swarm_common.validate import CoreValueError
    from swarm_sim_pkg.core.scenario import initial_poses

    sc = run.sc
    for k in robot_ids(sc):
        try:
            Agent(AgentConfig.from_params(run.agent_params(k)))
        except CoreValueError as exc:
            name = str(exc).split(":", 1)[0]
            raise ScenarioError(f"{sc.path}: '{param_origin(name, run.estimator)}': robot {k}'s agent would refuse "
                                f"it: {exc}") from exc
    if run.backend != "epuck":
        initial_poses(sc, np.random.default_rng(seed))  # ScenarioError: the robots do not fit in robots.area


def check_robots(path: Path, sc: Scenario, say: Any) -> dict[int, str]:
    """The robots file's ports, every one of which answered ``V`` (else ``ScenarioError``)."""
    from epuck_bridge_pkg.robots import RobotsFileError, check_ports, load_robots_file

    try:
        ports = load_robots_file(path, range(sc.n_robots))
    except RobotsFileError as exc:
        raise ScenarioError(str(exc)) from exc
    say(f"asking {len(ports)} robots for their firmware version (V)")
    answers = check_ports(ports)
    bad = {k: v for k, v in answers.items() if not isinstance(v, str)}
    for k, v in answers.items():
        say(f"  robot {k} on {ports[k]}: {v if isinstance(v, str) else f'NO ANSWER: {v}'}")
    if bad:
        raise ScenarioError(f"{path}: robot(s) {', '.join(map(str, bad))} did not answer V: "
                            + "; ".join(str(v) for v in bad.values()))
    return ports


# ---------------------------------------------------------------- outcomes
class ProcessDiedError(RuntimeError):
    """A process of the run ended before the run's end in a way that fails it (``death``)."""


def check_seed(seed: object, where: str = "--seed") -> int:
    """``seed`` as an int in ``[0, SEED_MAX]`` (else ``ScenarioError`` naming ``where``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(f"'{where}' must be an integer in [0, {SEED_MAX}] (the radio, camera and target sensor "
                            f"use seed + 1 .. + 3), got {seed!r}")
    return seed


LOST_SIGNALS = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT)
"""An agent or bridge process ended by one of these from outside the run is a robot lost (the
swarm goes on without it: the killed-agent behaviour); ending by itself with a nonzero code, or by
a crash signal (SIGSEGV, SIGABRT ...), is a failure of the run (exit code 3). Essential processes
(recorder, simulator or emulator, radio, localizer, target sensor) fail the run however they end."""


def death(c: Child, code: int) -> str | None:
    """Why process ``c``'s end (``code``) fails the run, or None for a robot lost (``LOST_SIGNALS``)."""
    if not c.essential and code < 0 and -code in [int(s) for s in LOST_SIGNALS]:
        return None
    how = f"was killed by {signal.Signals(-code).name}" if code < 0 and -code in signal.valid_signals() \
        else f"exited with code {code}"
    return f"{c.name} {how} before the run's end; see {c.log.name}"


def check_out(out: Path, *, force: bool) -> None:
    """Refuse an output path that exists and is not an empty directory (``force``: replace a previous
    run's output whole); a run never writes into, nor analyses, another run's files."""
    import shutil

    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir():
        raise ScenarioError(f"--out {out}: exists and is not a directory")
    entries = sorted(q.name for q in out.iterdir())
    if not entries:
        return
    if not force:
        raise ScenarioError(f"--out {out}: already exists and holds {', '.join(entries[:4])}"
                            f"{' ...' if len(entries) > 4 else ''}; choose another directory, or add --force to "
                            f"replace it")
    marks = {"run.json", "bag", "scenario.yaml", "seeds.json", "metrics.json"}
    if not marks & set(entries) and not any(e.startswith("seed-") for e in entries):
        raise ScenarioError(f"--out {out}: --force replaces only a previous run's output (run.json, bag/ ...), "
                            f"and this directory holds none; not removing it")
    shutil.rmtree(out)


def failures(metrics: dict[str, Any], sc: Scenario) -> list[str]:
    """What missed the scenario's thresholds: a phase whose final e is above ``metrics.pass_threshold``
    (or was never measured), a connectivity run that fell below ``connectivity.floor`` or apart."""
    out = []
    if sc.has_formation:
        limit = float(sc.section("metrics")["pass_threshold"])
        for ph in metrics.get("phases", []):
            fe = ph.get("final_error")
            if fe is None or not fe <= limit:
                out.append(f"phase {ph.get('index')}: final e "
                           f"{'not measured' if fe is None else f'{100 * fe:.2f} %'} > {100 * limit:g} %")
    conn = metrics.get("connectivity")
    if conn and "lambda2_min" in conn:
        floor = float(conn.get("floor") or 0.0)
        if conn.get("ever_disconnected"):
            out.append(f"connectivity: disconnected at {conn.get('first_disconnected_t')} s")
        elif floor > 0 and not float(conn["lambda2_min"]) >= floor:
            out.append(f"connectivity: true lambda_2 fell to {conn['lambda2_min']:.4g} < floor {floor:g}")
    return out


def summarize(metrics: dict[str, Any], sc: Scenario, say: Any) -> None:
    from swarm_sim_pkg.core.epuck import EpuckModel
    from swarm_sim_pkg.tools.analyze import unit_text

    limit = float(sc.section("metrics")["pass_threshold"])
    scale = float(sc.section("units")["length_scale"])
    unit = unit_text(scale) + (" (the scenario's units.length_scale)" if scale != 1.0 else "")
    for ph in metrics.get("phases", []):
        fe = ph.get("final_error")
        st = ph.get("time_to_settle")
        ok = fe is not None and fe <= limit
        si, cen, cov = ph.get("final_error_si"), ph.get("final_centroid_error"), ph.get("final_covariance_error")
        say(f"phase {ph.get('index')} [{ph.get('t_start', 0):.0f}, {ph.get('t_end', 0):.0f}] s: "
            f"final e = {100 * fe if fe is not None else float('nan'):.2f} % {unit} "
            f"({'<=' if ok else '>'} {100 * limit:g} %), settled "
            f"{f'{st:.0f} s after the phase began' if st is not None else 'never'}; "
            f"centroid off by {1000 * cen if cen is not None else float('nan'):.1f} mm, covariance off by "
            f"{100 * cov if cov is not None else float('nan'):.2f} %; in SI e = "
            f"{100 * si if si is not None else float('nan'):.2f} %")
    run = metrics.get("run", {})
    sep = run.get("min_separation")
    if isinstance(sep, dict) and sep.get("distance") is not None:
        contacts = run.get("contacts")
        say(f"closest approach: {1000 * sep['distance']:.1f} mm between the centres of robots "
            f"{' and '.join(map(str, sep.get('ids', [])))} at t = {sep.get('t', float('nan')):.1f} s"
            + (f" (touching at {1000 * 2 * EpuckModel().body_radius:.0f} mm)" if sc.robot_model == "epuck" else "")
            + f"; contacts: {'n/a' if contacts is None else f'{contacts:.0f}'}")
    conn = metrics.get("connectivity")
    if conn and "lambda2_min" in conn:
        worst = conn.get("worst", {})

        def num(v: Any, fmt: str) -> str:
            return format(v, fmt) if isinstance(v, (int, float)) else "n/a"

        cut = (f"DISCONNECTED at {num(conn.get('first_disconnected_t'), '.1f')} s" if conn.get("ever_disconnected")
               else "never disconnected")
        above = num(100 * (conn.get("fraction_above_floor") or 0), ".1f")
        worst_e = num(100 * (worst.get("final_rel_error") or 0), ".2f")
        say(f"connectivity: true lambda_2 min {num(conn.get('lambda2_min'), '.4g')} (floor "
            f"{num(conn.get('floor'), 'g')}, above it {above} % of the run), final "
            f"{num(conn.get('lambda2_final'), '.4g')}; {cut}; every estimate within "
            f"{100 * float(conn.get('tolerance') or 0):g} % after {num(worst.get('within_t'), '.1f')} s, "
            f"worst final error {worst_e} %")
    for tgt in (metrics.get("localization") or {}).get("targets", []):
        agents = tgt.get("agents", [])
        fr = [a.get("P_within_tolerance_fraction") for a in agents if a.get("P_within_tolerance_fraction") is not None]
        gaps = ", ".join(f"{g:.0f}" for g in tgt.get("gaps_deg", []))
        say(f"target {tgt['id']}: sensors {tgt.get('group')}, bearing gaps {gaps} deg, spread "
            f"{tgt.get('spread', float('nan')):.3f}, ranges off a1 by up to "
            f"{100 * max(tgt.get('range_rel_error') or [float('nan')]):.1f} %; estimate error <= "
            f"{1000 * (tgt.get('error_bound_m') or float('nan')):.1f} mm after the transient; P_i within "
            f"{100 * float(metrics['localization'].get('tolerance', 0)):g} % of the centralized P "
            f"{100 * min(fr) if fr else float('nan'):.1f} % of the time (worst agent)")
    rtf = metrics.get("run", {}).get("achieved_rtf")
    say(f"real-time factor achieved: {rtf if rtf is not None else float('nan'):.2f}")


PHASE_KEYS = (("final_error", "e", 100.0, "%"), ("final_centroid_error", "centroid", 1000.0, "mm"),
              ("final_covariance_error", "covariance", 100.0, "%"))
"""Per-phase results the multi-seed summary takes the worst case of: key, label, factor, unit."""


def seeds_summary(results: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """The per-phase worst case over runs of one scenario with different seeds.

    ``results`` maps seed -> that run's metrics.json. A missing value (a run stopped early,
    a phase never reached) counts as the worst and is reported as None.
    """
    n_phases = max((len(m.get("phases", [])) for m in results.values()), default=0)
    phases: list[dict[str, Any]] = []
    for i in range(n_phases):
        row: dict[str, Any] = {"index": i, "per_seed": {}}  # 0-based, as in metrics.json
        for key, _, _, _ in PHASE_KEYS:
            vals: list[float | None] = []
            for seed, m in results.items():
                ph = m.get("phases", [])
                v = ph[i].get(key) if i < len(ph) else None
                row["per_seed"].setdefault(str(seed), {})[key] = v
                vals.append(v)
            row[f"worst_{key}"] = None if any(v is None for v in vals) else max(float(v) for v in vals if v is not None)
        phases.append(row)
    return {"seeds": sorted(results), "phases": phases}


def fmt_scaled(v: Any, factor: float) -> str:
    """``factor * v`` to two decimals, ``n/a`` for a missing value (the seeds table)."""
    return "n/a" if v is None else f"{factor * float(v):.2f}"

