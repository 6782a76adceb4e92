"""The overhead camera's core: the camera model against OpenCV and hand computations, the arena and
calibration files, the locator against projections it did not make, and render -> locate."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from vision_fixtures import ARENA_TEXT, D, K

from swarm_common.validate import CoreValueError
from vision_localizer_pkg.core.arena_file import load_arena
from vision_localizer_pkg.core.calibration import (
    MIN_VIEWS,
    CameraCalibration,
    calibrate_chessboard,
    load_calibration,
    parse_board,
)
from vision_localizer_pkg.core.camera_model import PinholeCamera, distort, look_down_rotation, undistort
from vision_localizer_pkg.core.locate import CameraPose, MarkerLocator, covariance36
from vision_localizer_pkg.core.render import ImageEffects, OverheadRenderer

CONFIG = Path(__file__).resolve().parents[1] / "config"
K_SMALL = np.array(K)
D_SMALL = np.array(D)


def small_camera(tilt_deg: float = 4.0, height: float = 1.0) -> PinholeCamera:
    """640 x 480, about 1.2 x 0.9 m of floor from 1 m: the arena above, quick to render."""
    return PinholeCamera(K_SMALL, D_SMALL, 640, 480, look_down_rotation(math.radians(tilt_deg), math.radians(30.0)),
                         np.array([0.02, -0.03, height]))


def opencv_pose(cam: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    rvec, _ = cv2.Rodrigues(cam.r_cw)
    return rvec, -cam.r_cw @ cam.centre


# -- the camera model (the renderer's own, numpy) ------------------------------------------------
def test_projection_agrees_with_opencv_and_by_hand() -> None:
    cam = small_camera()
    pts = np.random.default_rng(0).uniform([-0.5, -0.4, 0.0], [0.5, 0.4, 0.1], (200, 3))
    rvec, tvec = opencv_pose(cam)
    ref, _ = cv2.projectPoints(pts, rvec, tvec, K_SMALL, D_SMALL)
    np.testing.assert_allclose(cam.project(pts), ref.reshape(-1, 2), atol=1e-9)
    # by hand: looking straight down from (0, 0, 2), a floor point at (0.2, 0.1): x_c = 0.2 / 2, y_c = -0.1 / 2
    down = PinholeCamera(K_SMALL, np.array([-0.1, 0.0, 0.0, 0.0, 0.0]), 640, 480, look_down_rotation(0.0),
                         np.array([0.0, 0.0, 2.0]))
    x, y = 0.1, -0.05
    r2 = x * x + y * y
    u = 520.0 * x * (1 - 0.1 * r2) + 322.0
    v = 518.0 * y * (1 - 0.1 * r2) + 239.0
    np.testing.assert_allclose(down.project(np.array([[0.2, 0.1, 0.0]]))[0], [u, v], atol=1e-12)
    np.testing.assert_allclose(down.project(np.array([[0.0, 0.0, 0.0]]))[0], [322.0, 239.0], atol=1e-12)


def test_rays_invert_the_projection_and_tilt_leans_the_axis() -> None:
    cam = small_camera(tilt_deg=6.0)
    pts = np.random.default_rng(1).uniform([-0.5, -0.4, 0.0], [0.5, 0.4, 0.06], (100, 3))
    px = cam.project(pts)
    d = cam.rays(px[:, 0], px[:, 1])
    t = (pts[:, 2] - cam.centre[2]) / d[:, 2]
    np.testing.assert_allclose(cam.centre + t[:, None] * d, pts, atol=1e-10)
    xd, yd = distort(np.array([0.3, -0.2]), np.array([0.1, 0.25]), D_SMALL)
    x, y = undistort(xd, yd, D_SMALL)
    np.testing.assert_allclose([x, y], [[0.3, -0.2], [0.1, 0.25]], atol=1e-12)
    axis = cam.r_cw.T @ np.array([0.0, 0.0, 1.0])
    assert math.degrees(math.acos(-axis[2])) == pytest.approx(6.0)
    assert math.degrees(math.atan2(axis[1], axis[0])) == pytest.approx(30.0)
    flat = look_down_rotation(0.0)
    np.testing.assert_allclose(flat @ [1.0, 0.0, 0.0], [1.0, 0.0, 0.0])  # image x along world +x
    np.testing.assert_allclose(flat @ [0.0, 1.0, 0.0], [0.0, -1.0, 0.0])  # image y (down) along world -y


# -- the files -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "needle"), [
    ("dictionary: DICT_4X4_51\nfloor_markers: {}\nrobots: {}\n", "unknown ArUco dictionary 'DICT_4X4_51'"),
    ("dictionary: DICT_4X4_50\nfloor_markers: {3: {x: 0, y: 0, size: 0.1}}\n"
     "robots: {3: {robot_id: 0, size: 0.05, height: 0.05}}\n", "marker id(s) 3 in both floor_markers and robots"),
    ("dictionary: DICT_4X4_50\nrobots: {1: {robot_id: 0, size: 0.05, height: 0.05}, "
     "2: {robot_id: 0, size: 0.05, height: 0.05}}\n", "robots.2.robot_id: robot 0 already has marker 1"),
    ("dictionary: DICT_4X4_50\nfloor_markers: {60: {x: 0, y: 0, size: 0.1}}\n", "marker id 60"),
    ("dictionary: DICT_4X4_50\nfloor_markers: {6: {x: 0, y: 0, size: -0.1}}\n", "floor_markers.6.size"),
    ("dictionary: DICT_4X4_50\nfloor_markers: {6: {x: 0, y: 0}}\n", "floor_markers.6: expected exactly the keys"),
    ("dictionary: DICT_4X4_50\nfloor: {}\n", "unknown key(s) floor"),
])
def test_arena_file_errors_name_the_key(text: str, needle: str) -> None:
    with pytest.raises(CoreValueError, match="<arena>") as err:
        load_arena(text=text)
    assert needle in str(err.value)


def test_arena_corners_follow_the_stated_conventions() -> None:
    arena = load_arena(text=ARENA_TEXT)
    np.testing.assert_allclose(arena.floor[40].corners()[0], [-0.49, -0.26, 0.0])  # top-left: toward -x, +y
    m = arena.robots[10]
    w = m.corners_world(0.3, 0.2, math.pi / 2)  # facing +y: the marker's top edge is the +y one
    assert w[0, 1] == pytest.approx(0.225) and w[1, 1] == pytest.approx(0.225)
    assert w[0, 0] == pytest.approx(0.275) and w[1, 0] == pytest.approx(0.325)  # top-left is on the robot's left
    np.testing.assert_allclose(w[:, 2], 0.052)
    assert load_arena(CONFIG / "arena_epuck.yaml").robot_marker(7) is not None


def test_calibration_file_round_trip_and_errors(tmp_path: Path) -> None:
    cal = CameraCalibration.from_intrinsics(640, 480, K_SMALL, D_SMALL, "cam")
    path = tmp_path / "cam.yaml"
    cal.save(path)
    back = load_calibration(path)
    np.testing.assert_allclose(back.k, K_SMALL)
    np.testing.assert_allclose(back.d, D_SMALL)
    assert (back.width, back.height, back.name) == (640, 480, "cam")
    assert load_calibration(CONFIG / "camera_overhead.yaml").width == 1280
    text = path.read_text()
    path.write_text(text.replace("plumb_bob", "equidistant"))
    with pytest.raises(CoreValueError, match="distortion_model: only plumb_bob"):
        load_calibration(path)
    path.write_text(text.replace("image_width: 640\n", ""))
    with pytest.raises(CoreValueError, match=r"cam.yaml: missing key\(s\) image_width"):
        load_calibration(path)
    with pytest.raises(CoreValueError, match="cannot read the calibration file"):
        load_calibration(tmp_path / "none.yaml")
    with pytest.raises(CoreValueError, match="COLSxROWS"):
        parse_board("9by6")


# -- the locator against projections it did not make ---------------------------------------------
def projected(cam: PinholeCamera, world: np.ndarray) -> np.ndarray:
    rvec, tvec = opencv_pose(cam)
    px, _ = cv2.projectPoints(world.reshape(-1, 3), rvec, tvec, cam.k, cam.d)
    return px.reshape(-1, 2)


def test_camera_pose_and_robot_fix_from_opencv_projections() -> None:
    arena = load_arena(text=ARENA_TEXT)
    cam = small_camera(tilt_deg=5.0)
    loc = MarkerLocator(CameraCalibration.from_intrinsics(640, 480, K_SMALL, D_SMALL), arena)
    found = {mid: [projected(cam, m.corners())] for mid, m in arena.floor.items()}
    pose = loc.camera_pose(found)
    assert pose is not None and pose.rms_px < 1e-6
    np.testing.assert_allclose(pose.centre, cam.centre, atol=1e-7)
    for x, y, yaw in [(0.3, -0.2, 0.4), (-0.4, 0.25, -2.9), (0.0, 0.0, math.pi / 2)]:
        corners = projected(cam, arena.robots[11].corners_world(x, y, yaw))
        fix = loc.robot_fix(11, corners, pose)
        assert (fix.robot_id, fix.x, fix.y) == (1, pytest.approx(x, abs=1e-9), pytest.approx(y, abs=1e-9))
        assert fix.yaw == pytest.approx(yaw, abs=1e-9)
        assert fix.misfit_m < 1e-9
        # on the floor plane instead of the marker's: centimetres off this far from the point below the camera
        flat = loc.to_plane(corners, 0.0, pose).mean(axis=0)
        assert math.hypot(flat[0] - x, flat[1] - y) > 0.1 * 0.052 * math.hypot(x - cam.centre[0], y - cam.centre[1])


def test_covariance_from_the_geometry() -> None:
    arena = load_arena(text=ARENA_TEXT)
    for height in (1.0, 2.0):
        cam = small_camera(tilt_deg=0.0, height=height)
        loc = MarkerLocator(CameraCalibration.from_intrinsics(640, 480, K_SMALL, np.zeros(5)), arena, sigma_px=0.5)
        pose = CameraPose(cam.r_cw, -cam.r_cw @ cam.centre, "floor markers", (), 0.0)
        fix = loc.robot_fix(10, projected(cam, arena.robots[10].corners_world(0.02, -0.03, 0.0)), pose)
        # straight below the camera a pixel covers (height - marker height) / f metres; 4 corners average
        gsd = (height - 0.052) / 520.0
        assert math.sqrt(fix.cov[0, 0]) == pytest.approx(0.5 * gsd / 2.0, rel=2e-3)
        assert math.sqrt(fix.cov[1, 1]) == pytest.approx(0.5 * 520.0 / 518.0 * gsd / 2.0, rel=2e-3)
        c36 = np.array(covariance36(fix.cov)).reshape(6, 6)
        assert c36[0, 0] == fix.cov[0, 0] and c36[5, 5] == fix.cov[2, 2] and c36[0, 1] == c36[1, 0] == fix.cov[0, 1]
        assert c36[2, 2] == c36[3, 3] == c36[4, 4] > 1.0


# -- render -> locate ------------------------------------------------------------------------------
def truth_poses(rng: np.random.Generator) -> list[tuple[int, float, float, float]]:
    out: list[tuple[int, float, float, float]] = []
    while len(out) < 3:
        x, y = rng.uniform(-0.35, 0.35), rng.uniform(-0.22, 0.22)
        if all(math.hypot(x - a, y - b) > 0.1 for _, a, b, _ in out):
            out.append((len(out), float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
    return out


def test_rendered_frames_are_located() -> None:
    arena = load_arena(text=ARENA_TEXT)
    cam = small_camera()
    renderer = OverheadRenderer(cam, arena, ImageEffects(blur=0.7, noise=2.0))
    loc = MarkerLocator(CameraCalibration.from_intrinsics(640, 480, K_SMALL, D_SMALL), arena)
    rng = np.random.default_rng(3)
    for _ in range(4):
        truth = truth_poses(rng)
        frame = loc.locate(renderer.render(truth, rng))
        assert frame.camera is not None and frame.camera.source == "floor markers"
        got = {f.robot_id: f for f in frame.robots}
        assert sorted(got) == [0, 1, 2], frame.warnings
        for rid, x, y, yaw in truth:
            f = got[rid]
            assert math.hypot(f.x - x, f.y - y) < 0.004
            assert abs((f.yaw - yaw + math.pi) % (2 * math.pi) - math.pi) < math.radians(3.0)
    # no floor marker in view: a fixed camera keeps its pose and says so; a moving one gives nothing
    bare = load_arena(text=ARENA_TEXT.split("robots:")[0].split("floor_markers:")[0] + "robots:" +
                      ARENA_TEXT.split("robots:")[1])
    img = OverheadRenderer(cam, bare, ImageEffects()).render(truth, rng)
    held = loc.locate(img)
    assert held.camera is not None and held.camera.source == "held" and len(held.robots) == 3
    assert any("last camera pose is kept" in w for w in held.warnings)
    moving = MarkerLocator(loc.calibration, arena, fixed_camera=False)
    none = moving.locate(img)
    assert none.camera is None and none.robots == [] and "no floor marker visible" in none.warnings[0]
    with pytest.raises(CoreValueError, match="the image is 320x240 px but the calibration"):
        loc.locate(np.zeros((240, 320), np.uint8), "small.png")


def test_calibration_from_rendered_chessboards() -> None:
    cam = small_camera()
    arena = load_arena(text=ARENA_TEXT)
    renderer = OverheadRenderer(cam, arena, ImageEffects(blur=0.6, noise=1.5), supersample=1)
    rng = np.random.default_rng(5)
    board, square = (8, 6), 0.03
    views = []
    for k in range(MIN_VIEWS + 2):
        # the board about 0.5-0.7 m in front of the camera, tilted up to 35 deg, across the image
        rx, ry = rng.uniform(-0.6, 0.6, 2)
        rot, _ = cv2.Rodrigues(np.array([rx, ry, rng.uniform(-0.3, 0.3)]))
        r_cb = np.asarray(rot)
        r_wb = cam.r_cw.T @ r_cb
        depth = rng.uniform(0.5, 0.7)
        centre_c = np.array([rng.uniform(-0.12, 0.12), rng.uniform(-0.08, 0.08), depth])
        half = np.array([(board[0] + 1) * square / 2.0, (board[1] + 1) * square / 2.0, 0.0])
        origin = cam.centre + cam.r_cw.T @ (centre_c - r_cb @ half)
        views.append((f"view{k}", renderer.chessboard(board, square, r_wb, origin, rng)))
    res = calibrate_chessboard(views, board, square)
    c = res.calibration
    assert res.rms_px < 0.5 and len(res.used) >= MIN_VIEWS
    for got, want in [(c.fx, 520.0), (c.fy, 518.0), (c.cx, 322.0), (c.cy, 239.0)]:
        assert got == pytest.approx(want, rel=0.01)
    with pytest.raises(CoreValueError, match=f"at least {MIN_VIEWS} views"):
        calibrate_chessboard(views[:3], board, square)


def test_marker_sheets_are_true_size(tmp_path: Path) -> None:
    from vision_localizer_pkg.camera_cli import marker_sheets

    arena = load_arena(text=ARENA_TEXT)
    files = marker_sheets(arena, tmp_path, dpi=200)
    assert files[-1].name == "markers.pdf" and files[-1].stat().st_size > 1000
    sides: list[int] = []
    for png in files[:-1]:
        page = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
        assert page.shape == (round(11.69 * 200), round(8.27 * 200))  # A4 at 200 dpi
        # every marker's black square (the page's large dark blobs): its side in pixels at 200 dpi
        _, _, stats, _ = cv2.connectedComponentsWithStats((page < 100).astype(np.uint8))
        sides += [int(max(w, h)) for w, h in stats[1:, 2:4] if max(w, h) > 100]
    want = [0.08 / 0.0254 * 200] * 4 + [0.05 / 0.0254 * 200] * 3
    np.testing.assert_allclose(sorted(sides), sorted(want), atol=3.0)
