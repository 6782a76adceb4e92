"""Benchmark (not a test): the overhead camera pipeline on rendered frames (docs/camera.md).

1. **Accuracy and speed**: ``--frames`` rendered 1280 x 960 frames (the shipped calibration
   ``config/camera_overhead.yaml``: f = 1000 px, barrel distortion; the camera 2 m up, tilted
   3-6 deg toward a random side; the shipped arena file: 8 robots with 50 mm markers 52 mm up at
   random poses, six floor markers; blur, noise, uneven light), each located by
   ``MarkerLocator``: markers found, position and yaw errors against the rendered truth, and the
   time of detection + poses per frame (one thread).
2. **Calibration**: ``--views`` rendered views of a 9 x 6 chessboard (30 mm squares) at
   0.6-1.0 m, tilted up to 35 deg, through ``calibrate_chessboard``: fx, fy, cx, cy against the
   rendering camera's.
3. **The node's CPU**: ``localizer_node`` (``source: image``) as its own process, fed one
   rendered frame and its camera_info per second for ``--node-seconds`` s; its CPU time (from
   /proc) over that time, in % of one core.

4. **End to end on (emulated) robots** (``--e2e``, default on): four e-pucks in the emulator behind
   their serial bridges, a video of them where they stand rendered with the shipped camera, and
   ``swarm run ... --backend epuck --camera VIDEO --calibration ...``: the run's exit code, and
   the fixes in its bag against the rendered poses.

Writes ``DIR/bench_camera.json`` and ``DIR/bench_camera.png`` (error distributions).

    ./scripts/swarm bench-camera [--frames 100] [--views 24] [--node-seconds 20] [--no-e2e] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from swarm_common import cli
from swarm_sim_pkg.tools.launch import interrupt
from vision_localizer_pkg.core.arena_file import load_arena
from vision_localizer_pkg.core.calibration import calibrate_chessboard, load_calibration
from vision_localizer_pkg.core.camera_model import PinholeCamera, look_down_rotation
from vision_localizer_pkg.core.locate import MarkerLocator
from vision_localizer_pkg.core.render import ImageEffects, OverheadRenderer

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "vision_localizer_pkg" / "config"


def random_poses(rng: np.random.Generator, ids: list[int],
                 area: tuple[float, float]) -> list[tuple[int, float, float, float]]:
    out: list[tuple[int, float, float, float]] = []
    for rid in ids:
        while True:
            x, y = float(rng.uniform(-area[0], area[0])), float(rng.uniform(-area[1], area[1]))
            if all(math.hypot(x - a, y - b) > 0.1 for _, a, b, _ in out):
                break
        out.append((rid, x, y, float(rng.uniform(-math.pi, math.pi))))
    return out


def accuracy(frames: int, seed: int) -> dict[str, Any]:
    cal = load_calibration(CONFIG / "camera_overhead.yaml")
    arena = load_arena(CONFIG / "arena_epuck.yaml")
    rng = np.random.default_rng(seed)
    ids = sorted(m.robot_id for m in arena.robots.values())
    pos, yaw, times, found, total = [], [], [], 0, 0
    cams = 4  # camera mountings, each used for frames / cams frames
    for c in range(cams):
        tilt, toward = float(rng.uniform(3.0, 6.0)), float(rng.uniform(0.0, 360.0))
        cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height,
                            look_down_rotation(math.radians(tilt), math.radians(toward)),
                            np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(1.95, 2.05)]))
        renderer = OverheadRenderer(cam, arena, ImageEffects(blur=0.8, noise=2.0))
        locator = MarkerLocator(cal, arena)
        for _ in range(frames // cams):
            truth = random_poses(rng, ids, (0.9, 0.62))
            img = renderer.render(truth, rng)
            t0 = time.perf_counter()
            frame = locator.locate(img)
            times.append(time.perf_counter() - t0)
            got = {f.robot_id: f for f in frame.robots}
            total += len(truth)
            for rid, x, y, t in truth:
                if rid in got:
                    found += 1
                    pos.append(math.hypot(got[rid].x - x, got[rid].y - y))
                    yaw.append(abs((got[rid].yaw - t + math.pi) % (2 * math.pi) - math.pi))
        print(f"[bench-camera] accuracy: camera {c + 1} of {cams} done", file=sys.stderr, flush=True)
    p, y, t = np.array(pos) * 1000, np.degrees(yaw), np.array(times) * 1000
    return {"frames": len(times), "markers": total, "found": found, "found_pct": 100.0 * found / total,
            "position_mm": {"median": float(np.median(p)), "p95": float(np.percentile(p, 95)), "max": float(p.max())},
            "yaw_deg": {"median": float(np.median(y)), "p95": float(np.percentile(y, 95)), "max": float(y.max())},
            "locate_ms": {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "max": float(t.max())},
            "threads": cv2.getNumThreads(), "_pos": p.tolist(), "_yaw": y.tolist()}


def calibration(views: int, seed: int) -> dict[str, Any]:
    cal = load_calibration(CONFIG / "camera_overhead.yaml")
    arena = load_arena(CONFIG / "arena_epuck.yaml")
    cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height, np.eye(3), np.zeros(3))  # camera frame = world
    renderer = OverheadRenderer(cam, arena, ImageEffects(blur=0.8, noise=2.0), supersample=1)
    rng = np.random.default_rng(seed)
    board, square = (9, 6), 0.03
    shots = []
    for k in range(views):
        rot, _ = cv2.Rodrigues(np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)]))
        r_wb = np.asarray(rot)
        depth = rng.uniform(0.6, 1.0)
        centre = np.array([rng.uniform(-0.25, 0.25) * depth, rng.uniform(-0.18, 0.18) * depth, depth])
        half = np.array([(board[0] + 1) * square / 2.0, (board[1] + 1) * square / 2.0, 0.0])
        shots.append((f"view{k}", renderer.chessboard(board, square, r_wb, centre - r_wb @ half, rng)))
        if (k + 1) % 8 == 0:
            print(f"[bench-camera] calibration: {k + 1} of {views} views rendered", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    res = calibrate_chessboard(shots, board, square)
    c = res.calibration
    err = {name: 100.0 * (got - want) / want for name, got, want in
           [("fx", c.fx, cal.fx), ("fy", c.fy, cal.fy), ("cx", c.cx, cal.cx), ("cy", c.cy, cal.cy)]}
    return {"views": views, "used": len(res.used), "rms_px": res.rms_px, "error_pct": err,
            "distortion": [float(v) for v in c.d], "true_distortion": [float(v) for v in cal.d],
            "seconds": time.perf_counter() - t0}


def node_cpu(seconds: float) -> dict[str, Any]:
    """The localizer node's CPU at 1 Hz in its own process (module docstring, 3)."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Header

    from swarm_common import qos
    from vision_localizer_pkg.ros_image import camera_info, image_message

    cal = load_calibration(CONFIG / "camera_overhead.yaml")
    arena = load_arena(CONFIG / "arena_epuck.yaml")
    cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height, look_down_rotation(math.radians(4.0), 0.5),
                        np.array([0.0, 0.0, 2.0]))
    renderer = OverheadRenderer(cam, arena)
    rng = np.random.default_rng(7)
    ids = sorted(m.robot_id for m in arena.robots.values())
    images = [renderer.render(random_poses(rng, ids, (0.9, 0.62)), rng) for _ in range(5)]
    domain = 150 + os.getpid() % 50
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    exe = Path(get_package_prefix("vision_localizer_pkg")) / "lib" / "vision_localizer_pkg" / "localizer_node"
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", "source:=image"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_camera_feed")
    pub_img = node.create_publisher(Image, "/camera/image_raw", qos.IMAGE)
    pub_info = node.create_publisher(CameraInfo, "/camera/camera_info", qos.IMAGE)
    ticks: list[Any] = []
    node.create_subscription(Header, "/localizer/tick", ticks.append, qos.LOCKSTEP)

    def cpu_s() -> float:
        fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    try:
        end = time.monotonic() + 30.0
        while pub_img.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(2.0)  # start-up done (imports, the first discovery)
        c0, t0 = cpu_s(), time.monotonic()
        k = 0
        while time.monotonic() - t0 < seconds:
            stamp = node.get_clock().now().to_msg()
            pub_info.publish(camera_info(cal, stamp, "overhead_camera"))
            pub_img.publish(image_message(images[k % len(images)], stamp, "overhead_camera"))
            k += 1
            nxt = t0 + k
            while time.monotonic() < nxt:
                rclpy.spin_once(node, timeout_sec=max(0.0, min(0.1, nxt - time.monotonic())))
        wall = time.monotonic() - t0
        used = cpu_s() - c0
    finally:
        interrupt([proc])
        node.destroy_node()
        rclpy.try_shutdown()
    return {"seconds": wall, "frames_sent": k, "frames_located": len(ticks), "cpu_s": used,
            "cpu_pct_of_core": 100.0 * used / wall}


def end_to_end(out: Path) -> dict[str, Any]:
    """The real localizer on a video, in a run against emulated e-pucks (module docstring, 4)."""
    import rclpy
    from ament_index_python.packages import get_package_prefix

    from swarm_common import qos
    from swarm_msgs.msg import SwarmState
    from swarm_sim_pkg import bagio

    scen = ROOT / "tests" / "data" / "e2e_robots.yaml"
    domain = 100 + os.getpid() % 50
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), SWARM_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ptys = out / "ptys"
    emu = Path(get_package_prefix("epuck_bridge_pkg")) / "lib" / "epuck_bridge_pkg" / "epuck_emulator"
    proc = subprocess.Popen([str(emu), "--ros-args", "-p", f"scenario:={scen}", "-p", "lockstep:=false", "-p",
                             "speed:=1.0", "-p", f"pty_dir:={ptys}"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_camera_e2e")
    truth: list[Any] = []
    node.create_subscription(SwarmState, "/sim/ground_truth", truth.append, qos.SENSOR)
    try:
        end = time.monotonic() + 60
        while (not truth or not all((ptys / f"epuck_{k}").exists() for k in range(4))) and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not truth:
            raise RuntimeError("the emulator published no ground truth within 60 s")
        gt = truth[-1]
        poses = {int(k): (float(x), float(y), float(t)) for k, x, y, t in zip(gt.ids, gt.x, gt.y, gt.theta,
                                                                               strict=True)}
        node.destroy_node()
        rclpy.try_shutdown()
        cal_path = CONFIG / "camera_overhead.yaml"
        cal = load_calibration(cal_path)
        cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height, look_down_rotation(math.radians(4.0), 0.3),
                            np.array([0.0, 0.0, 2.0]))
        frame = OverheadRenderer(cam, load_arena(CONFIG / "arena_epuck.yaml")).render(
            [(k, *p) for k, p in poses.items()], np.random.default_rng(0))
        video = out / "overhead.avi"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 1.0, (cal.width, cal.height))
        for _ in range(20):
            writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
        writer.release()
        robots = out / "robots.yaml"
        robots.write_text("".join(f"{k}: {ptys}/epuck_{k}\n" for k in range(4)))
        run_dir = out / "e2e_run"
        res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(scen), "--out", str(run_dir),
                              "--force", "--quiet", "--no-plots", "--backend", "epuck", "--robots", str(robots),
                              "--camera", str(video), "--calibration", str(cal_path)], env=env, capture_output=True,
                             text=True, timeout=600)
    finally:
        interrupt([proc])
    errs = []
    fixes = 0
    for k, (x, y, _) in poses.items():
        msgs = [m for _, _, m in bagio.read_bag(run_dir / "bag", topics=[f"/epuck_{k}/camera_pose"])]
        fixes += len(msgs)
        if msgs:
            p = msgs[0].pose.pose.position
            errs.append(math.hypot(p.x - x, p.y - y))
    info = json.loads((run_dir / "run.json").read_text())
    return {"exit_code": res.returncode, "localizer": info["commands"].get("localizer", [])[-6:], "fixes": fixes,
            "first_fix_error_mm_max": 1000 * max(errs) if errs else None, "robots_fixed": len(errs)}


def plot(path: Path, acc: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].hist(acc["_pos"], bins=40, color="tab:blue")
    ax[0].axvline(3.0, color="k", ls=":", lw=0.8)
    ax[0].set_xlabel("position error (mm)")
    ax[0].set_ylabel("robot fixes")
    ax[0].set_title(f"median {acc['position_mm']['median']:.2f} mm, max {acc['position_mm']['max']:.2f} mm", fontsize=9)
    ax[1].hist(acc["_yaw"], bins=40, color="tab:orange")
    ax[1].axvline(1.0, color="k", ls=":", lw=0.8)
    ax[1].set_xlabel("yaw error (deg)")
    ax[1].set_title(f"median {acc['yaw_deg']['median']:.2f} deg, max {acc['yaw_deg']['max']:.2f} deg", fontsize=9)
    fig.suptitle(f"overhead camera on {acc['frames']} rendered 1280x960 frames: {acc['found']} of {acc['markers']} "
                 f"markers found, {acc['locate_ms']['median']:.1f} ms per frame (median)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarm bench-camera", description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=100, help="rendered frames for accuracy and speed")
    p.add_argument("--views", type=int, default=24, help="rendered chessboard views for the calibration")
    p.add_argument("--node-seconds", type=float, default=20.0, help="seconds of the node's CPU measurement (0: skip)")
    p.add_argument("--no-e2e", action="store_true", help="leave out the run against emulated robots")
    p.add_argument("--seed", type=int, default=1, help="seed of the poses, mountings and noise")
    p.add_argument("--out", type=Path, default=Path("bench-camera"), help="output folder")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    acc = accuracy(args.frames, args.seed)
    calib = calibration(args.views, args.seed)
    node = node_cpu(args.node_seconds) if args.node_seconds > 0 else None
    e2e = None if args.no_e2e else end_to_end(args.out)
    plot(args.out / "bench_camera.png", acc)
    out = {"accuracy": {k: v for k, v in acc.items() if not k.startswith("_")}, "calibration": calib, "node": node,
           "end_to_end": e2e}
    (args.out / "bench_camera.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run("swarm bench-camera", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
