"""plots: every figure is written as a valid, non-trivial PNG."""

from __future__ import annotations

import struct

import numpy as np

from swarm_sim_pkg import plots
from swarm_sim_pkg.core import connectivity_metrics as cm
from swarm_sim_pkg.core import metrics as mt
from swarm_sim_pkg.core.metrics import Estimates, Event, Goals, GroundTruth


def png_size(path):
    """(width, height) from a PNG's IHDR chunk; fails on anything that is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR" and data[-8:-4] == b"IEND"
    return struct.unpack(">II", data[16:24])


def synthetic_run():
    t = np.arange(0.0, 20.0, 0.1)
    n = 5
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radius = 0.3 + 0.5 * np.exp(-t / 3.0)
    poses = np.zeros((t.size, n, 3))
    poses[:, :, 0] = radius[:, None] * np.cos(ang)[None] + 0.1 * t[:, None] / 20
    poses[:, :, 1] = radius[:, None] * np.sin(ang)[None]
    poses[:, :, 2] = ang[None] + 0.05 * t[:, None]
    active = np.ones((t.size, n), dtype=bool)
    active[t >= 12.0, 4] = False
    truth = GroundTruth.from_dense(t, poses, ids=np.arange(n) + 1, active=active)
    f = mt.true_statistics(truth)
    goals = Goals(t=np.array([0.0, 10.0]), f_star=np.stack([f[90], f[-1] * 1.05]), goal_id=np.array([1, 2]))
    rows_t, rows_i, rows_f = [], [], []
    for k in range(0, t.size, 4):
        for i in range(1, n + 1):
            rows_t.append(t[k])
            rows_i.append(i)
            rows_f.append(f[k] * (1 + 0.05 * i * np.exp(-t[k] / 4)))
    est = Estimates(t=np.array(rows_t), ids=np.array(rows_i), f_hat=np.array(rows_f))
    return truth, goals, est


def test_write_all_writes_valid_pngs(tmp_path):
    truth, goals, est = synthetic_run()
    phases = mt.phase_summaries(truth, goals, estimates=est, events=[Event(12.0, "off 5")])
    files = plots.write_all(tmp_path / "plots", truth, goals, est, phases=phases, fig5=True, title="unit")
    assert sorted(files) == ["fig5", "goal_error", "statistics", "trajectories"]
    for name, path in files.items():
        assert path.parent == tmp_path / "plots" and path.name == f"{name}.png"
        w, h = png_size(path)
        assert w >= 400 and h >= 300, (name, w, h)
        assert path.stat().st_size > 15_000, (name, path.stat().st_size)  # drawn, not blank
    # five panels are taller than two
    assert png_size(files["statistics"])[1] > png_size(files["fig5"])[1]


def test_without_goals_or_estimates_and_point_robots(tmp_path):
    truth, _, _ = synthetic_run()
    files = plots.write_all(tmp_path, truth, None, None, h=0.0)
    assert sorted(files) == ["statistics", "trajectories"]
    for path in files.values():
        png_size(path)
    p = plots.plot_trajectories(truth, tmp_path / "first_5s.png", t_range=(0.0, 5.0))
    assert png_size(p)[0] >= 400


def test_moment_ellipse_is_the_formations_two_sigma_contour():
    rng = np.random.default_rng(3)
    cov = np.array([[0.12, 0.03], [0.03, 0.03]])
    pts = rng.multivariate_normal([0.1, 0.3], cov, size=400)
    f = np.array([pts[:, 0].mean(), pts[:, 1].mean(), (pts[:, 0] ** 2).mean(), (pts[:, 0] * pts[:, 1]).mean(),
                  (pts[:, 1] ** 2).mean()])
    ell = plots.moment_ellipse(f, k=2.0)
    c_hat = np.cov(pts.T, bias=True)  # the sample covariance, computed directly from the points
    d = ell - pts.mean(0)
    assert np.allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(c_hat), d), 4.0)
    assert np.allclose(ell[0], ell[-1])
    assert plots.moment_ellipse([0.0, 0.0, -1.0, 0.0, 1.0]) is None  # no formation has these moments


def test_trajectories_draw_each_phase_end_formation_from_the_robots_positions():
    import matplotlib.pyplot as plt

    truth, goals, est = synthetic_run()
    phases = mt.phase_summaries(truth, goals, estimates=est)
    fig, ax = plt.subplots()
    plots._formations(ax, phases)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    ref = mt.reference_points(truth, h=0.035)
    for p in phases:
        last = p.index == len(phases) - 1  # phases are [start, end), the last one closed
        k = int(np.searchsorted(truth.t, p.t_end, side="right" if last else "left")) - 1
        pts = ref[k, truth.active[k]]  # the active robots' reference points at the phase's end
        ell = np.column_stack(lines[f"phase {p.index + 1} end (2 sigma)"].get_data()).astype(float)
        d = ell - pts.mean(0)
        assert np.allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(np.cov(pts.T, bias=True)), d), 4.0,
                           rtol=1e-6)
        assert f"phase {p.index + 1} goal (2 sigma)" in lines
    plt.close(fig)


def test_a_switched_off_robots_estimate_is_not_drawn():
    import matplotlib.pyplot as plt

    truth, _, est = synthetic_run()  # robot 5 is switched off at t = 12 s
    fig, ax = plt.subplots()
    plots._estimate_lines(ax, est, 2, {}, truth)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    t5, v5 = (np.asarray(a, dtype=float) for a in lines["agent 5"].get_data())
    assert np.all(np.isfinite(v5[t5 < 11.9])) and np.all(np.isnan(v5[t5 >= 12.0]))
    _, v1 = lines["agent 1"].get_data()
    assert np.all(np.isfinite(np.asarray(v1, dtype=float)))
    plt.close(fig)


def test_connectivity_plot_with_and_without_estimates(tmp_path):
    truth, _, _ = synthetic_run()  # five robots on a shrinking circle, robot 5 off at 12 s
    cfg = cm.ConnectivityConfig(radius=1.2, epsilon=0.01)
    true = cm.true_connectivity(truth, cfg, h=0.035)
    t = truth.t[::2]
    rows = sorted((tk, i, v) for i in range(1, 6) for tk, v in zip(t, true.at(t) * (1 + 0.1 * i * np.exp(-t)),
                                                                        strict=True))
    lam = cm.BlockSeries(t=np.array([r[0] for r in rows]), ids=np.array([r[1] for r in rows]),
                         values=np.array([[r[2]] for r in rows]))
    p = plots.plot_connectivity(true, lam, tmp_path / "connectivity.png", truth=truth, floor=0.1, tolerance=0.05)
    assert p.stat().st_size > 15_000 and png_size(p)[0] >= 800
    bare = plots.plot_connectivity(true, None, tmp_path / "truth_only.png")  # no estimates, no truth colours
    assert png_size(bare)[1] >= 600
