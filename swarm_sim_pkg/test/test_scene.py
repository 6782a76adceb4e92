"""core.scene: the shapes of one instant, checked against independent geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_sim_pkg.core import scene


def test_ellipse_points_lie_on_the_k_sigma_contour_of_the_covariance() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.normal(size=(2, 2))
        cov = a @ a.T + 1e-3 * np.eye(2)
        mu = rng.normal(size=2)
        pts = scene.ellipse(mu, cov, k=2.0, points=33)
        assert pts is not None and pts.shape == (33, 2)
        d = pts - mu
        q = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)  # Mahalanobis distance squared
        np.testing.assert_allclose(q, 4.0, rtol=1e-9)
        np.testing.assert_allclose(pts[0], pts[-1], atol=1e-12)  # closed
        # the polygon's area tends to the ellipse's, pi k^2 sqrt(det C)
        area = 0.5 * abs(np.dot(pts[:-1, 0], pts[1:, 1]) - np.dot(pts[1:, 0], pts[:-1, 1]))
        assert area == pytest.approx(math.pi * 4.0 * math.sqrt(np.linalg.det(cov)), rel=0.03)
    assert scene.ellipse([0, 0], [[1.0, 0.0], [0.0, -1.0]]) is None  # not a covariance
    assert scene.ellipse([0, math.nan], np.eye(2)) is None


def test_moment_ellipse_is_the_points_mean_and_population_covariance() -> None:
    rng = np.random.default_rng(4)
    p = rng.normal(size=(8, 2)) * [0.3, 0.1] + [0.5, -0.2]
    f = np.array([p[:, 0].mean(), p[:, 1].mean(), (p[:, 0] ** 2).mean(), (p[:, 0] * p[:, 1]).mean(),
                  (p[:, 1] ** 2).mean()])
    mine = scene.moment_ellipse(f)
    ref = scene.ellipse(p.mean(axis=0), np.cov(p.T, bias=True))
    assert mine is not None and ref is not None
    np.testing.assert_allclose(mine, ref, atol=1e-12)


def test_the_scene_of_three_robots_one_off_with_links_views_and_a_target() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, math.pi / 2], [0.0, 0.5, math.pi]])
    goal = np.array([0.1, 0.1, 0.1, 0.0, 0.1])
    shapes = scene.build_scene(scene.SceneInput(
        ids=[4, 7, 9], active=[True, True, False], poses=poses, h=0.035, radius=0.035, goal=goal,
        views={4: goal, 7: goal * 1.1, 9: goal}, links=[(4, 7), (7, 4), (9, 4), (4, 4), (4, 12)],
        targets={3: (1.0, 1.0)},
        target_estimates={3: [([1.1, 0.9], np.eye(2) * 0.01), ([0.9, 1.1], np.eye(2) * 0.03)]}))
    by = {(s.ns, s.id): s for s in shapes}
    assert len(by) == len(shapes)  # (ns, id) unique: each a marker of its own
    assert {k for ns, k in by if ns == "robots"} == {4, 7, 9}
    assert by[("robots", 9)].color == scene.OFF and by[("robots", 4)].color == scene.PALETTE[0]
    assert by[("robots", 7)].pose == (0.5, 0.0, math.pi / 2) and by[("robots", 7)].scale[0] == pytest.approx(0.07)
    # the current ellipse: the two active robots' reference points, 0.035 ahead of their centres
    ref = np.array([[0.035, 0.0], [0.5, 0.035]])
    want = scene.ellipse(ref.mean(axis=0), np.cov(ref.T, bias=True))
    assert want is None or np.allclose(by[("formation", 0)].points, want, atol=1e-12)
    np.testing.assert_allclose(by[("formation", 1)].pose[:2], ref.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(by[("goal", 1)].pose[:2], goal[:2])
    # links: each pair once, no self-link, none to an unknown robot
    seg = by[("links", 0)].points
    assert seg.shape == (4, 2)
    np.testing.assert_allclose(seg, [poses[0, :2], poses[1, :2], poses[0, :2], poses[2, :2]])
    # views: one ellipse per agent given (the node leaves out switched-off ones)
    assert {k for ns, k in by if ns == "agent_view"} == {8, 14, 18}
    # the target estimate: the agents' mean and their mean covariance
    np.testing.assert_allclose(by[("target_estimate", 7)].pose[:2], [1.0, 1.0])
    np.testing.assert_allclose(by[("target_estimate", 6)].points, scene.ellipse([1.0, 1.0], np.eye(2) * 0.02))
    assert by[("targets", 3)].pose[:2] == (1.0, 1.0)


def test_no_goal_no_active_robot_and_nan_poses_draw_what_there_is() -> None:
    shapes = scene.build_scene(scene.SceneInput(ids=[0, 1], active=[False, True],
                                                poses=[[0.0, 0.0, 0.0], [math.nan, 0.0, 0.0]]))
    assert [(s.ns, s.id) for s in shapes] == [("robots", 0), ("heading", 0), ("ids", 0)]


def test_the_batched_ellipses_are_the_single_ones() -> None:
    rng = np.random.default_rng(5)
    fs = []
    for _ in range(12):
        p = rng.normal(size=(6, 2)) * rng.uniform(0.05, 1.0, 2) + rng.normal(size=2)
        fs.append([p[:, 0].mean(), p[:, 1].mean(), (p[:, 0] ** 2).mean(), (p[:, 0] * p[:, 1]).mean(),
                   (p[:, 1] ** 2).mean()])
    fs.append([0.0, 0.0, -1.0, 0.0, 1.0])  # no formation's moments
    fs.append([0.0, math.nan, 1.0, 0.0, 1.0])
    batch = scene.moment_ellipses(fs, points=17)
    for f, b in zip(fs, batch, strict=True):
        one = scene.moment_ellipse(f, points=17)
        assert (b is None) == (one is None)
        if one is not None:
            np.testing.assert_allclose(b, one, atol=1e-12)
    assert scene.moment_ellipses(np.zeros((0, 5))) == []
