"""``./scripts/swarm camera``: the overhead camera's tools (docs/camera.md).

    swarm camera locate --calibration CAM.yaml --arena ARENA.yaml [--annotate DIR] IMAGE...
    swarm camera calibrate --board COLSxROWS --square M [--name NAME] --out CAM.yaml IMAGE...
    swarm camera markers --arena ARENA.yaml --out DIR
    swarm camera render --calibration CAM.yaml --arena ARENA.yaml --out DIR [--frames N]

``locate`` prints ``{"frames": [{"image": path, "robots": [{"robot_id", "x", "y", "yaw", ...}],
"camera": {...}, "warnings": [...]}]}`` (world frame, m, rad; robots not seen are absent) and
exits 1 if a frame had no camera pose. ``render`` writes frames of robots at random poses
(``frame_NNN.png``) and their ground truth (``truth.json``), for trying ``locate`` without a camera.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from swarm_common import cli
from swarm_common.validate import CoreValueError
from vision_localizer_pkg.core.annotate import annotate
from vision_localizer_pkg.core.arena_file import MarkerArena, load_arena
from vision_localizer_pkg.core.calibration import calibrate_chessboard, load_calibration, parse_board
from vision_localizer_pkg.core.camera_model import PinholeCamera, look_down_rotation
from vision_localizer_pkg.core.locate import MarkerLocator
from vision_localizer_pkg.core.render import ImageEffects, OverheadRenderer

__all__ = ["main", "read_image"]

PROG = "swarm camera"
COMMANDS = ("locate", "calibrate", "markers", "render")


def read_image(path: Path) -> npt.NDArray[np.uint8]:
    """An image file as grey; ``CoreValueError`` naming the file if it cannot be read."""
    if not path.is_file():
        raise CoreValueError(f"{path}: no such image file")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise CoreValueError(f"{path}: not an image OpenCV can read (PNG, JPEG, BMP, TIFF, ...)")
    return np.asarray(img, dtype=np.uint8)


# -- locate ------------------------------------------------------------------------------------
def _locate(args: argparse.Namespace) -> int:
    cal = load_calibration(args.calibration)
    arena = load_arena(args.arena)
    locator = MarkerLocator(cal, arena, fixed_camera=not args.moving, sigma_px=args.sigma_px)
    if args.annotate is not None:
        args.annotate.mkdir(parents=True, exist_ok=True)
    frames: list[dict[str, Any]] = []
    missing = 0
    for path in args.images:
        grey = read_image(path)
        frame = locator.locate(grey, str(path))
        out = {"image": str(path), **frame.as_dict()}
        missing += frame.camera is None
        frames.append(out)
        for w in frame.warnings:
            print(f"[{PROG} locate] {path}: {w}", file=sys.stderr)
        if args.annotate is not None:
            cv2.imwrite(str(args.annotate / f"{path.stem}_annotated.png"), annotate(grey, frame, locator))
    print(json.dumps({"frames": frames}, indent=1))
    return cli.CHECK_FAILED if missing else cli.OK


# -- calibrate ---------------------------------------------------------------------------------
def _calibrate(args: argparse.Namespace) -> int:
    board = parse_board(args.board)
    views = [(str(p), read_image(p)) for p in args.images]
    res = calibrate_chessboard(views, board, args.square, args.name)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    res.calibration.save(args.out)
    c = res.calibration
    for label, why in res.refused:
        print(f"[{PROG} calibrate] {label}: not used: {why}", file=sys.stderr)
    print(json.dumps({"out": str(args.out), "rms_px": res.rms_px, "views_used": len(res.used),
                      "views_refused": len(res.refused), "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
                      "distortion": [float(v) for v in c.d]}, indent=1))
    print(f"[{PROG} calibrate] RMS reprojection error {res.rms_px:.3f} px from {len(res.used)} of {len(views)} views; "
          f"wrote {args.out}", file=sys.stderr)
    return cli.OK


# -- markers -----------------------------------------------------------------------------------
A4_IN = (8.27, 11.69)


def marker_sheets(arena: MarkerArena, out: Path, dpi: int = 300) -> list[Path]:
    """Printable A4 sheets at true size (PNG at ``dpi`` and one PDF of all pages): every marker on its
    white margin, its id, and an arrow on the edge that faces the robot's front (robots) or +y
    (floor). Returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from vision_localizer_pkg.core.render import PAPER_MARGIN

    items = [(mid, m.size, f"robot {m.robot_id}", "FRONT") for mid, m in sorted(arena.robots.items())]
    items += [(mid, m.size, f"floor ({m.x:g}, {m.y:g}) m", "+y") for mid, m in sorted(arena.floor.items())]
    out.mkdir(parents=True, exist_ok=True)
    dictionary = arena.aruco_dictionary()
    margin_in, gap_in = 0.4, 0.25
    pages: list[list[tuple[int, float, str, str, float, float]]] = [[]]
    x, y, row_h = margin_in, margin_in, 0.0
    for mid, size, what, edge in items:
        cell = PAPER_MARGIN * size / 0.0254
        if x + cell > A4_IN[0] - margin_in:
            x, y, row_h = margin_in, y + row_h + gap_in, 0.0
        if y + cell > A4_IN[1] - margin_in:
            pages.append([])
            x, y, row_h = margin_in, margin_in, 0.0
        pages[-1].append((mid, size, what, edge, x, y))
        x += cell + gap_in
        row_h = max(row_h, cell)
    written: list[Path] = []
    pdf_path = out / "markers.pdf"
    with PdfPages(pdf_path) as pdf:
        for k, page in enumerate(pages, start=1):
            fig = plt.figure(figsize=A4_IN)
            for mid, size, what, edge, px, py in page:
                side_in = size / 0.0254
                quiet = 0.5 * (PAPER_MARGIN - 1.0) * side_in
                img = cv2.aruco.generateImageMarker(dictionary, mid, 600)
                left = (px + quiet) / A4_IN[0]
                bottom = 1.0 - (py + quiet + side_in) / A4_IN[1]
                ax = fig.add_axes((left, bottom, side_in / A4_IN[0], side_in / A4_IN[1]))
                ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
                ax.set_axis_off()
                cx = (px + quiet + 0.5 * side_in) / A4_IN[0]
                fig.text(cx, 1.0 - (py + quiet - 0.06) / A4_IN[1], f"^ {edge} ^", ha="center", va="bottom", fontsize=6)
                fig.text(cx, 1.0 - (py + quiet + side_in + 0.05) / A4_IN[1],
                         f"id {mid} - {what} - {1000 * size:g} mm", ha="center", va="top", fontsize=6)
            fig.text(0.5, 0.012, f"{arena.dictionary} - page {k} of {len(pages)} - print at 100 % (no scaling); "
                     "check a marker's side with a ruler", ha="center", fontsize=7)
            png = out / f"markers_{k}.png"
            fig.savefig(png, dpi=dpi)
            pdf.savefig(fig)
            plt.close(fig)
            written.append(png)
    written.append(pdf_path)
    return written


def _markers(args: argparse.Namespace) -> int:
    arena = load_arena(args.arena)
    files = marker_sheets(arena, args.out, args.dpi)
    print(json.dumps({"files": [str(f) for f in files], "markers": len(arena.robots) + len(arena.floor)}, indent=1))
    return cli.OK


# -- render ------------------------------------------------------------------------------------
def _render(args: argparse.Namespace) -> int:
    cal = load_calibration(args.calibration)
    arena = load_arena(args.arena)
    cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height,
                        look_down_rotation(math.radians(args.tilt), math.radians(args.tilt_toward)),
                        np.array([args.camera_x, args.camera_y, args.height]))
    renderer = OverheadRenderer(cam, arena, ImageEffects(blur=args.blur, noise=args.noise))
    rng = np.random.default_rng(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    robots = sorted(m.robot_id for m in arena.robots.values())
    truth: list[dict[str, Any]] = []
    for f in range(args.frames):
        poses: list[tuple[int, float, float, float]] = []
        for rid in robots:
            for _ in range(1000):
                x, y = (float(v) for v in rng.uniform(-np.array(args.area), np.array(args.area)))
                if all(math.hypot(x - a, y - b) > 0.1 for _, a, b, _ in poses):
                    break
            poses.append((rid, x, y, float(rng.uniform(-math.pi, math.pi))))
        path = args.out / f"frame_{f:03d}.png"
        cv2.imwrite(str(path), renderer.render(poses, rng))
        truth.append({"image": str(path),
                      "robots": [{"robot_id": r, "x": x, "y": y, "yaw": t} for r, x, y, t in poses]})
    (args.out / "truth.json").write_text(json.dumps({"frames": truth}, indent=1) + "\n")
    print(json.dumps({"frames": args.frames, "out": str(args.out)}, indent=1))
    return cli.OK


# -- the parser --------------------------------------------------------------------------------
def parser_for(command: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"{PROG} {command}", description=__doc__.split("\n\n")[0])
    if command in ("locate", "render"):
        p.add_argument("--calibration", type=Path, required=True, help="the camera's ROS calibration YAML")
    if command in ("locate", "render", "markers"):
        p.add_argument("--arena", type=Path, required=True, help="the arena file (floor and robot markers)")
    if command == "locate":
        p.add_argument("--annotate", type=Path, default=None, help="write each frame with its detections drawn here")
        p.add_argument("--moving", action="store_true",
                       help="the camera may move: no pose is kept for frames without a floor marker")
        p.add_argument("--sigma-px", type=float, default=0.3, help="corner noise (px) the covariances assume")
        p.add_argument("images", type=Path, nargs="+", metavar="IMAGE", help="frames to locate the robots in")
    elif command == "calibrate":
        p.add_argument("--board", required=True, help="inner corners COLSxROWS (OpenCV's convention), e.g. 9x6")
        p.add_argument("--square", type=float, required=True, help="the squares' side (m)")
        p.add_argument("--name", default="overhead", help="camera_name in the file")
        p.add_argument("--out", type=Path, required=True, help="the ROS calibration YAML to write")
        p.add_argument("images", type=Path, nargs="+", metavar="IMAGE", help="views of the board")
    elif command == "markers":
        p.add_argument("--out", type=Path, required=True, help="folder for the sheets (PNG per page, one PDF)")
        p.add_argument("--dpi", type=int, default=300, help="PNG resolution")
    elif command == "render":
        p.add_argument("--out", type=Path, required=True, help="folder for the frames and truth.json")
        p.add_argument("--frames", type=int, default=5, help="frames to render")
        p.add_argument("--height", type=float, default=2.0, help="the camera's height above the floor (m)")
        p.add_argument("--camera-x", type=float, default=0.0, help="the camera's x (m)")
        p.add_argument("--camera-y", type=float, default=0.0, help="the camera's y (m)")
        p.add_argument("--tilt", type=float, default=4.0, help="the optical axis's tilt from vertical (deg)")
        p.add_argument("--tilt-toward", type=float, default=30.0, help="the direction it leans toward (deg from +x)")
        p.add_argument("--area", type=float, nargs=2, default=[0.9, 0.65], metavar=("HX", "HY"),
                       help="robots within [-HX, HX] x [-HY, HY] (m)")
        p.add_argument("--blur", type=float, default=0.8, help="Gaussian blur sigma (px)")
        p.add_argument("--noise", type=float, default=2.0, help="sensor noise std (grey levels)")
        p.add_argument("--seed", type=int, default=1, help="seed of the poses and the noise")
    return p


def _main(argv: Sequence[str] | None = None) -> int:
    args_in = list(sys.argv[1:] if argv is None else argv)
    if not args_in or args_in[0] not in COMMANDS:
        if args_in and args_in[0] in ("-h", "--help"):
            print(__doc__)
            return cli.OK
        got = repr(args_in[0]) if args_in else "nothing"
        raise CoreValueError(f"expected a command, one of {', '.join(COMMANDS)}; got {got} (see --help)")
    command = args_in[0]
    args = parser_for(command).parse_args(args_in[1:])
    return {"locate": _locate, "calibrate": _calibrate, "markers": _markers, "render": _render}[command](args)


def main(argv: Any = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    prog = f"{PROG} {args[0]}" if args and args[0] in COMMANDS else PROG  # errors name the subcommand
    return cli.run(prog, _main, args)


if __name__ == "__main__":
    sys.exit(main())
