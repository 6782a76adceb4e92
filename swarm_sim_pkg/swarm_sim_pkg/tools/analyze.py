"""``python -m swarm_sim_pkg.tools.analyze BAG --out DIR [--events JSON]``: metrics and plots of a run.

Reads the bag (``/sim/ground_truth``, ``/swarm/goal``, every ``swarm_msgs/AgentEstimate``
topic (``/epuck_<k>/estimate``), ``/radio/stats`` and, if present, ``/sim/contacts``), computes
the run's metrics (``swarm_sim_pkg.core.metrics``: per phase the settle time of the relative
goal error ``e(t)`` at 2 %, the final error, the final centroid error (m) and relative
covariance error (``final_centroid_error``, ``final_covariance_error``), the spread of the
agents' estimates, the closest approach, contacts, radio counts) and writes ``DIR/metrics.json`` and ``DIR/*.png``
(``swarm_sim_pkg.plots``).

Without ``/sim/ground_truth`` (real e-pucks: no simulator) the true poses are the overhead
camera's ``/epuck_<k>/camera_pose`` topics, sampled and held on a common time grid
(``bagio.camera_truth``); ``run.truth_source`` in the JSON says which (``"ground_truth"`` or
``"camera_pose"``).

Times in the metrics are seconds on the bag's clock: sim time from 0 when the recorder ran on
sim time, else seconds since the bag's first message (``bag.t0_ns`` in the JSON). Messages
with a header are timed by its stamp (the publisher's clock when it was sent), not by when the
recorder received them, which lags under load (``--stamps receive`` for receive times).

Events (JSON: a list, or ``{"events": [...]}``) split phases: each is a number (time, s) or an
object with ``t`` and optionally ``label`` / ``kind`` (the runner's time-line entries). A
time-line goal event and the goal message it causes, recorded a moment later, start one
phase, not two (``--merge-window``, default 1 s).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from swarm_sim_pkg import bagio, plots
from swarm_sim_pkg.core import metrics
from swarm_sim_pkg.core.metrics import Event, Goals, PhaseSummary

__all__ = ["AnalyzeError", "analyze", "load_events", "main"]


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
        t0_ns: time origin (default: see ``bagio.load_run``).
        stamps: ``"header"`` (messages timed by their header stamps, default) or ``"receive"``
            (by the recorder's receive times); see ``bagio.load_run``.
        make_plots: write the PNGs.
        length_scale: unit (m) of the goal error ``e`` (the scenario's ``units.length_scale``;
            see ``core.metrics``); SI errors are reported as well.

    Returns:
        The metrics dict (what ``metrics.json`` holds).

    Raises:
        AnalyzeError: neither ground truth nor camera poses in the bag, bad events.
    """
    out = Path(out_dir)
    evs = load_events(events)
    try:
        run = bagio.load_run(bag_path, t0_ns=t0_ns, stamps=stamps)
    except bagio.BagError as exc:
        raise AnalyzeError(str(exc)) from exc
    if run.truth is None or run.truth.t.size == 0:
        raise AnalyzeError(f"{bag_path}: expected {bagio.TOPIC_GROUND_TRUTH} or {bagio.TOPIC_CAMERA_POSE} "
                           f"({bagio.TYPE_CAMERA_POSE}) messages for the true poses, found neither")
    summaries = _summaries(run, evs, h, settle_threshold, merge_window, length_scale)
    result: dict[str, Any] = metrics.metrics_dict(
        run.truth, run.goals, estimates=run.estimates, radio=run.radio, contacts=run.contacts,
        events=evs, h=h, tol=settle_threshold, merge_window=merge_window, summaries=summaries,
        length_scale=length_scale,
    )
    result["run"]["truth_source"] = run.truth_source
    result["bag"] = {
        "path": str(Path(bag_path)),
        "t0_ns": run.t0_ns,
        "stamps": run.stamps,
        "end_s": run.end_s,
        "topics": {t: {"type": mt, "count": n} for t, (mt, n) in sorted(run.topics.items())},
        "goal_messages": 0 if run.goals is None else int(run.goals.t.size),
        "skipped_estimates": run.skipped_estimates,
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
    result["plots"] = sorted(p.name for p in files.values())
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    return result


def _summaries(run: bagio.RunData, evs: list[Event], h: float, tol: float, window: float,
               length_scale: float) -> list[PhaseSummary]:
    goals: Goals | None = run.goals
    if goals is None or goals.t.size == 0 or run.truth is None:
        return []
    return metrics.phase_summaries(run.truth, goals, estimates=run.estimates, radio=run.radio,
                                   contacts=run.contacts, events=evs, h=h, tol=tol, merge_window=window,
                                   length_scale=length_scale)


def _pct(v: Any) -> str:
    return f"{100 * v:.2f} %" if isinstance(v, int | float) else "n/a"


def _mm(v: Any) -> str:
    return f"{1000 * v:.0f} mm" if isinstance(v, int | float) else "n/a"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="analyze", description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path, help="the run's bag directory")
    ap.add_argument("--out", type=Path, required=True, help="output directory for metrics.json and PNGs")
    ap.add_argument("--events", default=None, help="events: a JSON file or JSON text")
    ap.add_argument("--h", type=float, default=0.035, help="reference-point offset (m), 0 for point robots")
    ap.add_argument("--tol", type=float, default=metrics.DEFAULT_TOL, help="settle threshold (default 0.02)")
    ap.add_argument("--merge-window", type=float, default=1.0, help="merge phase boundaries this close (s)")
    ap.add_argument("--fig5", action="store_true", help="also plot M10 / M02 like thesis Figs. 5.2-5.4")
    ap.add_argument("--stamps", choices=bagio.STAMPS, default="header",
                    help="time messages by their header stamps (default) or by the recorder's receive times")
    ap.add_argument("--no-plots", action="store_true", help="only metrics.json")
    ap.add_argument("--length-scale", type=float, default=1.0,
                    help="unit (m) of the goal error e, e.g. 0.001 for the thesis's mm (default 1: SI)")
    args = ap.parse_args(argv)
    try:
        res = analyze(args.bag, args.out, events=args.events, h=args.h, settle_threshold=args.tol,
                      merge_window=args.merge_window, fig5=args.fig5, stamps=args.stamps,
                      make_plots=not args.no_plots, length_scale=args.length_scale)
    except (AnalyzeError, ValueError) as exc:
        print(f"analyze: error: {exc}", file=sys.stderr)
        return 2
    for ph in res["phases"]:
        st = ph["time_to_settle"]
        settled = f"after {st:.1f} s" if st is not None else "never"
        print(f"phase {ph['index']} [{ph['t_start']:.1f}, {ph['t_end']:.1f}] s ({', '.join(ph['labels'])}): "
              f"final e {_pct(ph['final_error'])}, centroid {_mm(ph['final_centroid_error'])} off, "
              f"covariance {_pct(ph['final_covariance_error'])} off, settled {settled}, {ph['n_active']} active")
    print(args.out / "metrics.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
