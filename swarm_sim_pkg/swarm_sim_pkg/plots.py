"""Figures of a formation run (matplotlib, Agg backend, PNG): no ROS, inputs from ``core.metrics``.

* ``trajectories.png`` (like thesis Fig. 5.12): the reference-point paths, one colour per
  robot, a circle at the start, a triangle at the end, a black cross where a robot was
  switched off (its path stops there: it stays on the floor as an obstacle). With phases,
  each phase's goal formation is drawn as its 2-sigma ellipse and centroid (dashed, ``+``)
  and the formation the robots ended the phase in the same way (solid, ``x``), so a
  centroid or spread that missed its goal is visible.
* ``statistics.png`` (like Fig. 5.13): one panel per component of ``f``: the true statistics
  of the active robots (black), every agent's estimate (thin, the robot's colour) and the
  goal (red dashes), phase boundaries dotted; an agent's estimate is drawn only while its
  robot is switched on.
* ``goal_error.png``: ``e(t)`` on a log scale with the settle threshold (2 %) and the phase
  boundaries; a dot where each phase settled.
* ``fig5.png`` (for the Ch. 5.5 simulations, Figs. 5.2-5.4): ``M10`` (the first component
  of ``f``, CMx) and ``M02`` (the fifth, the thesis's "Ixx"), true vs estimated vs goal.
* ``connectivity.png`` (like thesis Figs. 4.1(b) / 4.3(b), ``plot_connectivity``): every
  agent's lambda_2 estimate (thin, the robot's colour, while its robot is switched on), the
  true lambda_2 (thick black dashes), the floor (red, when > 0) and the stretches the true
  graph was disconnected (shaded); below, each agent's relative error on a log scale with the
  tolerance.

Units: SI (m, m^2) on every axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.patches as mpatches
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarm_sim_pkg.core import connectivity_metrics as cm
from swarm_sim_pkg.core import localization_metrics as lm
from swarm_sim_pkg.core import metrics
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries, TrueConnectivity
from swarm_sim_pkg.core.metrics import Estimates, Goals, GroundTruth, Phase, PhaseSummary
from swarm_sim_pkg.core.scene import moment_ellipse

__all__ = [
    "COMPONENT_LABELS",
    "moment_ellipse",
    "plot_connectivity",
    "plot_fig5",
    "plot_goal_error",
    "plot_statistics",
    "plot_trajectories",
    "write_all",
]

COMPONENT_LABELS = (
    r"$M_{10}=\overline{x}$ (m)",
    r"$M_{01}=\overline{y}$ (m)",
    r"$M_{20}=\overline{x^2}$ (m$^2$)",
    r"$M_{11}=\overline{xy}$ (m$^2$)",
    r"$M_{02}=\overline{y^2}$ (m$^2$)",
)
DPI = 110
FloatArray = npt.NDArray[np.float64]


def _colour(index: int) -> tuple[float, float, float, float]:
    cmap = plt.get_cmap("tab10" if index < 10 else "tab20")
    return tuple(cmap(index % (10 if index < 10 else 20)))  # type: ignore[return-value]


def _colours(ids: npt.ArrayLike) -> dict[int, tuple[float, float, float, float]]:
    return {int(i): _colour(k) for k, i in enumerate(np.asarray(ids).tolist())}


def _boundaries(ax: Axes, phases: Sequence[Phase | PhaseSummary]) -> None:
    for p in phases[1:]:
        t0 = p.start if isinstance(p, Phase) else p.t_start
        ax.axvline(t0, color="0.5", linestyle=":", linewidth=1.0)


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _formations(ax: Axes, phases: Sequence[PhaseSummary]) -> None:
    cmap = plt.get_cmap("Dark2")
    for p in phases:
        c = cmap(p.index % 8)
        for f, style, mark, what in ((p.f_star, "--", "+", "goal"), (p.final_f, "-", "x", "end")):
            if f is None:
                continue
            ell = moment_ellipse(f, points=90)
            if ell is not None:
                ax.plot(ell[:, 0], ell[:, 1], style, color=c, linewidth=1.6,
                        label=f"phase {p.index + 1} {what} (2 sigma)")
            ax.plot(f[0], f[1], mark, color=c, markersize=11, markeredgewidth=2.0)


def plot_trajectories(
    truth: GroundTruth, path: str | Path, *, h: float = 0.035, t_range: tuple[float, float] | None = None,
    title: str | None = None, phases: Sequence[PhaseSummary] = (),
) -> Path:
    """Reference-point paths (Fig. 5.12 style), with each phase's goal and final formation.

    Args:
        truth: ground truth.
        path: PNG file to write.
        h: reference-point offset (m), 0 for point robots.
        t_range: only this time window (s), default the whole run.
        title: figure title.
        phases: phase summaries; each one's goal and end formation is drawn as an ellipse.
    """
    ref = metrics.reference_points(truth, h=h)
    m = np.ones(truth.t.shape, dtype=bool)
    if t_range is not None:
        m = (truth.t >= t_range[0]) & (truth.t <= t_range[1])
    col = _colours(truth.ids)
    fig, ax = plt.subplots(figsize=(7.0, 6.5))
    off_label = True
    for r, rid in enumerate(truth.ids.tolist()):
        on = m & truth.present[:, r]
        if not np.any(on):
            continue
        xy = ref[on, r]
        act = truth.active[on, r]
        c = col[int(rid)]
        ax.plot(xy[:, 0], xy[:, 1], "-", color=c, linewidth=1.2, label=f"robot {rid}")
        ax.plot(xy[0, 0], xy[0, 1], "o", color=c, markersize=7, markeredgecolor="k")
        ax.plot(xy[-1, 0], xy[-1, 1], "^", color=c, markersize=9, markeredgecolor="k")
        # switched off: where an active stretch ends
        offs = np.nonzero(act[:-1] & ~act[1:])[0] + 1
        if act.size and not act[0]:
            offs = np.concatenate([[0], offs])
        for k in offs:
            ax.plot(xy[k, 0], xy[k, 1], "x", color="k", markersize=12, markeredgewidth=2.5,
                    label="switched off" if off_label else None)
            off_label = False
    ax.plot([], [], "o", color="0.6", markeredgecolor="k", label="start")
    ax.plot([], [], "^", color="0.6", markeredgecolor="k", label="end")
    _formations(ax, phases)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=2)
    ax.set_title(title or ("reference-point trajectories" + (f", h = {1000 * h:g} mm" if h > 0 else "")))
    fig.tight_layout()
    return _save(fig, Path(path))


def _estimate_lines(ax: Axes, estimates: Estimates | None, comp: int,
                    col: dict[int, tuple[float, float, float, float]], truth: GroundTruth) -> None:
    """Each agent's estimate while its robot is switched on (a switched-off robot's agent
    may keep running, but its estimate no longer stands for the swarm)."""
    if estimates is None:
        return
    column = {int(rid): r for r, rid in enumerate(truth.ids.tolist())}
    for k, aid in enumerate(np.unique(estimates.ids).tolist()):
        sel = estimates.ids == aid
        t, v = estimates.t[sel], estimates.f_hat[sel, comp].astype(np.float64)
        if int(aid) in column and truth.t.size:
            idx = np.clip(np.searchsorted(truth.t, t, side="right") - 1, 0, truth.t.size - 1)
            v = np.where(truth.active[idx, column[int(aid)]], v, np.nan)
        ax.plot(t, v, "-", linewidth=0.8, alpha=0.8, color=col.get(int(aid), _colour(k)), label=f"agent {aid}")


def _goal_steps(ax: Axes, goals: Goals | None, comp: int, t_end: float) -> None:
    if goals is None or goals.t.size == 0:
        return
    t = np.concatenate([goals.t, [max(t_end, float(goals.t[-1]))]])
    v = np.concatenate([goals.f_star[:, comp], goals.f_star[-1:, comp]])
    ax.step(t, v, where="post", color="tab:red", linestyle="--", linewidth=1.5, label="goal")


def plot_statistics(
    truth: GroundTruth, goals: Goals | None, estimates: Estimates | None, path: str | Path, *,
    h: float = 0.035, phases: Sequence[Phase | PhaseSummary] = (), components: Sequence[int] = (0, 1, 2, 3, 4),
    title: str | None = None,
) -> Path:
    """True statistics vs every agent's estimate vs goal, one panel per component (Fig. 5.13 style).

    Args:
        truth: ground truth; goals, estimates: optional.
        path: PNG file to write.
        h: reference-point offset (m).
        phases: for the boundary lines.
        components: which components of ``f`` (0..4), one panel each.
        title: figure title.
    """
    f = metrics.true_statistics(truth, h=h)
    col = _colours(truth.ids)
    n = len(components)
    fig, axes = plt.subplots(n, 1, figsize=(8.0, 1.9 * n + 0.8), sharex=True, squeeze=False)
    t_end = float(truth.t[-1]) if truth.t.size else 0.0
    for ax, comp in zip(axes[:, 0], components, strict=True):
        _estimate_lines(ax, estimates, comp, col, truth)
        ax.plot(truth.t, f[:, comp], "-", color="k", linewidth=2.0, label="true")
        _goal_steps(ax, goals, comp, t_end)
        _boundaries(ax, phases)
        ax.set_ylabel(COMPONENT_LABELS[comp], fontsize=9)
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    many = sum(lab.startswith("agent") for lab in labels) > 10  # then only true / goal in the legend
    keep = [i for i, lab in enumerate(labels) if not (many and lab.startswith("agent"))]
    axes[0, 0].legend([handles[i] for i in keep], [labels[i] for i in keep], fontsize=7, ncol=4, loc="best")
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(title or "formation statistics: true (black), agents' estimates, goal (red)")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_goal_error(
    truth: GroundTruth, goals: Goals, path: str | Path, *, h: float = 0.035, tol: float = metrics.DEFAULT_TOL,
    phases: Sequence[PhaseSummary] = (), title: str | None = None, length_scale: float = 1.0,
) -> Path:
    """``e(t)`` (log scale) with the settle threshold, the phase boundaries and the settle points.

    ``e`` in units of ``length_scale`` m (``metrics.goal_error``); when that is not 1, the SI
    error is drawn too (grey).
    """
    e = metrics.goal_error(truth, goals, h=h, length_scale=length_scale)
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    ok = np.isfinite(e) & (e > 0)
    unit = "m" if length_scale == 1.0 else ("mm" if abs(length_scale - 1e-3) < 1e-12 else f"{length_scale:g} m")
    ax.semilogy(truth.t[ok], e[ok], "-", color="k", linewidth=1.3, label=f"e(t) = |f - f*| / |f*| ({unit})")
    if length_scale != 1.0:
        e_si = metrics.goal_error(truth, goals, h=h)
        ok_si = np.isfinite(e_si) & (e_si > 0)
        ax.semilogy(truth.t[ok_si], e_si[ok_si], "-", color="0.6", linewidth=1.0, label="e(t) in SI (m)")
    ax.axhline(tol, color="tab:green", linestyle="--", label=f"{100 * tol:g} %")
    _boundaries(ax, phases)
    first = True
    for p in phases:
        if p.settle_time is not None:
            ax.plot(p.settle_time, tol, "o", color="tab:green", markeredgecolor="k",
                    label="settled" if first else None)
            first = False
    ax.set_xlabel("t (s)")
    ax.set_ylabel("relative goal error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "goal error of the true statistics")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_fig5(
    truth: GroundTruth, goals: Goals | None, estimates: Estimates | None, path: str | Path, *,
    h: float = 0.0, phases: Sequence[Phase | PhaseSummary] = (), title: str | None = None,
) -> Path:
    """Figs. 5.2-5.4: ``M10`` (CMx, component 0) and ``M02`` (component 4), true vs estimated vs goal."""
    return plot_statistics(truth, goals, estimates, path, h=h, phases=phases, components=(0, 4),
                           title=title or "M10 (CMx) and M02: true (black), estimates, goal (red)")


def plot_connectivity(
    true: TrueConnectivity, lambda2: BlockSeries | None, path: str | Path, *, truth: GroundTruth | None = None,
    floor: float = 0.0, tolerance: float = cm.DEFAULT_TOLERANCE, title: str | None = None,
) -> Path:
    """The agents' lambda_2 estimates against the true lambda_2 (thesis Figs. 4.1(b), 4.3(b)).

    Args:
        true: the true connectivity (``connectivity_metrics.true_connectivity``).
        lambda2: the agents' ``lambda2`` estimate blocks (``None``: the truth alone).
        path: PNG file to write.
        truth: ground truth, for the robots' colours and to draw an estimate only while its
            robot is switched on (default: every estimate, colours by agent order).
        floor: drawn when > 0.
        tolerance: the relative error drawn in the lower panel.
        title: figure title.
    """
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True, height_ratios=(2.2, 1.0))
    col = _colours(truth.ids) if truth is not None else {}
    column = {} if truth is None else {int(rid): r for r, rid in enumerate(truth.ids.tolist())}
    shown: list[FloatArray] = []
    if lambda2 is not None:
        many = len(lambda2.agents) > 10
        for k, aid in enumerate(lambda2.agents):
            t, v = lambda2.of(aid)
            est = v[:, 0].astype(np.float64)
            if truth is not None and aid in column and truth.t.size:
                idx = cm.held_truth_index(truth.t, t)
                on = np.zeros(t.shape[0], dtype=bool)
                on[idx >= 0] = truth.active[idx[idx >= 0], column[aid]]
                est = np.where(on, est, np.nan)
            c = col.get(aid, _colour(k))
            ax.plot(t, est, "-", linewidth=0.9, alpha=0.85, color=c, label=None if many else f"agent {aid}")
            ref = true.at(t)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.where(ref > 0.0, np.abs(est - ref) / ref, np.nan)
            rel[~(rel > 0.0)] = np.nan  # gaps (no truth, disconnected, exact) break the line
            ax_err.semilogy(t, rel, "-", linewidth=0.8, alpha=0.85, color=c)
            shown.append(est[np.isfinite(est)])
    ax.plot(true.t, true.lambda2, "--", color="k", linewidth=2.6, label=r"true $\lambda_2$")
    if floor > 0.0:
        ax.axhline(floor, color="tab:red", linestyle=":", linewidth=1.6, label=f"floor {floor:g}")
    first = True
    for a, b in cm.disconnected_intervals(true.t, true.connected) if true.t.size else []:
        for axis in (ax, ax_err):
            axis.axvspan(a, b, color="tab:red", alpha=0.12, label="disconnected" if first and axis is ax else None)
        first = False
    # the transient of the power iteration can be far off: keep the truth readable
    lam = true.lambda2[np.isfinite(true.lambda2)]
    if lam.size:
        top = max(float(lam.max()), floor)
        vals = np.concatenate([lam, *shown]) if shown else lam
        hi = min(float(np.percentile(vals, 99.0)), 3.0 * top) if top > 0 else float(np.percentile(vals, 99.0))
        lo = min(0.0, float(np.percentile(vals, 1.0)))
        hi = max(hi, 1.1 * top, lo + 1e-9)
        ax.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    ax.set_ylabel(r"$\lambda_2$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=3)
    ax_err.set_yscale("log")
    ax_err.axhline(tolerance, color="tab:green", linestyle="--", label=f"{100 * tolerance:g} %")
    ax_err.set_ylabel("relative error")
    ax_err.set_xlabel("t (s)")
    ax_err.grid(True, which="both", alpha=0.3)
    ax_err.legend(loc="best", fontsize=8)
    ax.set_title(title or r"algebraic connectivity: agents' estimates and the true $\lambda_2$ (dashed)")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_localization(
    truth: GroundTruth, targets: lm.TargetTruth, estimates: dict[int, BlockSeries], path: str | Path, *,
    h: float = 0.0, title: str | None = None,
) -> Path:
    """The sensors' paths and the targets' true and estimated paths (thesis Figs. 6.2, 6.6)."""
    fig, ax = plt.subplots(figsize=(7.0, 6.4))
    refs = metrics.reference_points(truth, h=h)
    col = _colours(truth.ids)
    for r, rid in enumerate(truth.ids.tolist()):
        c = col[int(rid)]
        ax.plot(refs[:, r, 0], refs[:, r, 1], "-", color=c, linewidth=1.4, label=f"sensor {rid}")
        ok = np.flatnonzero(np.all(np.isfinite(refs[:, r]), axis=1))
        if ok.size:
            ax.plot(*refs[ok[0], r], "o", color=c, markersize=5, fillstyle="none")
            ax.plot(*refs[ok[-1], r], "o", color=c, markersize=7)
    for j, tid in enumerate(targets.ids):
        ax.plot(targets.xy[:, j, 0], targets.xy[:, j, 1], "-", color="k", linewidth=2.0,
                label="target" if j == 0 else None)
        ax.plot(*targets.xy[-1, j], "s", color="tab:red", markersize=8, label="target (end)" if j == 0 else None)
        est = estimates.get(tid)
        if est is not None:
            for aid in est.agents:
                _, v = est.of(aid)
                ax.plot(v[:, 0], v[:, 1], ".", color=col.get(aid, _colour(aid)), markersize=1.2, alpha=0.35)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "sensors (open: start, filled: end), targets and the agents' estimates (dots)")
    return _save(fig, Path(path))


def plot_localization_uncertainty(
    truth: GroundTruth, targets: lm.TargetTruth, estimates: dict[int, BlockSeries],
    covariances: dict[int, BlockSeries], cfg: lm.LocalizationConfig, path: str | Path, *, h: float = 0.0,
) -> Path:
    """Each agent's det P_i against the centralized det P (thesis Fig. 6.3), and its estimate error."""
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True, height_ratios=(1.6, 1.0))
    col = _colours(truth.ids)
    styles = ["-", "--", ":", "-."]
    for j, tid in enumerate(targets.ids):
        ls = styles[j % len(styles)]
        pc = lm.central_covariance(truth, targets, tid, cfg, h=h)
        with np.errstate(invalid="ignore"):
            ax.semilogy(truth.t, np.linalg.det(pc), ls, color="k", linewidth=2.4,
                        label=f"centralized, target {tid}")
        cov = covariances.get(tid)
        if cov is not None:
            for aid in cov.agents:
                t, v = cov.of(aid)
                ax.semilogy(t, v[:, 0] * v[:, 2] - v[:, 1] ** 2, ls, color=col.get(aid, _colour(aid)), linewidth=0.9,
                            alpha=0.85, label=f"agent {aid}" if j == 0 else None)
        est = estimates.get(tid)
        if est is not None:
            for aid in est.agents:
                t, v = est.of(aid)
                err = np.linalg.norm(v[:, :2] - lm.target_at(targets, tid, t), axis=1)
                ax_err.plot(t, err, ls, color=col.get(aid, _colour(aid)), linewidth=0.8, alpha=0.85)
    ax.set_ylabel(r"det $P$ (m$^4$)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=2)
    ax_err.set_ylabel("estimate error (m)")
    ax_err.set_xlabel("t (s)")
    ax_err.grid(True, alpha=0.3)
    ax.set_title(f"{cfg.scheme}: the agents' uncertainty against the centralized one")
    return _save(fig, Path(path))


def plot_scene(markers: Any, path: Path, *, title: str = "") -> Path:
    """One ``visualization_msgs/MarkerArray`` of ``/swarm/markers`` drawn from above, as the
    Foxglove 3D panel shows it in 2D (discs, arrows, spheres, text, line strips and lists; ``z``
    ignored). ``markers`` is any object with the message's fields (rosbags' or rclpy's)."""
    fig, ax = plt.subplots(figsize=(7.0, 7.0))
    for m in markers.markers:
        if int(m.action) != 0:  # DELETEALL and friends
            continue
        c = (m.color.r, m.color.g, m.color.b, m.color.a)
        x, y = m.pose.position.x, m.pose.position.y
        yaw = 2.0 * math.atan2(m.pose.orientation.z, m.pose.orientation.w)
        kind = int(m.type)
        if kind in (2, 3):  # sphere, cylinder: a disc of the marker's x diameter
            ax.add_patch(mpatches.Circle((x, y), m.scale.x / 2.0, color=c, zorder=3 if kind == 3 else 4))
        elif kind == 0:  # arrow along the pose's heading, scale.x long
            ax.annotate("", xy=(x + m.scale.x * math.cos(yaw), y + m.scale.x * math.sin(yaw)), xytext=(x, y),
                        arrowprops={"arrowstyle": "-|>", "color": c, "lw": 1.2}, zorder=5)
        elif kind == 9:  # text
            ax.text(x, y + 0.045, m.text, ha="center", va="bottom", fontsize=8, zorder=6)
        elif kind in (4, 5) and len(m.points):  # line strip, line list
            pts = np.array([[p.x, p.y] for p in m.points])
            lw = max(0.5, 250.0 * m.scale.x)
            if kind == 4:
                ax.plot(pts[:, 0], pts[:, 1], color=c, lw=lw, zorder=2)
            else:
                for a, b in zip(pts[0::2], pts[1::2], strict=False):
                    ax.plot([a[0], b[0]], [a[1], b[1]], color=c, lw=lw, zorder=1)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "/swarm/markers")
    fig.tight_layout()
    return _save(fig, path)


def write_all(
    out_dir: str | Path, truth: GroundTruth, goals: Goals | None, estimates: Estimates | None, *,
    h: float = 0.035, tol: float = metrics.DEFAULT_TOL, phases: Sequence[PhaseSummary] = (),
    fig5: bool = False, title: str | None = None, length_scale: float = 1.0,
) -> dict[str, Path]:
    """Every figure of a run into ``out_dir``; returns ``{name: path}``.

    ``goal_error.png`` needs goals; ``fig5.png`` only with ``fig5=True``.
    """
    out = Path(out_dir)
    prefix = f"{title}: " if title else ""
    files = {
        "trajectories": plot_trajectories(truth, out / "trajectories.png", h=h, phases=phases,
                                          title=f"{prefix}reference-point trajectories" if title else None),
        "statistics": plot_statistics(truth, goals, estimates, out / "statistics.png", h=h, phases=phases,
                                      title=f"{prefix}statistics, estimates and goal" if title else None),
    }
    if goals is not None and goals.t.size:
        files["goal_error"] = plot_goal_error(truth, goals, out / "goal_error.png", h=h, tol=tol, phases=phases,
                                              title=f"{prefix}goal error" if title else None,
                                              length_scale=length_scale)
    if fig5:
        files["fig5"] = plot_fig5(truth, goals, estimates, out / "fig5.png", h=h, phases=phases,
                                  title=f"{prefix}M10 (CMx) and M02, true vs estimated" if title else None)
    return files
