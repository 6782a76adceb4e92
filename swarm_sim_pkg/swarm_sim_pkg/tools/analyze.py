"""``python -m swarm_sim_pkg.tools.analyze BAG --out DIR [--events JSON] [--conn-*]``: metrics and plots of a run.

Reads the bag (``/sim/ground_truth``, ``/swarm/goal``, every ``swarm_msgs/AgentEstimate``
topic (``/epuck_<k>/estimate``), ``/radio/stats``, ``/radio/state`` and, if present,
``/sim/contacts``), computes the run's metrics (``swarm_sim_pkg.core.metrics``: per phase the
settle time of the relative goal error ``e(t)`` at 2 %, the final error, the final centroid
error (m) and relative covariance error (``final_centroid_error``, ``final_covariance_error``),
the spread of the agents' estimates, the closest approach, contacts, radio counts) and writes
``DIR/metrics.json`` and ``DIR/*.png`` (``swarm_sim_pkg.plots``).

Without ``/sim/ground_truth`` (real e-pucks: no simulator) the true poses are the overhead
camera's ``/epuck_<k>/camera_pose`` topics, sampled and held on a common time grid
(``rundata.camera_truth``); ``run.truth_source`` in the JSON says which (``"ground_truth"`` or
``"camera_pose"``).

Times in the metrics are seconds on the bag's clock: sim time from 0 when the recorder ran on
sim time, else seconds since the bag's first message (``bag.t0_ns`` in the JSON). Messages
with a header are timed by its stamp (the publisher's clock when it was sent), not by when the
recorder received them, which lags under load (``--stamps receive`` for receive times).

A run without ``/swarm/goal`` (no formation task) has no phases: ``phases`` is empty,
``run.has_goal`` false, and the rest (run totals, connectivity) is still computed.

Connectivity (thesis Ch. 4; ``swarm_sim_pkg.core.connectivity_metrics``): with ``connectivity``
given (``--conn-*`` options), or when the agents' estimates carry ``lambda2`` blocks, the JSON
gets a ``connectivity`` section (the true lambda_2 of the radio graph over the run from the
ground truth and ``/radio/state``, disconnections, the time above the floor, every agent's
estimate against the truth; keys in ``connectivity_metrics.connectivity_summary``) and
``DIR/connectivity.png`` (``plots.plot_connectivity``). Its ``radius`` defaults to the radio
range of the first ``/radio/state`` when finite, ``epsilon`` to 0.01, ``floor`` to 0,
``tolerance`` to 0.05; ``config_source`` says what was given. Without ``connectivity`` and
with no radius to be had, the section holds only ``error`` (why) and ``agents`` (their ids).

Events (JSON: a list, or ``{"events": [...]}``) split phases: each is a number (time, s) or an
object with ``t`` and optionally ``label`` / ``kind`` (the runner's time-line entries). A
time-line goal event and the goal message it causes, recorded a moment later, start one
phase, not two (``--merge-window``, default 1 s).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from swarm_common import cli
from swarm_sim_pkg import bagio, plots, rundata
from swarm_sim_pkg.core import connectivity_metrics as cm
from swarm_sim_pkg.core import localization_metrics as lm
from swarm_sim_pkg.core import metrics
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries
from swarm_sim_pkg.core.metrics import Event, Goals, MetricsError, PhaseSummary

__all__ = ["CONNECTIVITY_KEYS", "AnalyzeError", "analyze", "connectivity_config", "load_events", "main"]

CONNECTIVITY_KEYS = ("radius", "epsilon", "floor", "tolerance")
"""The keys ``analyze``'s ``connectivity`` mapping may have (each optional; ``None`` = default)."""


class AnalyzeError(ValueError):
    """The bag or the events cannot be analysed; the message says what was expected."""


def load_events(events: str | Path | Sequence[Any] | Mapping[str, Any] | None) -> list[Event]:
    """Events from a JSON file, JSON text, or already parsed data (see the module docstring)."""
    if events is None:
        return []
    data: Any = events
    if isinstance(events, Path) or (isinstance(events, str) and Path(events).is_file()):
        data = json.loads(Path(events).read_text())
    elif isinstance(events, str):
        try:
            data = json.loads(events)
        except json.JSONDecodeError as exc:
            raise AnalyzeError(f"events: expected a JSON file or JSON text, got {events!r}: {exc}") from exc
    if isinstance(data, Mapping):
        data = data.get("events", None)
    if not isinstance(data, Sequence) or isinstance(data, str):
        raise AnalyzeError(f"events: expected a list of events, got {type(data).__name__}")
    out = []
    for k, item in enumerate(data):
        if isinstance(item, int | float) and not isinstance(item, bool):
            out.append(Event(float(item)))
        elif isinstance(item, Mapping) and isinstance(item.get("t"), int | float):
            label = str(item.get("label") or item.get("kind") or "event")
            out.append(Event(float(item["t"]), label))
        else:
            raise AnalyzeError(f"events[{k}]: expected a time or an object with a numeric 't', got {item!r}")
    return out


def connectivity_config(
    connectivity: Mapping[str, float | None] | None, radio: cm.RadioStates | None,
) -> tuple[cm.ConnectivityConfig, dict[str, str]]:
    """The connectivity metrics' configuration: the given values, defaults for the rest.

    Args:
        connectivity: ``{radius (m), epsilon, floor, tolerance}``, any of them missing or
            ``None``; ``None``: all defaults.
        radio: the bag's radio states; a missing radius is the first state's range when finite.

    Returns:
        The configuration and ``{key: "given" | "default" | "radio_range"}``.

    Raises:
        AnalyzeError: an unknown key, a value no configuration has, or no radius to be had.
    """
    given = dict(connectivity or {})
    unknown = sorted(set(given) - set(CONNECTIVITY_KEYS))
    if unknown:
        raise AnalyzeError(f"connectivity: expected keys among {', '.join(CONNECTIVITY_KEYS)}, got {unknown[0]!r}")
    vals: dict[str, float] = {}
    source: dict[str, str] = {}
    defaults = {"epsilon": cm.DEFAULT_EPSILON, "floor": 0.0, "tolerance": cm.DEFAULT_TOLERANCE}
    for key in CONNECTIVITY_KEYS:
        v = given.get(key)
        if v is not None:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise AnalyzeError(f"connectivity[{key!r}]: expected a number, got {v!r}")
            vals[key], source[key] = float(v), "given"
        elif key in defaults:
            vals[key], source[key] = defaults[key], "default"
    if "radius" not in vals:
        first = None if radio is None else float(radio.range_m[0])
        if first is None or not math.isfinite(first):
            why = "the bag has no /radio/state" if first is None else "the radio's first range is unlimited"
            raise AnalyzeError(f"connectivity['radius']: expected a radius (m) for the Gaussian weights, got none, "
                               f"and {why} (pass connectivity={{'radius': ...}} or --conn-radius)")
        vals["radius"], source["radius"] = first, "radio_range"
    try:
        return cm.ConnectivityConfig(**vals), source
    except MetricsError as exc:
        raise AnalyzeError(f"connectivity: {exc}") from exc


def analyze(
    bag_path: str | Path,
    out_dir: str | Path,
    *,
    events: str | Path | Sequence[Any] | Mapping[str, Any] | None = None,
    h: float = 0.035,
    settle_threshold: float = metrics.DEFAULT_TOL,
    merge_window: float = 1.0,
    fig5: bool | None = None,
    run_info: Mapping[str, Any] | None = None,
    t0_ns: int | None = None,
    stamps: str = "header",
    make_plots: bool = True,
    length_scale: float = 1.0,
    connectivity: Mapping[str, float | None] | None = None,
    localization: lm.LocalizationConfig | None = None,
) -> dict[str, Any]:
    """Metrics (``out_dir/metrics.json``) and plots (``out_dir/*.png``) of a recorded run.

    Args:
        bag_path: the run's bag directory.
        out_dir: output directory (created).
        events: phase-splitting events (list, ``{"events": [...]}``, JSON text or file).
        h: reference-point offset (m); 0 for point robots (statistics of the centres).
        settle_threshold: ``e`` at or below this counts as settled (0.02 = 2 %).
        merge_window: phase boundaries closer than this (s) are one (see ``metrics.phases``).
        fig5: also write ``fig5.png`` (Figs. 5.2-5.4); default: when ``run_info["scenario"]``
            starts with ``fig5``.
        run_info: the runner's record of the run; stored under ``run_info``, and its keys the
            metrics do not have are copied into ``run`` (e.g. ``achieved_rtf``).
        t0_ns: time origin (default: see ``rundata.load_run``).
        stamps: ``"header"`` (messages timed by their header stamps, default) or ``"receive"``
            (by the recorder's receive times); see ``rundata.load_run``.
        make_plots: write the PNGs.
        length_scale: unit (m) of the goal error ``e`` (the scenario's ``units.length_scale``;
            see ``core.metrics``); SI errors are reported as well.
        connectivity: ``{radius (m), epsilon, floor, tolerance}`` of the connectivity metrics
            (``connectivity_config``; any key may be missing or ``None``). Given, or when the
            bag has ``lambda2`` estimate blocks, the result has a ``connectivity`` section and
            ``connectivity.png`` is drawn.
        localization: the sensors and the fusion of a localization run
            (``localization_metrics.LocalizationConfig``). Given, the result has a
            ``localization`` section (``localization_metrics.localization_summary`` from the bag's
            ``/sim/targets`` and the agents' ``target_<id>`` / ``target_<id>_P`` blocks) and
            ``localization.png`` and ``localization_uncertainty.png`` are drawn.

    Returns:
        The metrics dict (what ``metrics.json`` holds).

    Raises:
        AnalyzeError: neither ground truth nor camera poses in the bag, bad events, a bad
            ``connectivity`` (or, given, no radius to be had).
    """
    out = Path(out_dir)
    evs = load_events(events)
    try:
        run = rundata.load_run(bag_path, t0_ns=t0_ns, stamps=stamps)
    except bagio.BagError as exc:
        raise AnalyzeError(str(exc)) from exc
    if run.truth is None or run.truth.t.size == 0:
        raise AnalyzeError(f"{bag_path}: expected {rundata.TOPIC_GROUND_TRUTH} or {rundata.TOPIC_CAMERA_POSE} "
                           f"({rundata.TYPE_CAMERA_POSE}) messages for the true poses, found neither")
    summaries = _summaries(run, evs, h, settle_threshold, merge_window, length_scale)
    result: dict[str, Any] = metrics.metrics_dict(
        run.truth, run.goals, estimates=run.estimates, radio=run.radio, contacts=run.contacts,
        events=evs, h=h, tol=settle_threshold, merge_window=merge_window, summaries=summaries,
        length_scale=length_scale,
    )
    result["run"]["truth_source"] = run.truth_source
    result["run"]["has_goal"] = run.goals is not None and run.goals.t.size > 0
    true_conn: cm.TrueConnectivity | None = None
    conn_cfg: cm.ConnectivityConfig | None = None
    if connectivity is not None or cm.BLOCK_LAMBDA2 in run.blocks:
        try:
            conn_cfg, conn_source = connectivity_config(connectivity, run.radio_states)
        except AnalyzeError as exc:
            if connectivity is not None:
                raise
            result["connectivity"] = {"error": str(exc), "agents": run.blocks[cm.BLOCK_LAMBDA2].agents}
        if conn_cfg is not None:
            true_conn = cm.true_connectivity(run.truth, conn_cfg, h=h, radio=run.radio_states)
            section = cm.connectivity_summary(run.truth, conn_cfg, h=h, radio=run.radio_states, blocks=run.blocks,
                                              true=true_conn)
            result["connectivity"] = {"config_source": conn_source, **section}
    loc_data: tuple[lm.TargetTruth, dict[int, BlockSeries], dict[int, BlockSeries]] | None = None
    if localization is not None:
        series = rundata.targets(bag_path, t0_ns=run.t0_ns, stamps=stamps)
        if series is None or series.t.size == 0:
            result["localization"] = {"error": f"{bag_path}: no /sim/targets in the bag"}
        else:
            tt = series.truth()
            est = {t: run.blocks[f"target_{t}"] for t in tt.ids if f"target_{t}" in run.blocks}
            cov = {t: run.blocks[f"target_{t}_P"] for t in tt.ids if f"target_{t}_P" in run.blocks}
            loc_data = (tt, est, cov)
            result["localization"] = lm.localization_summary(run.truth, tt, est, cov, localization, h=h)
    result["bag"] = {
        "path": str(Path(bag_path)),
        "t0_ns": run.t0_ns,
        "stamps": run.stamps,
        "end_s": run.end_s,
        "topics": {t: {"type": mt, "count": n} for t, (mt, n) in sorted(run.topics.items())},
        "goal_messages": 0 if run.goals is None else int(run.goals.t.size),
        "skipped_estimates": run.skipped_estimates,
        "skipped_blocks": run.skipped_blocks,
        "estimate_blocks": sorted(run.blocks),
        "radio_states": 0 if run.radio_states is None else int(run.radio_states.t.size),
    }
    if run_info is not None:
        info = metrics.json_ready(dict(run_info))
        result["run_info"] = info
        if isinstance(info, dict):
            for key, value in info.items():
                result["run"].setdefault(key, value)
    if fig5 is None:
        fig5 = run_info is not None and str(run_info.get("scenario", "")).startswith("fig5")
    files: dict[str, Path] = {}
    if make_plots:
        title = str(run_info.get("scenario")) if run_info and run_info.get("scenario") else None
        files = plots.write_all(out, run.truth, run.goals, run.estimates, h=h, tol=settle_threshold,
                                phases=summaries, fig5=fig5, title=title, length_scale=length_scale)
        if true_conn is not None and conn_cfg is not None:
            files["connectivity"] = plots.plot_connectivity(
                true_conn, run.blocks.get(cm.BLOCK_LAMBDA2), out / "connectivity.png", truth=run.truth,
                floor=conn_cfg.floor, tolerance=conn_cfg.tolerance,
                title=f"{title}: connectivity, estimates vs truth" if title else None)
        if loc_data is not None and localization is not None:
            tt, est, cov = loc_data
            files["localization"] = plots.plot_localization(run.truth, tt, est, out / "localization.png", h=h,
                                                            title=f"{title}: sensors and targets" if title else None)
            files["localization_uncertainty"] = plots.plot_localization_uncertainty(
                run.truth, tt, est, cov, localization, out / "localization_uncertainty.png", h=h)
    result["plots"] = sorted(p.name for p in files.values())
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    return result


def _summaries(run: rundata.RunData, evs: list[Event], h: float, tol: float, window: float,
               length_scale: float) -> list[PhaseSummary]:
    goals: Goals | None = run.goals
    if goals is None or goals.t.size == 0 or run.truth is None:
        return []
    return metrics.phase_summaries(run.truth, goals, estimates=run.estimates, radio=run.radio,
                                   contacts=run.contacts, events=evs, h=h, tol=tol, merge_window=window,
                                   length_scale=length_scale)


def _num(v: Any, fmt: str = ".4g") -> str:
    return format(v, fmt) if isinstance(v, int | float) else "n/a"


def _connectivity_line(c: Mapping[str, Any]) -> str:
    """One line of the connectivity section for the console."""
    if "error" in c:
        return f"connectivity: not computed: {c['error']}"
    gaps = "never disconnected" if not c["ever_disconnected"] else \
        f"disconnected from {c['first_disconnected_t']:.1f} s ({c['disconnected_time']:.1f} s in all)"
    worst = c["worst"]
    within = (f"every agent within {100 * c['tolerance']:g} % from {worst['within_t']:.2f} s"
              if worst["within_t"] is not None else
              f"agents never within {100 * c['tolerance']:g} %: {worst['never_within']}" if worst["never_within"]
              else "no lambda2 estimates")
    return (f"connectivity: true lambda_2 min {_num(c['lambda2_min'])} at {_num(c['lambda2_min_t'], '.1f')} s, "
            f"final {_num(c['lambda2_final'])}, {gaps}, above floor {_num(c['floor'], 'g')} "
            f"{_pct(c['fraction_above_floor'])} of the time; {within}, worst final error "
            f"{_pct(worst['final_rel_error'])}")


def unit_text(length_scale: float) -> str:
    """The unit the goal error e is measured in, for the lines that print it (e depends on it)."""
    return "in SI, metres" if length_scale == 1.0 else f"in units of {length_scale:g} m"


def _pct(v: Any) -> str:
    return f"{100 * v:.2f} %" if isinstance(v, int | float) else "n/a"


def _mm(v: Any) -> str:
    return f"{1000 * v:.0f} mm" if isinstance(v, int | float) else "n/a"


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="analyze", description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path, help="the run's bag directory")
    ap.add_argument("--out", type=Path, required=True, help="output directory for metrics.json and PNGs")
    ap.add_argument("--events", default=None, help="events: a JSON file or JSON text")
    ap.add_argument("--h", type=float, default=0.035, help="reference-point offset (m), 0 for point robots")
    ap.add_argument("--tol", type=float, default=metrics.DEFAULT_TOL, help="settle threshold (default 0.02)")
    ap.add_argument("--merge-window", type=float, default=1.0, help="merge phase boundaries this close (s)")
    ap.add_argument("--fig5", action="store_true", help="also plot M10 / M02 like thesis Figs. 5.2-5.4")
    ap.add_argument("--stamps", choices=rundata.STAMPS, default="header",
                    help="time messages by their header stamps (default) or by the recorder's receive times")
    ap.add_argument("--no-plots", action="store_true", help="only metrics.json")
    ap.add_argument("--length-scale", type=float, default=1.0,
                    help="unit (m) of the goal error e, e.g. 0.001 for the thesis's mm (default 1: SI)")
    ap.add_argument("--conn-radius", type=float, default=None, metavar="M",
                    help="connectivity metrics: radius (m) of the Gaussian weights (default: the radio's first "
                         "range from /radio/state)")
    ap.add_argument("--conn-epsilon", type=float, default=None,
                    help=f"connectivity metrics: the weight at the radius (default {cm.DEFAULT_EPSILON:g})")
    ap.add_argument("--conn-floor", type=float, default=None,
                    help="connectivity metrics: the true lambda_2 the run must stay above (default 0)")
    ap.add_argument("--conn-tolerance", type=float, default=None,
                    help=f"connectivity metrics: relative error of an estimate counted as within "
                         f"(default {cm.DEFAULT_TOLERANCE:g})")
    args = ap.parse_args(argv)
    if not (args.bag / "metadata.yaml").is_file():
        print(f"analyze: error: {args.bag}: not a bag directory (no metadata.yaml"
              f"{'' if args.bag.is_dir() else '; no such directory'})", file=sys.stderr)
        return 2
    conn = {k: getattr(args, f"conn_{k}") for k in CONNECTIVITY_KEYS}
    try:
        res = analyze(args.bag, args.out, events=args.events, h=args.h, settle_threshold=args.tol,
                      merge_window=args.merge_window, fig5=args.fig5, stamps=args.stamps,
                      make_plots=not args.no_plots, length_scale=args.length_scale,
                      connectivity=conn if any(v is not None for v in conn.values()) else None)
    except (AnalyzeError, ValueError) as exc:
        print(f"analyze: error: {exc}", file=sys.stderr)
        return 2
    if not res["run"]["has_goal"]:
        print("no /swarm/goal in the bag: no formation phases")
    unit = unit_text(args.length_scale)
    for ph in res["phases"]:
        st = ph["time_to_settle"]
        settled = f"after {st:.1f} s" if st is not None else "never"
        print(f"phase {ph['index']} [{ph['t_start']:.1f}, {ph['t_end']:.1f}] s ({', '.join(ph['labels'])}): "
              f"final e {_pct(ph['final_error'])} ({unit}), centroid {_mm(ph['final_centroid_error'])} off, "
              f"covariance {_pct(ph['final_covariance_error'])} off, settled {settled}, {ph['n_active']} active")
    conn_res = res.get("connectivity")
    if conn_res is not None:
        print(_connectivity_line(conn_res))
    print(args.out / "metrics.json")
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("analyze", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
